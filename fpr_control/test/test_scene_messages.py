"""TF and platform paths for RViz/Foxglove (scene_messages) against hand-built rotations and quaternions."""
from __future__ import annotations

import math
import sys
import types

import numpy as np
import pytest

pytestmark = pytest.mark.ros

ETAS = [(0.0, 0.0, 0.0), (0.3, -0.2, 1.1), (-1.2, 0.7, -2.9), (0.1, math.pi / 2 - 1e-3, 0.4), (math.pi, 0.0, 0.0)]


def rx(a):
    return np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])


def ry(a):
    return np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])


def rz(a):
    return np.array([[math.cos(a), -math.sin(a), 0], [math.sin(a), math.cos(a), 0], [0, 0, 1]])


def hamilton(p, q):
    """(w, x, y, z) product p q."""
    pw, pv, qw, qv = p[0], np.asarray(p[1:]), q[0], np.asarray(q[1:])
    return np.array([pw * qw - pv @ qv, *(pw * qv + qw * pv + np.cross(pv, qv))])


def expected_xyzw(eta):
    """q = qx(phi) qy(theta) qz(psi), the quaternion of Rx Ry Rz, as (x, y, z, w) with w >= 0."""
    half = [a / 2 for a in eta]
    qx = (math.cos(half[0]), math.sin(half[0]), 0.0, 0.0)
    qy = (math.cos(half[1]), 0.0, math.sin(half[1]), 0.0)
    qz = (math.cos(half[2]), 0.0, 0.0, math.sin(half[2]))
    w, x, y, z = hamilton(hamilton(qx, qy), qz)
    return np.array([x, y, z, w]) * (1.0 if w >= 0 else -1.0)


def stamp(sec, nanosec=0):
    from rclpy.time import Time

    return Time(nanoseconds=sec * 1_000_000_000 + nanosec).to_msg()


@pytest.mark.parametrize("eta", ETAS)
def test_quaternion_is_the_one_of_rx_ry_rz(eta):
    from fpr_control.interface.scene_messages import quaternion_xyzw

    rotation = rx(eta[0]) @ ry(eta[1]) @ rz(eta[2])
    q = quaternion_xyzw(rotation)
    expected = expected_xyzw(eta)
    if abs(expected[3]) < 1e-12:   # a half turn: q and -q are the same rotation, w = 0 leaves the sign open
        expected = expected * np.sign(expected @ q)
    assert q == pytest.approx(expected, abs=1e-12)
    v = np.array([0.3, -1.7, 2.2])   # the quaternion turns a local vector as R does
    u, w = q[:3], q[3]
    assert v + 2 * w * np.cross(u, v) + 2 * np.cross(u, np.cross(u, v)) == pytest.approx(rotation @ v, abs=1e-12)


def test_platform_pose_from_coordinates():
    from fpr_control.interface.scene_messages import platform_pose

    q = np.array([0.5, -0.25, 1.5, 0.3, -0.2, 1.1, -0.7, -0.8, -0.9, *[0.0] * 9])
    position, rotation = platform_pose(q)
    assert position.tolist() == [0.5, -0.25, 1.5]
    assert rotation == pytest.approx(rx(0.3) @ ry(-0.2) @ rz(1.1), abs=1e-12)
    assert platform_pose(q[:9])[1] == pytest.approx(rotation)   # q_p of a reference: the same pose
    with pytest.raises(ValueError, match="at least 6 values"):
        platform_pose(q[:5])
    with pytest.raises(ValueError, match="non-finite"):
        platform_pose([0, 0, math.nan, 0, 0, 0])


def scene():
    """A platform and three drones, each in a pose of its own."""
    platform = (np.array([0.1, 0.2, 1.0]), rx(0.1) @ ry(0.2) @ rz(0.3))
    drones = np.array([[0.9, 0.0, 1.5], [-0.4, 0.7, 1.6], [-0.4, -0.7, 1.7]])
    drone_etas = [(0.05, 0.0, 0.0), (0.0, -0.1, 0.0), (0.0, 0.0, 2.0)]
    rotations = np.array([rx(a) @ ry(b) @ rz(c) for a, b, c in drone_etas])
    return platform, drones, rotations, drone_etas


@pytest.fixture
def stand_in_tf2(monkeypatch):
    """A tf2_msgs package as the tests' stand-in (this workspace's wheels have none)."""
    class TFMessage:
        def __init__(self, transforms=()):
            self.transforms = list(transforms)

    package, module = types.ModuleType("tf2_msgs"), types.ModuleType("tf2_msgs.msg")
    module.TFMessage = TFMessage
    package.msg = module
    monkeypatch.setitem(sys.modules, "tf2_msgs", package)
    monkeypatch.setitem(sys.modules, "tf2_msgs.msg", module)
    return TFMessage


def test_transforms_world_to_platform_and_each_drone(stand_in_tf2):
    from fpr_control.interface.scene_messages import SceneTransforms

    (position, rotation), drones, rotations, drone_etas = scene()
    transforms = SceneTransforms()
    assert transforms.available
    message = transforms.build(stamp(12, 5_000_000), position, rotation, drones, rotations)
    assert isinstance(message, stand_in_tf2)
    assert [(t.header.frame_id, t.child_frame_id) for t in message.transforms] == [
        ("world", "platform"), ("world", "drone1"), ("world", "drone2"), ("world", "drone3")]
    assert all((t.header.stamp.sec, t.header.stamp.nanosec) == (12, 5_000_000) for t in message.transforms)
    expected = [(position, expected_xyzw((0.1, 0.2, 0.3)))] + [
        (drones[i], expected_xyzw(drone_etas[i])) for i in range(3)]
    for transform, (translation, quaternion) in zip(message.transforms, expected):
        t, r = transform.transform.translation, transform.transform.rotation
        assert [t.x, t.y, t.z] == pytest.approx(translation.tolist())
        assert [r.x, r.y, r.z, r.w] == pytest.approx(quaternion.tolist(), abs=1e-12)


def test_without_tf2_msgs_there_is_no_transform_message(monkeypatch):
    from fpr_control.interface.scene_messages import SceneTransforms

    monkeypatch.setitem(sys.modules, "tf2_msgs", None)   # import fails, as where tf2_msgs is not installed
    monkeypatch.setitem(sys.modules, "tf2_msgs.msg", None)
    (position, rotation), drones, rotations, _ = scene()
    transforms = SceneTransforms()
    assert not transforms.available
    assert transforms.build(stamp(1), position, rotation, drones, rotations) is None
    with pytest.raises(ValueError, match="drone_positions must have shape"):   # bad input is refused all the same
        transforms.build(stamp(1), position, rotation, drones[:2], rotations)


def test_the_real_tf2_msgs_where_installed():
    tf2 = pytest.importorskip("tf2_msgs.msg")
    from fpr_control.interface.scene_messages import SceneTransforms

    (position, rotation), drones, rotations, _ = scene()
    message = SceneTransforms().build(stamp(2), position, rotation, drones, rotations)
    assert isinstance(message, tf2.TFMessage) and len(message.transforms) == 4


def test_path_keeps_the_last_poses_in_order():
    from nav_msgs.msg import Path

    from fpr_control.interface.scene_messages import PathAccumulator

    path = PathAccumulator(max_length=3)
    for k in range(5):
        message = path.append(stamp(k), [k, 0.0, 1.0], rz(0.1 * k))
    assert isinstance(message, Path)
    assert message.header.frame_id == "world" and message.header.stamp.sec == 4
    assert [p.pose.position.x for p in message.poses] == [2.0, 3.0, 4.0]   # the two oldest dropped
    assert [p.header.stamp.sec for p in message.poses] == [2, 3, 4]
    assert all(p.header.frame_id == "world" for p in message.poses)
    last = message.poses[-1].pose.orientation
    assert [last.x, last.y, last.z, last.w] == pytest.approx(expected_xyzw((0.0, 0.0, 0.4)).tolist())
    message = path.append_coordinates(stamp(5), [9.0, 8.0, 7.0, 0.0, 0.0, 0.5, -0.5, -0.5, -0.5])
    assert [p.pose.position.x for p in message.poses] == [3.0, 4.0, 9.0]
    assert len(PathAccumulator().message().poses) == 0
    path.clear()
    assert path.message().poses == []


@pytest.mark.parametrize("length", [0, -3, 2.5, True, "10"])
def test_path_refuses_a_bad_length(length):
    from fpr_control.interface.scene_messages import PathAccumulator

    with pytest.raises(ValueError, match="max_length must be a positive integer"):
        PathAccumulator(max_length=length)


def test_bad_poses_are_refused_by_name():
    from fpr_control.interface.scene_messages import PathAccumulator

    path = PathAccumulator()
    with pytest.raises(ValueError, match="position holds a non-finite value"):
        path.append(stamp(0), [0.0, math.inf, 0.0], np.eye(3))
    with pytest.raises(ValueError, match=r"rotation must have shape \(3, 3\)"):
        path.append(stamp(0), [0.0, 0.0, 0.0], np.eye(4))
    with pytest.raises(TypeError, match="builtin_interfaces/Time"):
        path.append(1.5, [0.0, 0.0, 0.0], np.eye(3))
    assert path.message().poses == []   # nothing half-added

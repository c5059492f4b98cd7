"""ROS messages for RViz and Foxglove built from the robot's poses: TF (world -> platform, world -> droneN, and the
static platform -> tool) and platform paths.

No node here: a node makes one `SceneTransforms` and two `PathAccumulator`s, and at each display
step hands them the poses it already has (positions in the world, rotation matrices R with
v_world = R @ v_local, the suite's convention; `platform_pose` turns the coordinates
x, y, z, phi_p, theta_p, psi_p of a state or reference into one). Quaternions are geometry_msgs'
(x, y, z, w), the canonical one (w >= 0).

TF needs tf2_msgs, which a full ROS 2 install has and the PyPI wheels of this workspace do not:
`SceneTransforms.available` says which, and without it `build` returns None (nothing to publish).
"""
from __future__ import annotations

import importlib
from collections import deque

import numpy as np
from geometry_msgs.msg import PoseStamped, TransformStamped
from nav_msgs.msg import Path

from fpr_control.interface.frames import rotation_to_quat
from fpr_control.interface.wrench_messages import TOOL_FRAME
from fpr_control.maths.rotations import bryant_rotation

WORLD_FRAME = "world"
PLATFORM_FRAME = "platform"
DRONE_FRAMES = ("drone1", "drone2", "drone3")
TF_TOPIC = "/tf"
TF_STATIC_TOPIC = "/tf_static"  # latched (ros_interface.LATCHED_QOS): platform -> tool
DESIRED_PATH_TOPIC = "/fpr/path/desired"  # nav_msgs/Path: the reference's platform poses
ACTUAL_PATH_TOPIC = "/fpr/path/actual"  # nav_msgs/Path: the ground truth's platform poses
DEFAULT_PATH_LENGTH = 1000  # poses kept per path (at a 10 Hz display rate: the last 100 s)
Time = type(PoseStamped().header.stamp)  # builtin_interfaces/Time, through a package this one already uses


def _vector(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} holds a non-finite value: {array.tolist()}")
    return array


def quaternion_xyzw(rotation) -> np.ndarray:
    """(x, y, z, w) of a rotation matrix (local -> world), w >= 0: geometry_msgs/Quaternion's order."""
    w, x, y, z = rotation_to_quat(_vector(rotation, (3, 3), "rotation"))
    return np.array([x, y, z, w])


def platform_pose(coordinates) -> tuple[np.ndarray, np.ndarray]:
    """(position, rotation) of the platform from the first six generalised coordinates (x, y, z, phi_p, theta_p,
    psi_p) of a state q or a reference q_p (longer arrays are fine)."""
    values = np.asarray(coordinates, dtype=float)
    if values.ndim != 1 or values.size < 6:
        raise ValueError(f"coordinates must be a 1-D array of at least 6 values, got shape {values.shape}")
    platform = _vector(values[:6], (6,), "coordinates[:6]")
    return platform[:3].copy(), bryant_rotation(platform[3:6])


def _check_stamp(stamp) -> Time:
    """A copy of the stamp: a caller may reuse its Time message for the next step, a kept pose must not change."""
    if not isinstance(stamp, Time):
        raise TypeError(f"stamp must be a builtin_interfaces/Time, got {type(stamp).__name__}")
    return Time(sec=stamp.sec, nanosec=stamp.nanosec)


def pose_stamped(stamp: Time, position, rotation, frame_id: str = WORLD_FRAME) -> PoseStamped:
    """A geometry_msgs/PoseStamped of one body in `frame_id`."""
    pose = PoseStamped()
    pose.header.stamp, pose.header.frame_id = _check_stamp(stamp), frame_id
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = _vector(position, (3,), "position").tolist()
    (pose.pose.orientation.x, pose.pose.orientation.y, pose.pose.orientation.z,
     pose.pose.orientation.w) = quaternion_xyzw(rotation).tolist()
    return pose


def tf_message_type():
    """tf2_msgs/msg/TFMessage, or None where tf2_msgs is not installed (the PyPI wheels)."""
    try:
        return importlib.import_module("tf2_msgs.msg").TFMessage
    except (ImportError, AttributeError):
        return None


def transform_stamped(stamp: Time, parent: str, child: str, position, rotation) -> TransformStamped:
    """A geometry_msgs/TransformStamped placing `child` in `parent` (position, rotation child -> parent)."""
    pose = pose_stamped(stamp, position, rotation, parent)
    transform = TransformStamped()
    transform.header = pose.header
    transform.child_frame_id = child
    transform.transform.translation.x = pose.pose.position.x
    transform.transform.translation.y = pose.pose.position.y
    transform.transform.translation.z = pose.pose.position.z
    transform.transform.rotation = pose.pose.orientation
    return transform


def tool_transform(stamp: Time, tip_position, tip_orientation) -> TransformStamped:
    """platform -> tool: the tool frame fixed in F_p (`tool.tip_position`, Bryant angles `tool.tip_orientation`)."""
    return transform_stamped(stamp, PLATFORM_FRAME, TOOL_FRAME, tip_position,
                             bryant_rotation(_vector(tip_orientation, (3,), "tip_orientation")))


class SceneTransforms:
    """Builds the TF of one display step: world -> platform and world -> drone1..3."""

    def __init__(self) -> None:
        self.message_type = tf_message_type()  # looked up once: a missing module is not searched for every step

    @property
    def available(self) -> bool:
        return self.message_type is not None

    def build(self, stamp: Time, platform_position, platform_rotation, drone_positions, drone_rotations):
        """The tf2_msgs/TFMessage (None without tf2_msgs). drone_positions (3, 3) and drone_rotations (3, 3, 3):
        one row / matrix per drone, in drone order."""
        positions = _vector(drone_positions, (3, 3), "drone_positions")
        rotations = _vector(drone_rotations, (3, 3, 3), "drone_rotations")
        bodies = [(PLATFORM_FRAME, platform_position, platform_rotation),
                  *zip(DRONE_FRAMES, positions, rotations)]
        transforms = [transform_stamped(stamp, WORLD_FRAME, child, position, rotation)
                      for child, position, rotation in bodies]
        return None if self.message_type is None else self.message_type(transforms=transforms)

    def static(self, stamp: Time, tip_position, tip_orientation):
        """The tf2_msgs/TFMessage of TF_STATIC_TOPIC, platform -> tool (None without tf2_msgs)."""
        transform = tool_transform(stamp, tip_position, tip_orientation)
        return None if self.message_type is None else self.message_type(transforms=[transform])


class PathAccumulator:
    """A nav_msgs/Path of the last `max_length` platform poses (the oldest dropped first)."""

    def __init__(self, max_length: int = DEFAULT_PATH_LENGTH, frame_id: str = WORLD_FRAME) -> None:
        if isinstance(max_length, bool) or not isinstance(max_length, (int, np.integer)) or max_length < 1:
            raise ValueError(f"max_length must be a positive integer, got {max_length!r}")
        self.frame_id = frame_id
        self.poses: deque[PoseStamped] = deque(maxlen=int(max_length))

    def append(self, stamp: Time, position, rotation) -> Path:
        """Add one pose; returns the Path to publish (header stamp = this pose's)."""
        self.poses.append(pose_stamped(stamp, position, rotation, self.frame_id))
        return self.message()

    def append_coordinates(self, stamp: Time, coordinates) -> Path:
        """`append` from generalised coordinates (q or q_p: x, y, z, phi_p, theta_p, psi_p first)."""
        return self.append(stamp, *platform_pose(coordinates))

    def message(self) -> Path:
        path = Path(poses=list(self.poses))
        path.header.frame_id = self.frame_id
        if self.poses:
            path.header.stamp = self.poses[-1].header.stamp
        return path

    def clear(self) -> None:
        """Forget the poses (e.g. after a reset of the simulation)."""
        self.poses.clear()

"""A wrench at the tool frame as a WrenchStamped: its axes from known rotations, the message and back, refusals."""
import math

import numpy as np
import pytest

pytestmark = pytest.mark.ros


def test_a_world_wrench_seen_in_a_frame_turned_a_quarter_turn_about_z():
    from fpr_control.interface.wrench_messages import wrench_in_frame

    quarter = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])   # frame x = world y
    # a world force along x points along the frame's -y; a torque about world y is about the frame's x
    seen = wrench_in_frame([1.0, 0.0, 2.0, 0.0, 3.0, 0.0], quarter)
    np.testing.assert_allclose(seen, [0.0, -1.0, 2.0, 3.0, 0.0, 0.0], atol=1e-15)


def test_the_probe_s_tool_frame_points_its_z_ahead_of_the_platform():
    """tool_probe.yaml: tip_orientation (0, pi/2, 0), so z_t = x_p; a platform yawed by 90 deg: z_t = world y."""
    from fpr_control.interface.wrench_messages import tool_rotation

    yaw = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    rotation = tool_rotation(yaw, [0.0, math.pi / 2, 0.0])
    np.testing.assert_allclose(rotation[:, 2], [0.0, 1.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-15)


def test_the_message_carries_the_wrench_its_frame_and_stamp_and_reads_back():
    from fpr_control.interface.scene_messages import Time

    from fpr_control.interface.wrench_messages import TOOL_FRAME, wrench_stamped, wrench_vector

    message = wrench_stamped(Time(sec=3, nanosec=5), [1.0, -2.0, 3.0, -0.1, 0.2, -0.3])
    assert message.header.frame_id == TOOL_FRAME == "tool" and message.header.stamp.sec == 3
    assert (message.wrench.force.y, message.wrench.torque.z) == (-2.0, -0.3)
    np.testing.assert_array_equal(wrench_vector(message), [1.0, -2.0, 3.0, -0.1, 0.2, -0.3])
    assert wrench_stamped(Time(), np.zeros(6), message=message) is message   # filled in place


def test_a_non_finite_or_short_wrench_is_refused():
    from fpr_control.interface.scene_messages import Time

    from fpr_control.interface.wrench_messages import wrench_in_frame, wrench_stamped, wrench_vector

    with pytest.raises(ValueError, match="6 finite values"):
        wrench_stamped(Time(), [1.0, 2.0, math.nan, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="6 finite values"):
        wrench_in_frame([1.0, 2.0, 3.0], np.eye(3))
    lying = wrench_stamped(Time(), np.zeros(6))
    lying.wrench.torque.x = math.inf
    with pytest.raises(ValueError, match="non-finite"):
        wrench_vector(lying)


def test_the_static_transform_places_the_tool_frame_in_the_platform():
    from fpr_control.interface.scene_messages import Time

    from fpr_control.interface.scene_messages import PLATFORM_FRAME, tool_transform

    transform = tool_transform(Time(), [0.25, 0.0, -0.1], [0.0, math.pi / 2, 0.0])
    assert (transform.header.frame_id, transform.child_frame_id) == (PLATFORM_FRAME, "tool")
    t, r = transform.transform.translation, transform.transform.rotation
    assert (t.x, t.y, t.z) == (0.25, 0.0, -0.1)
    # a quarter turn about y: (x, y, z, w) = (0, sin(pi/4), 0, cos(pi/4))
    np.testing.assert_allclose([r.x, r.y, r.z, r.w], [0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5)], atol=1e-15)

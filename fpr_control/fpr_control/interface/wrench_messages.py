"""geometry_msgs/WrenchStamped of a wrench at the tool frame: its frame, its change of axes, the message and back.

The suite's wrenches (docs/conventions.md, "Interaction") are 6-vectors at the tool frame: force, then
torque about the tool frame's origin, in the world frame's axes (`Plant.contact_wrench`,
`RunRecord.contact_wrench`). A WrenchStamped says its frame in its header, and ROS reads its
components in that frame's axes, the torque about that frame's origin. So a wrench goes out in
TOOL_FRAME (`tool`, the child of `platform` in the TF tree the simulator publishes,
`fpr_control.interface.scene_messages`): both vectors turned by R_t^T, R_t = R_p R(tool.tip_orientation)
the tool frame's rotation (tool -> world). The simulator publishes the true contact wrench this way
(CONTACT_WRENCH_TOPIC); a node that estimates one uses the same two calls:

    message = wrench_stamped(stamp, wrench_in_frame(wrench_world, tool_rotation(R_p, tip_orientation)))
"""
from __future__ import annotations

import numpy as np
from geometry_msgs.msg import WrenchStamped

from fpr_control.maths.rotations import bryant_rotation

TOOL_FRAME = "tool"


def tool_rotation(platform_rotation, tip_orientation) -> np.ndarray:
    """R_t (tool -> world) of the tool frame: the platform's rotation R_p (F_p -> world) times the rotation of
    `tool.tip_orientation` (Bryant angles of the tool frame in F_p)."""
    return np.asarray(platform_rotation, dtype=float) @ bryant_rotation(np.asarray(tip_orientation, dtype=float))


def wrench_in_frame(wrench, rotation) -> np.ndarray:
    """A wrench (6,) in world axes as seen in the axes of a frame whose rotation (frame -> world) is `rotation`:
    R^T f, R^T tau (the point the torque is about does not change)."""
    wrench = np.asarray(wrench, dtype=float)
    if wrench.shape != (6,) or not np.all(np.isfinite(wrench)):
        raise ValueError(f"a wrench is 6 finite values (force, torque), got {wrench.tolist()}")
    rotation = np.asarray(rotation, dtype=float)
    return np.concatenate([rotation.T @ wrench[:3], rotation.T @ wrench[3:]])


def wrench_stamped(stamp, wrench, frame_id: str = TOOL_FRAME, message: WrenchStamped | None = None) -> WrenchStamped:
    """`message` (a new one if None) filled with the wrench (6,) (force, torque; in frame_id's axes) and stamp."""
    values = np.asarray(wrench, dtype=float)
    if values.shape != (6,) or not np.all(np.isfinite(values)):
        raise ValueError(f"a wrench is 6 finite values (force, torque), got {values.tolist()}")
    message = WrenchStamped() if message is None else message
    message.header.stamp, message.header.frame_id = stamp, frame_id
    force, torque = message.wrench.force, message.wrench.torque
    force.x, force.y, force.z, torque.x, torque.y, torque.z = values.tolist()
    return message


def wrench_vector(message: WrenchStamped) -> np.ndarray:
    """(6,) of a WrenchStamped (force, torque, in its header's frame); ValueError if a component is not finite."""
    force, torque = message.wrench.force, message.wrench.torque
    values = np.array([force.x, force.y, force.z, torque.x, torque.y, torque.z])
    if not np.all(np.isfinite(values)):
        raise ValueError(f"the wrench holds a non-finite value: {values.tolist()}")
    return values

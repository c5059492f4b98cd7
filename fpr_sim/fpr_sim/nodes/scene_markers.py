"""The scene's solids (`fpr_sim.view.scene_shapes.Shape`) as a visualization_msgs/MarkerArray, and back, checked.

The simulator publishes the true scene once, latched (SCENE_MARKERS_TOPIC, LATCHED_QOS), as
`scene_marker_array(scene_shapes(scene))`: a DELETEALL marker first (a view drops the scene of a
simulator before), then one CUBE or CYLINDER per solid in the world frame, in namespaces
scene_planes, scene_blocks and scene_holes with ids 1, 2, ... (the order of the file). The viewer
node reads it back with `shapes_from_markers`, which refuses a message it cannot draw (another
node's, or a lying one: an unknown type or namespace, a non-finite or non-positive size, a pose
that is not a rotation, another frame) with a ValueError that names the marker.
"""
from __future__ import annotations

import numpy as np
from visualization_msgs.msg import Marker, MarkerArray

from fpr_control.interface.scene_messages import WORLD_FRAME, quaternion_xyzw
from fpr_control.interface.frames import quat_to_rotation

from fpr_sim.view.scene_shapes import Shape

# name prefix of a Shape -> its markers' namespace
NAMESPACES = {"plane": "scene_planes", "block": "scene_blocks", "hole": "scene_holes"}
_TYPES = {"box": Marker.CUBE, "cylinder": Marker.CYLINDER}


def _split(name: str) -> tuple[str, int]:
    prefix = name.rstrip("0123456789")
    return prefix, int(name[len(prefix):])


def scene_marker_array(shapes: list[Shape], stamp=None) -> MarkerArray:
    """DELETEALL, then a marker per solid (module docstring); `stamp` (builtin_interfaces/Time) or time zero."""
    clear = Marker(action=Marker.DELETEALL)
    markers = [clear]
    for shape in shapes:
        prefix, number = _split(shape.name)
        marker = Marker(ns=NAMESPACES[prefix], id=number, type=_TYPES[shape.kind], action=Marker.ADD)
        marker.pose.position.x, marker.pose.position.y, marker.pose.position.z = shape.position.tolist()
        (marker.pose.orientation.x, marker.pose.orientation.y, marker.pose.orientation.z,
         marker.pose.orientation.w) = quaternion_xyzw(shape.rotation).tolist()
        marker.scale.x, marker.scale.y, marker.scale.z = shape.size.tolist()
        marker.color.r, marker.color.g, marker.color.b, marker.color.a = shape.colour
        markers.append(marker)
    for marker in markers:
        marker.header.frame_id = WORLD_FRAME
        if stamp is not None:
            marker.header.stamp = stamp
    return MarkerArray(markers=markers)


def shapes_from_markers(message: MarkerArray) -> list[Shape]:
    """The solids of a scene marker array (DELETEALL markers skipped); ValueError naming the first bad marker."""
    kinds = {value: kind for kind, value in _TYPES.items()}
    prefixes = {namespace: prefix for prefix, namespace in NAMESPACES.items()}
    shapes = []
    for index, marker in enumerate(message.markers):
        if marker.action == Marker.DELETEALL:
            continue
        where = f"scene marker {index} ({marker.ns!r}, id {marker.id})"
        if marker.action != Marker.ADD or marker.type not in kinds or marker.ns not in prefixes or marker.id < 0:
            raise ValueError(f"{where}: expected an ADD of a CUBE or CYLINDER in {sorted(prefixes)}, got action "
                             f"{marker.action}, type {marker.type}")
        if marker.header.frame_id != WORLD_FRAME:
            raise ValueError(f"{where}: frame '{marker.header.frame_id}', expected '{WORLD_FRAME}'")
        position = np.array([marker.pose.position.x, marker.pose.position.y, marker.pose.position.z])
        o = marker.pose.orientation
        quaternion = np.array([o.w, o.x, o.y, o.z])
        size = np.array([marker.scale.x, marker.scale.y, marker.scale.z])
        if not (np.all(np.isfinite(position)) and np.all(np.isfinite(size)) and np.all(size > 0.0)):
            raise ValueError(f"{where}: position {position.tolist()} and size {size.tolist()} must be finite, the "
                             "size positive")
        if not (np.all(np.isfinite(quaternion)) and abs(np.linalg.norm(quaternion) - 1.0) < 1e-3):
            raise ValueError(f"{where}: orientation {quaternion.tolist()} (w, x, y, z) is not a unit quaternion")
        colour = (marker.color.r, marker.color.g, marker.color.b, marker.color.a)
        shapes.append(Shape(kinds[marker.type], f"{prefixes[marker.ns]}{marker.id}",
                            quat_to_rotation(quaternion), position, size, colour))
    return shapes

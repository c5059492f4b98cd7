"""The scene as simple solids to draw (boxes and cylinders with a pose): what RViz's markers and the browser view show.

One description of what a scene looks like, drawn by both views: `scene_shapes(scene)` turns a
`fpr_sim.plant.scene.Scene` (the true world's, already moved by `scene.offset`) into `Shape`s,
`fpr_sim.nodes.scene_markers` turns those into a visualization_msgs/MarkerArray and back, and
`fpr_sim.view.viewer.RobotView.show_scene` draws them in MeshCat.

- A plane (an infinite half-space) is drawn as a square slab PLANE_SIZE across and PLANE_THICKNESS
  thick, centred on its `point`, its top face in the plane, its z axis along the outward normal.
- A hole block is a box `block_size[0]` across and `block_size[1]` deep below its entry face, z along
  the hole's axis, x along `HoleBlock.across()`; its hole is a darker cylinder of the hole's radius
  and depth from the entry face down (the chamfer is not drawn).
Every pose is in the world frame: a rotation (local -> world) whose columns are the solid's axes and
the position of its centre. A box's size is its three edge lengths, a cylinder's (diameter,
diameter, height) along its local z: a Marker's scale.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fpr_sim.plant.scene import Scene

PLANE_SIZE = 2.0         # m: side of the square that stands for a plane
PLANE_THICKNESS = 0.01   # m
PLANE_COLOUR = (0.55, 0.55, 0.6, 0.6)   # RGBA
BLOCK_COLOUR = (0.75, 0.6, 0.35, 0.6)
HOLE_COLOUR = (0.15, 0.1, 0.05, 1.0)
KINDS = ("box", "cylinder")


@dataclass(frozen=True)
class Shape:
    """One solid to draw: `kind` (box or cylinder), a unique `name`, its pose and size (module docstring)."""

    kind: str
    name: str
    rotation: np.ndarray   # (3, 3) local -> world
    position: np.ndarray   # (3,) its centre
    size: np.ndarray       # (3,)
    colour: tuple[float, float, float, float]


def frame_along(z_axis, x_hint=None) -> np.ndarray:
    """A rotation whose third column is the unit vector `z_axis` (and first `x_hint` made normal to it, if given;
    else the world axis least aligned with z)."""
    z = np.asarray(z_axis, dtype=float)
    z = z / np.linalg.norm(z)
    if x_hint is None:
        x_hint = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = np.asarray(x_hint, dtype=float) - np.dot(x_hint, z) * z
    x = x / np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def scene_shapes(scene: Scene) -> list[Shape]:
    """The planes (`plane1`..), blocks (`block1`..) and holes (`hole1`..) of a scene, in the file's order."""
    shapes = []
    for number, plane in enumerate(scene.planes, start=1):
        shapes.append(Shape("box", f"plane{number}", frame_along(plane.normal),
                            plane.point - 0.5 * PLANE_THICKNESS * plane.normal,
                            np.array([PLANE_SIZE, PLANE_SIZE, PLANE_THICKNESS]), PLANE_COLOUR))
    for number, hole in enumerate(scene.holes, start=1):
        rotation = frame_along(hole.axis, hole.across())
        shapes.append(Shape("box", f"block{number}", rotation, hole.entry - 0.5 * hole.thickness * hole.axis,
                            np.array([hole.width, hole.width, hole.thickness]), BLOCK_COLOUR))
        shapes.append(Shape("cylinder", f"hole{number}", rotation, hole.entry - 0.5 * hole.depth * hole.axis,
                            np.array([2.0 * hole.radius, 2.0 * hole.radius, hole.depth]), HOLE_COLOUR))
    return shapes

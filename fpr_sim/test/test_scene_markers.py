"""The scene's markers hold the file's planes and holes where the file puts them; a lying marker array is refused.

Expected poses come from the YAML read here with yaml, and the markers' quaternions are turned into
axes by the formula below, not by the code under test.
"""
import math

import numpy as np
import pytest
import yaml

from fpr_control.common.config_files import config_path

pytestmark = pytest.mark.ros

TILTED = """
scene:
  contact: {stiffness: 1.0e+4, damping: 1.0e+2, exponent: 1.0, friction: 0.3, friction_velocity: 1.0e-3}
  planes:
    - {point: [0.75, 0.0, 0.0], normal: [-1.0, 0.0, 0.0]}
    - {point: [0.1, -0.2, 0.3], normal: [0.0, 0.3, 0.4]}
  holes:
    - {entry: [0.3, 0.1, -0.2], axis: [0.0, 0.6, 0.8], radius: 0.012, depth: 0.05, chamfer: 0.002,
       block_size: [0.2, 0.1]}
"""


def axes(orientation) -> np.ndarray:
    """The rotation matrix of a geometry_msgs quaternion (x, y, z, w), by the textbook formula."""
    x, y, z, w = orientation.x, orientation.y, orientation.z, orientation.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def position(marker) -> np.ndarray:
    return np.array([marker.pose.position.x, marker.pose.position.y, marker.pose.position.z])


def markers_of(path):
    from fpr_sim.nodes.scene_markers import scene_marker_array
    from fpr_sim.plant.scene import load_scene
    from fpr_sim.view.scene_shapes import scene_shapes

    return scene_marker_array(scene_shapes(load_scene(path)))


@pytest.mark.parametrize("source", ["tilted", "wall", "hole"])
def test_the_markers_hold_each_plane_and_hole_of_the_file_where_it_puts_them(source, tmp_path):
    from visualization_msgs.msg import Marker

    if source == "tilted":
        path = tmp_path / "tilted.yaml"
        path.write_text(TILTED)
    else:
        path = config_path(f"scenes/{source}.yaml", "fpr_sim")
    document = yaml.safe_load(path.read_text())["scene"]
    markers = markers_of(path).markers
    assert markers[0].action == Marker.DELETEALL   # a view drops the scene it had
    by_ns = {ns: [m for m in markers[1:] if m.ns == ns] for ns in ("scene_planes", "scene_blocks", "scene_holes")}
    assert sum(map(len, by_ns.values())) == len(markers) - 1
    assert [m.id for m in by_ns["scene_planes"]] == list(range(1, len(document.get("planes", [])) + 1))
    for marker, plane in zip(by_ns["scene_planes"], document.get("planes", []), strict=True):
        normal = np.array(plane["normal"]) / np.linalg.norm(plane["normal"])
        assert marker.type == Marker.CUBE and marker.header.frame_id == "world"
        np.testing.assert_allclose(axes(marker.pose.orientation)[:, 2], normal, atol=1e-12)
        # the slab's top face lies in the plane, through the file's point
        np.testing.assert_allclose(position(marker) + 0.5 * marker.scale.z * normal, plane["point"], atol=1e-12)
    holes = document.get("holes", [])
    for block, cylinder, hole in zip(by_ns["scene_blocks"], by_ns["scene_holes"], holes, strict=True):
        axis = np.array(hole["axis"]) / np.linalg.norm(hole["axis"])
        width, thickness = hole["block_size"]
        assert (block.type, cylinder.type) == (Marker.CUBE, Marker.CYLINDER)
        np.testing.assert_allclose([block.scale.x, block.scale.y, block.scale.z], [width, width, thickness])
        np.testing.assert_allclose(position(block), np.array(hole["entry"]) - 0.5 * thickness * axis, atol=1e-12)
        np.testing.assert_allclose([cylinder.scale.x, cylinder.scale.y, cylinder.scale.z],
                                   [2 * hole["radius"], 2 * hole["radius"], hole["depth"]])
        np.testing.assert_allclose(position(cylinder), np.array(hole["entry"]) - 0.5 * hole["depth"] * axis,
                                   atol=1e-12)
        for marker in (block, cylinder):
            rotation = axes(marker.pose.orientation)
            np.testing.assert_allclose(rotation[:, 2], axis, atol=1e-12)
            np.testing.assert_allclose(rotation.T @ rotation, np.eye(3), atol=1e-12)
    assert len(by_ns["scene_holes"]) == len(holes)


def test_the_plant_override_s_offset_moves_the_drawn_scene():
    from fpr_control.common.parameters import RobotParameters, plant_parameters
    from fpr_sim.nodes.scene_markers import scene_marker_array
    from fpr_sim.plant.plant import Plant
    from fpr_sim.plant.scene import load_scene
    from fpr_sim.view.scene_shapes import scene_shapes

    params = RobotParameters.from_yaml(config_path("params.yaml"), config_path("tool_probe.yaml"))
    moved = plant_parameters(params, {"scene.offset": [-0.45, 0.0, 0.004]})
    plane = scene_marker_array(scene_shapes(Plant(moved, load_scene("wall")).scene)).markers[1]
    # the wall's face at x = 0.75 - 0.45; the slab's centre half its thickness beyond it, along -normal = +x
    np.testing.assert_allclose(position(plane), [0.30 + 0.5 * plane.scale.z, 0.0, 0.004], atol=1e-12)


def test_the_markers_read_back_to_the_same_solids(tmp_path):
    from fpr_sim.nodes.scene_markers import shapes_from_markers
    from fpr_sim.plant.scene import load_scene
    from fpr_sim.view.scene_shapes import scene_shapes

    path = tmp_path / "tilted.yaml"
    path.write_text(TILTED)
    shapes = scene_shapes(load_scene(path))
    back = shapes_from_markers(markers_of(path))
    assert [(s.kind, s.name) for s in back] == [(s.kind, s.name) for s in shapes] == [
        ("box", "plane1"), ("box", "plane2"), ("box", "block1"), ("cylinder", "hole1")]
    for original, read in zip(shapes, back):
        np.testing.assert_allclose(read.rotation, original.rotation, atol=1e-12)
        np.testing.assert_allclose(read.position, original.position, atol=1e-12)
        np.testing.assert_allclose(read.size, original.size, atol=1e-12)
    assert shapes_from_markers(markers_of(config_path("scenes/empty.yaml", "fpr_sim"))) == []


@pytest.mark.parametrize("lie, match", [
    (lambda m: setattr(m.pose.position, "x", math.nan), "must be finite"),
    (lambda m: setattr(m.scale, "z", 0.0), "size positive"),
    (lambda m: setattr(m.pose.orientation, "w", 3.0), "not a unit quaternion"),
    (lambda m: setattr(m, "type", 0), "CUBE or CYLINDER"),   # an ARROW
    (lambda m: setattr(m, "ns", "robot"), "CUBE or CYLINDER in"),
    (lambda m: setattr(m.header, "frame_id", "platform"), "frame 'platform'"),
])
def test_a_lying_marker_array_is_refused_naming_the_marker(lie, match):
    from fpr_sim.nodes.scene_markers import shapes_from_markers

    message = markers_of(config_path("scenes/hole.yaml", "fpr_sim"))
    lie(message.markers[2])
    with pytest.raises(ValueError, match=match) as error:
        shapes_from_markers(message)
    assert "scene marker 2" in str(error.value)

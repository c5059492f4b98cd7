"""The scene file format (fpr_sim.plant.scene): the shipped scenes load, every key is checked, an offset moves it."""
import numpy as np
import pytest

from fpr_control.common.parameter_spec import ParameterError
from fpr_sim.plant.scene import EMPTY_SCENE, HOLE_SIZE, PLANE_SIZE, Scene, load_scene

LAW = {"stiffness": 2e4, "damping": 1e3, "exponent": 1.0, "friction": 0.3, "friction_velocity": 1e-3}
HOLE = {"entry": [0.0, 0.0, 0.0], "axis": [0.0, 0.0, 0.5], "radius": 0.012, "depth": 0.05, "chamfer": 0.002,
        "block_size": [0.2, 0.1]}


@pytest.mark.parametrize("name", ["empty", "wall", "hole", "wall.yaml"])
def test_the_shipped_scenes_load_by_name(name):
    scene = load_scene(name)
    assert scene.is_empty == name.startswith("empty")
    planes, holes, law = scene.arrays()
    assert planes.shape[1:] == (PLANE_SIZE,) and holes.shape[1:] == (HOLE_SIZE,) and law.shape == (5,)


def test_directions_are_normalised_and_the_block_edges_are_orthonormal():
    scene = Scene.from_dict({"contact": LAW, "holes": [HOLE]})
    hole = scene.holes[0]
    np.testing.assert_allclose(hole.axis, [0.0, 0.0, 1.0])
    assert abs(hole.across().dot(hole.axis)) < 1e-15 and abs(np.linalg.norm(hole.across()) - 1.0) < 1e-15


@pytest.mark.parametrize("where, entry, message", [
    ("contact", {**LAW, "stifness": 1.0}, "did you mean 'stiffness'?"),
    ("planes", {"point": [0, 0, 0], "normall": [0, 0, 1]}, "did you mean 'normal'?"),
    ("holes", {**HOLE, "chamfre": 0.0}, "did you mean 'chamfer'?"),
    ("contact", {**LAW, "friction": -0.1}, "out of range"),
    ("holes", {**HOLE, "depth": 0.2}, "must fit inside its block"),
    ("planes", {"point": [0, 0, 0], "normal": [0, 0, 0]}, "has no direction"),
])
def test_a_wrong_key_or_value_is_refused_naming_it(where, entry, message):
    document = {"contact": LAW, where: entry if where == "contact" else [entry]}
    with pytest.raises(ParameterError, match=message):
        Scene.from_dict(document)


def test_an_unknown_section_and_a_missing_law_are_refused():
    with pytest.raises(ParameterError, match="did you mean 'planes'?"):
        Scene.from_dict({"contact": LAW, "plane": []})
    with pytest.raises(ParameterError, match="needs its 'contact' law"):
        Scene.from_dict({"planes": [{"point": [0, 0, 0], "normal": [0, 0, 1]}]})
    with pytest.raises(ParameterError, match="neither a file nor a shipped scene"):
        load_scene("no_such_scene")


def test_an_offset_moves_every_element_and_no_offset_is_the_same_scene():
    scene = Scene.from_dict({"contact": LAW, "planes": [{"point": [1, 2, 3], "normal": [0, 0, 1]}], "holes": [HOLE]})
    assert scene.moved((0.0, 0.0, 0.0)) is scene and EMPTY_SCENE.is_empty
    moved = scene.moved((0.1, -0.2, 0.3))
    np.testing.assert_allclose(moved.planes[0].point, [1.1, 1.8, 3.3])
    np.testing.assert_allclose(moved.holes[0].entry, [0.1, -0.2, 0.3])
    np.testing.assert_array_equal(moved.planes[0].normal, scene.planes[0].normal)

"""The world the tool touches: a scene file (planes, blocks with a hole, a contact law), read, checked and flattened.

A scene is part of the true world, like the plant's masses: the plant reads it (`Plant(params, scene)`),
the controllers never do. Its YAML file (examples in fpr_sim/config/scenes/, a shipped one named by its
stem, e.g. `wall`):

    scene:
      contact: {stiffness: 2.0e+4, damping: 2.0e+4, exponent: 1.0, friction: 0.3, friction_velocity: 1.0e-3}
      planes:
        - {point: [0.0, 0.0, 0.0], normal: [0.0, 0.0, 1.0]}
      holes:
        - {entry: [0.3, 0.0, 0.0], axis: [0.0, 0.0, 1.0], radius: 0.012, depth: 0.05, chamfer: 0.002,
           block_size: [0.2, 0.1]}

Every key is a `ParameterSpec` (CONTACT_SCHEMA, PLANE_SCHEMA, HOLE_SCHEMA: described, ranged, an unknown
key refused naming the closest). World frame (ENU), metres. A plane is the boundary of a solid
half-space, its normal pointing out of the solid. A hole block is a box whose entry face is centred on
`entry`, the hole's axis its outward normal: the block is the box of side `block_size[0]` across and
`block_size[1]` deep below that face, minus a cylindrical hole of `radius` and `depth` along -axis, whose
entry edge is cut by a 45-degree chamfer `chamfer` wide. The box's edges across are along the axis's
component normal to the world x (world y when the axis is within 25 degrees of x) and its cross product.

`scene.offset` of the plant's parameters (a plant override: the true world's scene moved, the
controllers' parameters untouched) translates every element (`Scene.moved`). `Scene.arrays` is the
scene as the C++ step reads it (fpr_sim/src/plant_step.cpp).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from fpr_control.common.config_files import config_path
from fpr_control.common.parameter_spec import (ParameterError, ParameterSpec, check_parameters, number_spec,
                                                 read_yaml_file, refuse_unknown_keys)

__all__ = ["Scene", "ContactLaw", "Plane", "HoleBlock", "load_scene", "CONTACT_SCHEMA", "PLANE_SCHEMA", "HOLE_SCHEMA",
           "EMPTY_SCENE"]

CONTACT_SCHEMA: dict[str, ParameterSpec] = {
    "stiffness": number_spec("stiffness", "Hunt-Crossley stiffness k of F_n = k d^n + c d^n d_dot, d the "
                             "penetration (N/m^n; N/m for n = 1)", 0.0, 1e8, low_inclusive=False),
    "damping": number_spec("damping", "Hunt-Crossley damping c of that law, d_dot the penetration rate "
                           "(N s/m^(n+1)); the force never pulls: F_n >= 0", 0.0, 1e10),
    "exponent": number_spec("exponent", "exponent n of the penetration (1: a linear spring, 1.5: Hertz)", 1.0, 3.0),
    "friction": number_spec("friction", "Coulomb friction coefficient mu: |F_t| <= mu F_n", 0.0, 10.0),
    "friction_velocity": number_spec("friction_velocity", "regularisation eps of the friction, F_t = -mu F_n v_t / "
                                     "sqrt(|v_t|^2 + eps^2): the sliding speed at which it reaches 71 % of mu F_n "
                                     "(m/s)", 0.0, 10.0, low_inclusive=False),
}
PLANE_SCHEMA: dict[str, ParameterSpec] = {
    "point": ParameterSpec("point", "a point of the plane, world frame (m)", length=3, low=-1e3, high=1e3),
    "normal": ParameterSpec("normal", "outward normal, out of the solid half-space (normalised on reading)",
                            length=3, low=-1.0, high=1.0),
}
HOLE_SCHEMA: dict[str, ParameterSpec] = {
    "entry": ParameterSpec("entry", "centre of the hole's entry on the block's face, world frame (m)", length=3,
                           low=-1e3, high=1e3),
    "axis": ParameterSpec("axis", "the hole's axis, the entry face's outward normal (normalised on reading)",
                          length=3, low=-1.0, high=1.0),
    "radius": number_spec("radius", "radius of the hole (m)", 0.0, 10.0, low_inclusive=False),
    "depth": number_spec("depth", "depth of the hole from the entry face to its flat bottom (m)", 0.0, 10.0,
                         low_inclusive=False),
    "chamfer": number_spec("chamfer", "width of the 45-degree chamfer of the entry edge, 0 for a sharp edge (m)",
                           0.0, 10.0),
    "block_size": ParameterSpec("block_size", "side of the block's square face and its thickness along -axis (m)",
                                length=2, low=0.0, low_inclusive=False, high=100.0),
}
_SCENE_KEYS = ("contact", "planes", "holes")
_SCENE_FOLDER = "scenes"   # under fpr_sim/config/


@dataclass(frozen=True)
class ContactLaw:
    """The compliant contact of a scene (CONTACT_SCHEMA)."""

    stiffness: float
    damping: float
    exponent: float
    friction: float
    friction_velocity: float

    def array(self) -> np.ndarray:
        return np.array([self.stiffness, self.damping, self.exponent, self.friction, self.friction_velocity])


@dataclass(frozen=True)
class Plane:
    point: np.ndarray   # (3,)
    normal: np.ndarray  # (3,), unit


@dataclass(frozen=True)
class HoleBlock:
    entry: np.ndarray   # (3,)
    axis: np.ndarray    # (3,), unit
    radius: float
    depth: float
    chamfer: float
    width: float        # side of the square face
    thickness: float    # along -axis

    def across(self) -> np.ndarray:
        """The block's first edge direction across the axis (the second is axis x across)."""
        reference = np.array([0.0, 1.0, 0.0]) if abs(self.axis[0]) > math.cos(math.radians(25.0)) else \
            np.array([1.0, 0.0, 0.0])
        across = reference - reference.dot(self.axis) * self.axis
        return across / np.linalg.norm(across)


# The layout of `Scene.arrays`, shared with plant_step.cpp: per plane point (3), normal (3); per hole entry (3),
# axis (3), across (3), radius, depth, chamfer, width, thickness.
PLANE_SIZE, HOLE_SIZE, CONTACT_SIZE = 6, 14, 5


@dataclass(frozen=True)
class Scene:
    """What the tool may touch, and how; `Scene()` is empty: the plant then has no contact at all."""

    contact: ContactLaw | None = None
    planes: tuple[Plane, ...] = ()
    holes: tuple[HoleBlock, ...] = ()
    source: str = "empty scene"

    @property
    def is_empty(self) -> bool:
        return not (self.planes or self.holes)

    def moved(self, offset) -> "Scene":
        """The scene translated by offset (3,) in the world (`scene.offset` of the plant's parameters)."""
        offset = np.asarray(offset, dtype=float)
        if not offset.any():
            return self
        return Scene(self.contact,
                     tuple(Plane(plane.point + offset, plane.normal) for plane in self.planes),
                     tuple(HoleBlock(hole.entry + offset, hole.axis, hole.radius, hole.depth, hole.chamfer,
                                     hole.width, hole.thickness) for hole in self.holes),
                     f"{self.source} moved by {offset.tolist()}")

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(planes (n, 6), holes (m, 14), contact law (5,)) as the C++ step reads them (the layout above)."""
        planes = np.array([np.concatenate([plane.point, plane.normal]) for plane in self.planes]).reshape(-1,
                                                                                                          PLANE_SIZE)
        holes = np.array([np.concatenate([hole.entry, hole.axis, hole.across(),
                                          [hole.radius, hole.depth, hole.chamfer, hole.width, hole.thickness]])
                          for hole in self.holes]).reshape(-1, HOLE_SIZE)
        law = self.contact.array() if self.contact is not None else np.zeros(CONTACT_SIZE)
        return planes, holes, law

    @classmethod
    def from_dict(cls, document: Mapping[str, Any], source: str = "scene") -> "Scene":
        """A scene from the mapping under a file's top-level `scene:` key; ParameterError naming what is wrong."""
        if not isinstance(document, Mapping):
            raise ParameterError(f"{source}: 'scene' must be a mapping of {', '.join(_SCENE_KEYS)}")
        refuse_unknown_keys(document, _SCENE_KEYS, f"scene {source}")
        planes = tuple(_plane(entry, f"{source}, plane {number}")
                       for number, entry in enumerate(_entries(document, "planes", source), start=1))
        holes = tuple(_hole(entry, f"{source}, hole {number}")
                      for number, entry in enumerate(_entries(document, "holes", source), start=1))
        contact = document.get("contact")
        if contact is None and (planes or holes):
            raise ParameterError(f"{source}: a scene with planes or holes needs its 'contact' law "
                                 f"({', '.join(CONTACT_SCHEMA)})")
        law = None if contact is None else ContactLaw(**_checked(contact, CONTACT_SCHEMA, f"{source}, contact"))
        return cls(law, planes, holes, source)

    @classmethod
    def from_yaml(cls, path: str | Path) -> "Scene":
        document = read_yaml_file(path, "scene file")
        if not isinstance(document, Mapping) or set(document) != {"scene"}:
            raise ParameterError(f"{path}: a scene file holds one top-level 'scene:' mapping")
        return cls.from_dict(document["scene"] or {}, str(path))


EMPTY_SCENE = Scene()


def load_scene(name_or_path: str | Path) -> Scene:
    """A scene file: a path, else the name of a shipped one (fpr_sim/config/scenes/<name>.yaml, e.g. 'wall')."""
    path = Path(name_or_path)
    if not path.is_file():
        name = path.name if path.suffix == ".yaml" else f"{path.name}.yaml"
        try:
            path = config_path(f"{_SCENE_FOLDER}/{name}", "fpr_sim")
        except FileNotFoundError as error:
            raise ParameterError(f"scene '{name_or_path}' is neither a file nor a shipped scene ({error})") from error
    return Scene.from_yaml(path)


def _entries(document: Mapping[str, Any], key: str, source: str) -> list:
    entries = document.get(key) or []
    if not isinstance(entries, list):
        raise ParameterError(f"{source}: '{key}' must be a list of mappings")
    return entries


def _checked(entry: Any, schema: Mapping[str, ParameterSpec], where: str) -> dict[str, Any]:
    if not isinstance(entry, Mapping):
        raise ParameterError(f"{where}: expected a mapping of {', '.join(schema)}")
    return check_parameters(entry, schema, where)


def _unit(vector, name: str, where: str) -> np.ndarray:
    vector = np.asarray(vector, dtype=float)
    norm = float(np.linalg.norm(vector))
    if norm < 1e-6:
        raise ParameterError(f"{where}: '{name}' = {vector.tolist()} has no direction")
    return vector / norm


def _plane(entry: Any, where: str) -> Plane:
    values = _checked(entry, PLANE_SCHEMA, where)
    return Plane(np.asarray(values["point"]), _unit(values["normal"], "normal", where))


def _hole(entry: Any, where: str) -> HoleBlock:
    values = _checked(entry, HOLE_SCHEMA, where)
    width, thickness = values["block_size"]
    radius, depth, chamfer = values["radius"], values["depth"], values["chamfer"]
    if not (depth < thickness and radius + chamfer < width / 2.0 and chamfer < depth):
        raise ParameterError(f"{where}: the hole (radius {radius} + chamfer {chamfer}, depth {depth}) must fit "
                             f"inside its block (side {width}, thickness {thickness}) with the chamfer shallower "
                             "than the hole")
    return HoleBlock(np.asarray(values["entry"]), _unit(values["axis"], "axis", where), radius, depth, chamfer,
                     width, thickness)

"""The limits of a plausible robot state: a reset beyond them is refused, and the simulator never publishes one.

They bound what the robot can physically do, far beyond any mission but well below what a
diverging integration reaches: the platform within MAX_POSITION_M of the origin, linear rates
below MAX_SPEED_M_S, angular and leg rates below MAX_ANGULAR_RATE_RAD_S, every angle within
[-pi, pi], the middle Bryant angle theta of the platform and of each drone strictly inside
(-pi/2, pi/2) (where T(eta) of eq. 20 is invertible), and the legs within |q_i| <= pi/2 (the
auto-collision limit of section II-B.2).
"""
from __future__ import annotations

import math

import numpy as np

from fpr_control.common.compiled import kernel
from fpr_control.maths.reduced_model import PASSIVE_COORDINATE_NAMES

MAX_POSITION_M = 1000.0
MAX_SPEED_M_S = 50.0
MAX_ANGULAR_RATE_RAD_S = 100.0

COORDINATE_NAMES = PASSIVE_COORDINATE_NAMES + tuple(f"{angle}{i}" for i in (1, 2, 3)
                                                    for angle in ("phi", "theta", "psi"))
# (which vector, indices, bound, bound excluded, unit)
_LIMITS = (("q", np.arange(0, 3), MAX_POSITION_M, False, "m"),
           ("q", np.arange(3, 18), math.pi, False, "rad"),
           ("q", np.array([4, 10, 13, 16]), math.pi / 2, True, "rad"),  # theta of the platform and drones 1..3
           ("q", np.arange(6, 9), math.pi / 2 + 1e-9, False, "rad"),
           ("q_dot", np.arange(0, 3), MAX_SPEED_M_S, False, "m/s"),
           ("q_dot", np.arange(3, 18), MAX_ANGULAR_RATE_RAD_S, False, "rad/s"))


def _coordinate_bounds() -> tuple[np.ndarray, np.ndarray]:
    """_LIMITS per coordinate: (2, 18) inclusive and (2, 18) strict bounds on the magnitudes, rows q and q_dot
    (inf where a coordinate has none), for `within_limits`."""
    inclusive, strict = np.full((2, 18), np.inf), np.full((2, 18), np.inf)
    for vector, indices, bound, excluded, _ in _LIMITS:
        target = (strict if excluded else inclusive)[0 if vector == "q" else 1]
        target[indices] = np.minimum(target[indices], bound)
    return inclusive, strict


_INCLUSIVE_BOUNDS, _STRICT_BOUNDS = _coordinate_bounds()


@kernel
def within_limits(q, q_dot, inclusive, strict) -> bool:
    """Whether every |q_i| <= inclusive[0, i] and < strict[0, i], and |q_dot_i| the same against row 1 (NaN fails):
    the simulator's per-step check, one pass without allocations."""
    for i in range(q.shape[0]):
        position, rate = abs(q[i]), abs(q_dot[i])
        if not (position <= inclusive[0, i] and position < strict[0, i]
                and rate <= inclusive[1, i] and rate < strict[1, i]):
            return False
    return True


@kernel
def within_magnitude(values, limit: float) -> bool:
    """Whether every |value| <= limit (NaN fails): the one-pass check of a message's numbers (ros_interface)."""
    for value in values.flat:
        if not abs(value) <= limit:
            return False
    return True


def state_violation(q: np.ndarray, q_dot: np.ndarray) -> str | None:
    """None if (q, q_dot), 18 values each, is plausible, else which value breaks which limit (NaN breaks all)."""
    vectors = {"q": np.asarray(q, dtype=float), "q_dot": np.asarray(q_dot, dtype=float)}
    if vectors["q"].shape == vectors["q_dot"].shape == (18,) and within_limits(
            vectors["q"], vectors["q_dot"], _INCLUSIVE_BOUNDS, _STRICT_BOUNDS):
        return None
    for vector, indices, bound, excluded, unit in _LIMITS:  # which limit, worked out only for a refused state
        magnitude = np.abs(vectors[vector][indices])
        over = np.flatnonzero(~(magnitude < bound) if excluded else ~(magnitude <= bound))
        if over.size:
            index = indices[over[0]]
            name = COORDINATE_NAMES[index] + ("_dot" if vector == "q_dot" else "")
            interval = f"({-bound:g}, {bound:g})" if excluded else f"[{-bound:g}, {bound:g}]"
            return f"{name} = {vectors[vector][index]:.6g} {unit} outside {interval}"
    return None

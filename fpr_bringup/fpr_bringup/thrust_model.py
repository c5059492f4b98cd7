"""Maps a drone's collective thrust u1 [N] to PX4's normalised SET_ATTITUDE_TARGET thrust (0..1).

SET_ATTITUDE_TARGET.thrust is "collective thrust, normalized to 0 .. 1" (MAVLink common.xml,
message #82); PX4 puts it, negated, into thrust_body[2] of its attitude or rate setpoint and
its mixer turns it into motor commands. PX4 has no notion of newtons there, so the bridge needs
a scaling, and two are in use:

- ``max_thrust``: normalised = u1 / max_thrust_N, with max_thrust_N the collective thrust at
  full throttle (the mapping Aerostack2 uses). It is linear in force only if PX4's motor model
  is linearised (THR_MDL_FAC set for the propulsion).
- ``hover``: normalised = hover_throttle * u1 / (mass_kg * g), linear through the hover point;
  hover_throttle is PX4's MPC_THR_HOVER (or the hover thrust PX4 estimates), mass_kg the mass
  the drone lifts at that throttle (for the FPR: its own mass plus its share of platform and
  legs, when the hover throttle was identified on the assembled robot).

Users of other bridges found thrust silently ignored until a scaling was configured, so here a
missing or implausible scaling is a start-up ValueError naming the parameter and the accepted
range, never a silent default. Outputs are clamped to [0, 1] and every clamp is reported.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

GRAVITY = 9.81  # m/s^2, DESIGN.md's g

MAX_THRUST_RANGE_N = (1.0, 1000.0)
HOVER_THROTTLE_RANGE = (0.05, 0.95)
MASS_RANGE_KG = (0.05, 100.0)
MODELS = ("max_thrust", "hover")


@dataclass(frozen=True)
class NormalisedThrust:
    """One mapped thrust: the value to send, the unclamped value, and whether it was clamped."""

    value: float
    unclamped: float
    clamped: bool


def _number(params: Mapping, key: str, prefix: str, bounds: tuple[float, float], unit: str, needed_for: str) -> float:
    low, high = bounds
    accepted = f"accepted range {low:g} <= {key} <= {high:g}{unit}"
    if key not in params or params[key] is None:
        raise ValueError(f"{prefix}{key} is missing: it is required by {needed_for} ({accepted})")
    value = params[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{prefix}{key} = {value!r} is not a number ({accepted})")
    value = float(value)
    if not math.isfinite(value) or not low <= value <= high:
        raise ValueError(f"{prefix}{key} = {value!r} is implausible: {accepted}")
    return value


@dataclass(frozen=True)
class ThrustModel:
    """A validated scaling from newtons to normalised thrust; build it with `from_params`."""

    model: str
    full_throttle_force_N: float  # u1 that maps to normalised thrust 1.0

    @classmethod
    def from_params(cls, params: Mapping, prefix: str = "thrust_model.") -> ThrustModel:
        """Build from {'model': 'max_thrust', 'max_thrust_N': ...} or
        {'model': 'hover', 'hover_throttle': ..., 'mass_kg': ...}; `prefix` names the keys in errors."""
        if not isinstance(params, Mapping):
            raise ValueError(f"{prefix.rstrip('.')} must be a mapping with a 'model' key "
                             f"(one of {', '.join(MODELS)}), got {params!r}")
        model = params.get("model")
        if model not in MODELS:
            raise ValueError(f"{prefix}model = {model!r}: expected one of {', '.join(MODELS)}")
        if model == "max_thrust":
            max_thrust = _number(params, "max_thrust_N", prefix, MAX_THRUST_RANGE_N, " N", "model 'max_thrust'")
            return cls(model=model, full_throttle_force_N=max_thrust)
        hover_throttle = _number(params, "hover_throttle", prefix, HOVER_THROTTLE_RANGE, "", "model 'hover'")
        mass = _number(params, "mass_kg", prefix, MASS_RANGE_KG, " kg", "model 'hover'")
        # hover_throttle * u1 / (m g) reaches 1 at u1 = m g / hover_throttle.
        return cls(model=model, full_throttle_force_N=mass * GRAVITY / hover_throttle)

    def normalise(self, thrust_N: float) -> NormalisedThrust:
        """Normalised thrust of u1 = thrust_N, clamped to [0, 1]; the caller rejects non-finite input."""
        unclamped = float(thrust_N) / self.full_throttle_force_N
        value = min(max(unclamped, 0.0), 1.0)
        return NormalisedThrust(value=value, unclamped=unclamped, clamped=value != unclamped)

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
missing or implausible scaling is a start-up ParameterError (a ValueError) naming the
parameter and the accepted range (parameters.THRUST_MODEL_SCHEMA), never a silent default.
Outputs are clamped to [0, 1] and every clamp is reported.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

from fpr_control.common.parameter_spec import ParameterError, refuse_unknown_keys

from .parameters import THRUST_MODEL_KEYS, THRUST_MODEL_SCHEMA

GRAVITY = 9.81  # m/s^2, the g of docs/conventions.md
MODELS = tuple(THRUST_MODEL_KEYS)


@dataclass(frozen=True)
class NormalisedThrust:
    """One mapped thrust: the value to send, the unclamped value, and whether it was clamped."""

    value: float
    unclamped: float
    clamped: bool


@dataclass(frozen=True)
class ThrustModel:
    """A validated scaling from newtons to normalised thrust; build it with `from_params`."""

    model: str
    full_throttle_force_N: float  # u1 that maps to normalised thrust 1.0

    @classmethod
    def from_params(cls, params: Mapping, prefix: str = "thrust_model.") -> ThrustModel:
        """Build from {'model': 'max_thrust', 'max_thrust_N': ...} or
        {'model': 'hover', 'hover_throttle': ..., 'mass_kg': ...} (parameters.THRUST_MODEL_SCHEMA);
        `prefix` names the keys in errors (e.g. 'vehicle2.thrust_model.')."""
        if not isinstance(params, Mapping):
            raise ParameterError(f"parameter '{prefix.rstrip('.')}' = {params!r}: expected a mapping with a "
                                 f"'model' key (one of {', '.join(MODELS)})")
        refuse_unknown_keys(params, THRUST_MODEL_SCHEMA, f"thrust model '{prefix.rstrip('.')}'")
        model = THRUST_MODEL_SCHEMA["model"].check(prefix + "model", params.get("model"))
        values = {key: THRUST_MODEL_SCHEMA[key].check(prefix + key, params.get(key))
                  for key in THRUST_MODEL_KEYS[model]}
        if model == "max_thrust":
            return cls(model=model, full_throttle_force_N=values["max_thrust_N"])
        # hover_throttle * u1 / (m g) reaches 1 at u1 = m g / hover_throttle.
        return cls(model=model, full_throttle_force_N=values["mass_kg"] * GRAVITY / values["hover_throttle"])

    def normalise(self, thrust_N: float) -> NormalisedThrust:
        """Normalised thrust of u1 = thrust_N, clamped to [0, 1]; the caller rejects non-finite input."""
        unclamped = float(thrust_N) / self.full_throttle_force_N
        value = min(max(unclamped, 0.0), 1.0)
        return NormalisedThrust(value=value, unclamped=unclamped, clamped=value != unclamped)

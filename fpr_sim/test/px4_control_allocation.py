"""PX4's quad-X control allocation, written from PX4's sources for the fake PX4 of the tests, apart from fpr_sim's.

The fake PX4 (fake_px4_hil) mixes with this, never with fpr_sim.px4.rotor_model: were it to use the plant's
own mixer, a sign error there would cancel out. What PX4 does (PX4-Autopilot, src/modules/control_allocator):
- Geometry: the quad-X of ROMFS airframes 4001_gz_x500 / 10016_none_iris, CA_ROTORn_PX/PY in FRD and
  CA_ROTORn_KM: rotor 0 front-right KM > 0, 1 rear-left KM > 0, 2 front-left KM < 0, 3 rear-right KM < 0
  (module.yaml: "Use a positive value for a rotor with CCW rotation").
- Effectiveness (ActuatorEffectivenessRotors::computeEffectivenessMatrix): per rotor, rows 0..2 the moment
  ct * (position x axis) - ct * km * axis and rows 3..5 the thrust ct * axis, axis (0, 0, -1) in FRD:
  torque = r x F + km * spin * thrust along +z FRD, F the rotor's thrust along -z FRD.
- Allocation (ControlAllocationPseudoInverse): actuator setpoints = pinv(effectiveness) @ (torque, thrust),
  clipped to the motors' 0..1; the output of a motor is the inverse of THR_MDL_FAC's thrust curve
  (relative thrust = (1 - f) u + f u^2) of its setpoint.
Here ct is the rotor's maximum thrust, so a setpoint is the rotor's share of its maximum thrust and
torque and thrust are physical (N m, N), where PX4 normalises them: the same allocation, scaled.
"""
from __future__ import annotations

import math

import numpy as np

from fpr_sim.px4.hil_config import RotorParameters

# (front +1 / rear -1, right +1 / left -1, KM sign) of PX4's rotors 0..3, from the airframes above.
PX4_QUAD_X = ((1.0, 1.0, 1.0), (-1.0, -1.0, 1.0), (1.0, -1.0, -1.0), (-1.0, 1.0, -1.0))
ROTOR_AXIS_FRD = np.array([0.0, 0.0, -1.0])


def ca_rotor_parameters(rotor: RotorParameters) -> dict[str, float]:
    """PX4's CA_ROTOR* parameters of this quad-X: the rotors at (+-arm / sqrt 2, +-arm / sqrt 2) in FRD."""
    offset = rotor.arm_length / math.sqrt(2.0)
    values: dict[str, float] = {"CA_ROTOR_COUNT": 4}
    for i, (front, right, km_sign) in enumerate(PX4_QUAD_X):
        values.update({f"CA_ROTOR{i}_PX": front * offset, f"CA_ROTOR{i}_PY": right * offset,
                       f"CA_ROTOR{i}_KM": km_sign * rotor.drag_torque_coefficient})
    return values


def effectiveness_frd(rotor: RotorParameters) -> np.ndarray:
    """(6, 4): torque (FRD, N m) and thrust (FRD, N) per unit setpoint of each rotor, PX4's layout."""
    parameters = ca_rotor_parameters(rotor)
    ct = rotor.max_rotor_thrust
    matrix = np.empty((6, 4))
    for i in range(4):
        position = np.array([parameters[f"CA_ROTOR{i}_PX"], parameters[f"CA_ROTOR{i}_PY"], 0.0])
        km = parameters[f"CA_ROTOR{i}_KM"]
        matrix[:3, i] = ct * np.cross(position, ROTOR_AXIS_FRD) - ct * km * ROTOR_AXIS_FRD
        matrix[3:, i] = ct * ROTOR_AXIS_FRD
    return matrix


class Px4QuadXAllocation:
    """Collective thrust (N, along -z FRD) and torque (FRD, N m) -> the four motor outputs 0..1, as PX4 allocates."""

    def __init__(self, rotor: RotorParameters) -> None:
        self.thrust_curve = rotor.thrust_curve
        self.mix = np.linalg.pinv(effectiveness_frd(rotor))

    def outputs(self, thrust: float, torque_frd) -> np.ndarray:
        setpoint = np.concatenate([np.asarray(torque_frd, dtype=float), [0.0, 0.0, -float(thrust)]])
        relative = np.clip(self.mix @ setpoint, 0.0, 1.0)
        f = self.thrust_curve
        if f == 0.0:
            return relative
        return (-(1.0 - f) + np.sqrt((1.0 - f) ** 2 + 4.0 * f * relative)) / (2.0 * f)

"""Quad-X rotor model: PX4's four normalised motor outputs -> the plant's thrust u1 and torques tau (drone FLU frame).

PX4's side, as relied on here (PX4-Autopilot sources):
- HIL_ACTUATOR_CONTROLS.controls[i] is PX4's actuator output i (simulator_mavlink/SimulatorMavlink.cpp,
  `actuator_controls_from_outputs`: controls[i] = actuator_outputs.output[i], zero while disarmed); the
  quad-X airframes map output i to motor i + 1 (PWM_MAIN_FUNCn = 100 + n, e.g. ROMFS
  init.d-posix/airframes/10016_none_iris), i.e. to control-allocation rotor i. Motor outputs are 0..1.
- Rotor geometry of PX4's quad-X (4001_gz_x500, 10016_none_iris; CA_ROTORn_PX/PY in FRD, KM):
  rotor 0 front-right (+x, +y) KM > 0, rotor 1 rear-left (-x, -y) KM > 0, rotor 2 front-left
  (+x, -y) KM < 0, rotor 3 rear-right (-x, +y) KM < 0; KM > 0 is a CCW rotor (control_allocator
  module.yaml: "Torque = KM * Thrust. Use a positive value for a rotor with CCW rotation").
- Moment of a rotor (control_allocator/VehicleActuatorEffectiveness/ActuatorEffectivenessRotors.cpp):
  moment = ct * (position x axis) - ct * km * axis, with thrust along axis = (0, 0, -1) in FRD.
- Thrust curve (PX4 THR_MDL_FAC): relative thrust = (1 - f) u + f u^2 of the output u.

Model: rotor i's thrust target is max_rotor_thrust * ((1 - f) u_i + f u_i^2); its thrust follows the
target through a first-order lag of time constant motor_time_constant (exact discretisation over a
step, the command held); rotor i's reaction torque is KM_i * thrust_i. The wrench is PX4's
effectiveness above, built in FRD and brought to the drone's FLU frame by fpr_control.interface.frames (the one
ENU/NED module): u1 = sum of the thrusts along +z_FLU, tau = the moments in FLU. Parameters: the
`rotor` block of fpr_sim/config/px4_sitl.yaml (fpr_sim.px4.hil_config.RotorParameters).
"""
from __future__ import annotations

import math

import numpy as np

from fpr_control.interface.frames import frd_to_flu

from fpr_sim.px4.hil_config import RotorParameters

__all__ = ["QuadXRotors", "ROTOR_DIRECTIONS_FRD", "SPIN", "px4_parameters"]

# Unit (x, y) of each rotor in FRD (times arm_length / sqrt 2) and the sign of its KM, PX4 quad-X order.
ROTOR_DIRECTIONS_FRD = np.array([[1.0, 1.0], [-1.0, -1.0], [1.0, -1.0], [-1.0, 1.0]])
SPIN = np.array([1.0, 1.0, -1.0, -1.0])  # +1: CCW seen from above (KM > 0)
_AXIS_FRD = np.array([0.0, 0.0, -1.0])


def _effectiveness_flu(rotor: RotorParameters) -> np.ndarray:
    """(4, 4): [u1, tau_x, tau_y, tau_z] (FLU) per newton of each rotor's thrust."""
    matrix = np.empty((4, 4))
    offset = rotor.arm_length / math.sqrt(2.0)
    for i, ((x, y), spin) in enumerate(zip(ROTOR_DIRECTIONS_FRD * offset, SPIN)):
        moment_frd = np.cross([x, y, 0.0], _AXIS_FRD) - spin * rotor.drag_torque_coefficient * _AXIS_FRD
        matrix[0, i] = frd_to_flu(_AXIS_FRD)[2]  # the thrust acts along the axis: +z_FLU
        matrix[1:, i] = frd_to_flu(moment_frd)
    return matrix


def px4_parameters(rotor: RotorParameters) -> dict[str, float]:
    """The PX4 parameters that make PX4's control allocation match this rotor model (name -> value):
    quad-X geometry (CA_ROTOR_COUNT, CA_ROTORn_PX/PY in FRD, CA_ROTORn_KM) and thrust curve (THR_MDL_FAC)."""
    offset = rotor.arm_length / math.sqrt(2.0)
    values: dict[str, float] = {"CA_ROTOR_COUNT": 4, "THR_MDL_FAC": rotor.thrust_curve}
    for i, ((x, y), spin) in enumerate(zip(ROTOR_DIRECTIONS_FRD * offset, SPIN)):
        values.update({f"CA_ROTOR{i}_PX": float(x), f"CA_ROTOR{i}_PY": float(y),
                       f"CA_ROTOR{i}_KM": float(spin * rotor.drag_torque_coefficient)})
    return values


class QuadXRotors:
    """One drone's four rotors: normalised outputs in, (u1, tau) out; holds the rotor thrusts (the lag's state)."""

    def __init__(self, rotor: RotorParameters, thrusts=None) -> None:
        self.rotor = rotor
        self.effectiveness = _effectiveness_flu(rotor)
        self._inverse = np.linalg.inv(self.effectiveness)
        self.thrusts = np.zeros(4) if thrusts is None else np.array(thrusts, dtype=float)
        self.target = self.thrusts.copy()

    # ------------------------------------------------------------ outputs <-> thrust
    def thrust_targets(self, outputs) -> np.ndarray:
        """Rotor thrust targets [N] of four outputs; ValueError unless they are 4 finite numbers in [-1, 1].

        Negative outputs (HIL_ACTUATOR_CONTROLS' range is -1..1, a motor's 0..1) give no thrust."""
        u = np.asarray(outputs, dtype=float)
        if u.shape != (4,) or not np.all(np.isfinite(u)) or np.any(np.abs(u) > 1.0):
            raise ValueError(f"motor outputs must be 4 finite numbers in [-1, 1], got {np.asarray(outputs).tolist()}")
        u = np.clip(u, 0.0, 1.0)
        f = self.rotor.thrust_curve
        return self.rotor.max_rotor_thrust * ((1.0 - f) * u + f * u * u)

    def outputs_for_thrusts(self, thrusts) -> np.ndarray:
        """Inverse of `thrust_targets` on [0, max_rotor_thrust]: the outputs that hold these rotor thrusts."""
        relative = np.clip(np.asarray(thrusts, dtype=float) / self.rotor.max_rotor_thrust, 0.0, 1.0)
        f = self.rotor.thrust_curve
        if f == 0.0:
            return relative
        return (-(1.0 - f) + np.sqrt((1.0 - f) ** 2 + 4.0 * f * relative)) / (2.0 * f)

    def outputs_for(self, u1: float, tau) -> np.ndarray:
        """The four outputs whose steady wrench is (u1, tau): the mixer's inverse (e.g. the hover output)."""
        thrusts = self._inverse @ np.concatenate([[float(u1)], np.asarray(tau, dtype=float)])
        return self.outputs_for_thrusts(thrusts)

    # ------------------------------------------------------------ dynamics
    def command(self, outputs) -> None:
        """Hold new outputs (PX4's latest HIL_ACTUATOR_CONTROLS); ValueError keeps the previous ones."""
        self.target = self.thrust_targets(outputs)

    def advance(self, dt: float) -> None:
        """Rotor thrusts after dt of the held command (first-order lag, exact)."""
        tc = self.rotor.motor_time_constant
        blend = 1.0 if tc == 0.0 else -math.expm1(-dt / tc)
        self.thrusts += (self.target - self.thrusts) * blend

    def wrench(self, thrusts=None) -> tuple[float, np.ndarray]:
        """(u1 [N], tau (3,) [N m] in FLU) of the rotor thrusts (default: the current ones)."""
        w = self.effectiveness @ (self.thrusts if thrusts is None else np.asarray(thrusts, dtype=float))
        return float(w[0]), w[1:]

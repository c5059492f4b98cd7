"""The rotors between a controller's command and the plant: per drone a first-order lag, gain errors, a thrust limit.

Per drone i (parameters actuator.*, the plant's only), for each of its four inputs c (thrust u1 and
the torques u2..u4) with gain g (thrust_gain or torque_gain):

    y[k] = a_i y[k-1] + (1 - a_i) g c[k],   a_i = exp(-dt / time_constant_i)   (0 when time_constant_i = 0)
    thrust: y[k] = min(y[k], max_thrust_i)   (when max_thrust_i > 0)

the exact discretisation of tau_i y' = g c - y for a command held over each step: y[k] is the
lag's output at the end of step k, which the plant holds over the step (so a time constant of 0 is
no lag at all, and the defaults deliver the command exactly). The thrust limit clips the lag's
state, as saturated rotors cannot spin beyond it. The lag starts at rest at its first command, that
of a robot which was already hovering.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from fpr_control.common.compiled import kernel
from fpr_control.common.parameters import RobotParameters

__all__ = ["Actuators", "ActuatorKernel", "actuate_into"]

# What a compiled loop reads: per drone the lag's decay a, the gains, the limit (inf: none), the lag's state and
# whether it holds one (started[0]).
ActuatorKernel = namedtuple("ActuatorKernel", "decay thrust_gain torque_gain max_thrust thrust torque started")


class Actuators:
    """The rotors of the three drones (module docstring); `apply(step, commands)` once per control step."""

    def __init__(self, params: RobotParameters) -> None:
        dt = params.dt
        self.decay = np.array([math.exp(-dt / tau) if tau > 0.0 else 0.0 for tau in params.actuator_time_constant])
        self.thrust_gain = np.array(params.actuator_thrust_gain)
        self.torque_gain = np.array(params.actuator_torque_gain)
        self.max_thrust = np.array([limit if limit > 0.0 else math.inf for limit in params.actuator_max_thrust])
        # Off (the default): the command goes to the plant as it is, and the loops skip the kernel.
        self.active = bool(np.any(self.decay) or np.any(self.thrust_gain != 1.0) or np.any(self.torque_gain != 1.0)
                           or np.any(np.isfinite(self.max_thrust)))
        self._record = ActuatorKernel(self.decay, self.thrust_gain, self.torque_gain, self.max_thrust, np.zeros(3),
                                      np.zeros((3, 3)), np.zeros(1, dtype=np.bool_))
        self._last_step: int | None = None

    def apply(self, step: int, commands: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """What the rotors deliver over step `step` (the step after the last one applied, or the first) for
        `commands` = (thrust u1 (3,), torques (3, 3)): fresh arrays (thrust, torques)."""
        if self._last_step is not None and step != self._last_step + 1:
            raise ValueError(f"actuators: step {step} after step {self._last_step}; the lag runs one step at a time")
        thrust = np.array(commands[0], dtype=float)
        torque = np.array(commands[1], dtype=float)
        if thrust.shape != (3,) or torque.shape != (3, 3):
            raise ValueError(f"expected a thrust of shape (3,) and torques (3, 3), got {thrust.shape}, {torque.shape}")
        if self.active:
            actuate_into(self._record, thrust, torque, thrust, torque)
        self._last_step = step
        return thrust, torque

    def kernel_record(self) -> ActuatorKernel:
        """The rotors as `actuate_into` reads them (their state changes in place)."""
        return self._record


@kernel
def actuate_into(rotors, thrust, torque, applied_thrust, applied_torque):
    """One step of the rotors (an `ActuatorKernel`) for the commands (thrust, torque) into the applied ones (which
    may be the same arrays)."""
    for i in range(3):
        a, b = rotors.decay[i], 1.0 - rotors.decay[i]
        target = rotors.thrust_gain[i] * thrust[i]
        lagged = a * rotors.thrust[i] + b * target if rotors.started[0] else target
        rotors.thrust[i] = min(lagged, rotors.max_thrust[i])
        applied_thrust[i] = rotors.thrust[i]
        for j in range(3):
            target = rotors.torque_gain[i] * torque[i, j]
            rotors.torque[i, j] = a * rotors.torque[i, j] + b * target if rotors.started[0] else target
            applied_torque[i, j] = rotors.torque[i, j]
    rotors.started[0] = True

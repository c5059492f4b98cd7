"""What a controller believes of its measurement delay and rotor lag: the state predicted over the delay.

A Smith-predictor-like compensation of the true world's latency and rotor lag (docs/robustness.md,
"Controllers that cope"), from the controller's own beliefs only (`control.believed_latency_s`,
`control.believed_drone_latency_s`, `control.believed_rotor_time_constant_s`; all 0: not used).

Each controller keeps the accelerations its own commands were believed to give, newest first
(`delivered` (k + 2, m), k the believed delay in control periods): the acceleration its model
predicted for the command, through the believed first-order rotor lag, discretised as the rotors
are (y_j = a y_(j-1) + (1 - a) c_j, a = exp(-dt / tau), held over step j). A measurement k periods
old is then carried to now by the double integrator with each of the last k steps' acceleration
(plus the observer's estimate of what the model misses) held over its step, which is exact for
such piecewise-constant accelerations; the disturbance observer compares the measured rates with
the acceleration of k + 1 steps ago, the command that moved them, so neither the delay nor the
lag looks like a disturbance to it.
"""
from __future__ import annotations

import math

import numpy as np

from fpr_control.common.compiled import kernel


def delay_steps(latency: float, dt: float) -> int:
    """A believed latency (s) in whole control periods of dt (s)."""
    return int(round(latency / dt))


def delivered_history(latency: float, dt: float, width: int) -> np.ndarray:
    """A zeroed `delivered` history for a believed latency (s): k + 2 rows of width accelerations, the newest
    first (the k steps since the measurement, the one that moved it and the one before, for the slope)."""
    return np.zeros((delay_steps(latency, dt) + 2, width))


@kernel
def lag_decay(time_constant, dt):
    """a = exp(-dt / tau) of the believed rotor lag; 0 (the command delivered as it is) for tau = 0."""
    return math.exp(-dt / time_constant) if time_constant > 0.0 else 0.0


@kernel
def remember_delivered_into(delivered, commanded, decay, started):
    """Shift the history by one step and put at its head the acceleration the believed rotors deliver over this
    step for `commanded` (m,): the lag's output from its last one (row 0); not started, the command itself
    (the rotors start at rest at their first command, a robot already hovering)."""
    for row in range(delivered.shape[0] - 1, 0, -1):
        delivered[row] = delivered[row - 1]
    for j in range(commanded.shape[0]):
        delivered[0, j] = decay * delivered[1, j] + (1.0 - decay) * commanded[j] if started else commanded[j]


@kernel
def predict_over_delay_into(delivered, disturbance, dt, position, rate, predicted_position, predicted_rate):
    """The state (m,) now from the one measured k = len(delivered) - 2 periods ago: each of the last k steps'
    believed acceleration (the history's rows k - 1 .. 0, the oldest first) plus `disturbance` held over its
    step, integrated exactly."""
    predicted_position[:] = position
    predicted_rate[:] = rate
    for row in range(delivered.shape[0] - 3, -1, -1):
        for j in range(position.shape[0]):
            acceleration = delivered[row, j] + disturbance[j]
            predicted_position[j] += dt * predicted_rate[j] + 0.5 * dt * dt * acceleration
            predicted_rate[j] += dt * acceleration

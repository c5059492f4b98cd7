"""The disturbance observer of both controllers: the acceleration a model misses, from measured rates alone.

For a body whose rates v obey v' = a + d, with a the acceleration its model predicts for the
inputs it was given and d what the model misses, the observer keeps its own copy w of v:

    w' = a + d_hat,    d_hat = gain (v - w)    =>    d_hat' = gain (d - d_hat)

so d_hat follows d as a first-order lag of time constant 1/gain, with no acceleration measured
(the passive controller's d is that of eq. 22, the attitude controller's that of eq. 21). Each
component is clamped to +-limit, w held where the bound is met, so a long saturation leaves no
windup; gain 0 keeps d_hat at 0 (the paper's controllers).
"""
from __future__ import annotations

import math

from .compiled import kernel


@kernel
def observe_disturbance_into(rate, copy, estimate, predicted, gain, limit, dt, started):
    """One step of the observer: rate (n,) measured; copy, estimate (n,) its state; predicted (n,): a over the step."""
    if gain <= 0.0:
        estimate[:] = 0.0
        return
    for j in range(rate.shape[0]):
        if started:
            copy[j] += dt * (predicted[j] + estimate[j])
        else:
            copy[j] = rate[j]
        innovation = gain * (rate[j] - copy[j])
        if abs(innovation) > limit:
            innovation = math.copysign(limit, innovation)
            copy[j] = rate[j] - innovation / gain
        estimate[j] = innovation

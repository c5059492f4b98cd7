"""The disturbance observer of both controllers: the acceleration a model misses, from measured rates alone.

For a body whose rates v obey v' = a + d, with a the acceleration its model predicts for the
inputs it was given and d what the model misses (the passive controller's d is that of eq. 22,
the attitude controller's that of eq. 21), the estimate d_hat follows d as the first-order
lag d_hat' = gain (d - d_hat), time constant 1/gain, with no acceleration measured: over an
interval h between two measurements the mean of d is (v_k - v_(k-1)) / h - a, and the lag's exact
solution for an input held over h is

    d_hat_k = d_hat_(k-1) + (1 - exp(-gain h)) (mean d - d_hat_(k-1)),

so the estimate is the same whatever the spacing of the measurements (a loaded computer's late
or bunched updates, a sensor's own rate), and stable for any h (an explicit Euler step would
diverge beyond h = 2 / gain, 25 ms at the attitude observer's gain). h = 0 (a repeated or stale
stamp, or a gap too long to learn from: the caller's `MeasurementClock` decides) changes no
estimate and restarts the history at this measurement. Each component is clamped to +-limit, so
a long saturation leaves no windup; gain 0 keeps d_hat at 0 (the paper's controllers).
"""
from __future__ import annotations

import math

from fpr_control.common.compiled import kernel


@kernel
def observe_disturbance_into(rate, previous_rate, estimate, predicted, gain, limit, dt, started):
    """One step of the observer over the dt (s) since the last measurement; rate (n,) measured now.

    previous_rate, estimate (n,): its state (the rate measured last, d_hat); predicted (n,): a over
    the interval. Not started, or dt <= 0: d_hat is kept and the history starts at this rate.
    """
    if gain <= 0.0:
        estimate[:] = 0.0
        previous_rate[:] = rate
        return
    blend = 1.0 - math.exp(-gain * dt) if started and dt > 0.0 else 0.0
    for j in range(rate.shape[0]):
        if blend > 0.0:
            mean_disturbance = (rate[j] - previous_rate[j]) / dt - predicted[j]
            value = estimate[j] + blend * (mean_disturbance - estimate[j])
            estimate[j] = min(max(value, -limit), limit)
        previous_rate[j] = rate[j]

"""The contact wrench at the tool, felt without a force sensor: the disturbance observer's estimate, mapped and split.

The passive controller's disturbance observer (`passive_controller.disturbance_observer_into`)
estimates d, the accelerations eq. (22) misses, from the measured rates and the thrusts sent. M(q_p) d
is the generalised force the model misses: a contact wrench w at the tool does J_t^T w
(`fpr_control.maths.tool_jacobian`), so the total wrench felt is the one whose J_t^T has the platform
rows of M d (`wrench_of_generalized_force_into`, at the *believed* tool frame, `tool.tip_position` of
the controller's parameters). M d is taken as RNEA(q, 0, d) - RNEA(q, 0, 0), without forming M.

What else the model misses (the drag it does not know, a mass error) is in it too. It is separated
as a slow bias b: a first-order low-pass of the total, time constant `interaction.bias_time_constant_s`,
learnt while the tool is free and frozen while it may touch (a contact phase of the mission); the
contact wrench is the total less b. It is not frozen by the force it feels: a model error larger than
any threshold at the start (a 10 % mass error is 7 N) would then never be learnt. An unexpected
contact is therefore taken into the bias over its time constant, after it was reported
(`contact_monitor` reports it within 50 ms).
The bias holds the model error of the pose and speed where contact began, so the separation is as
good as the model error stays constant during the contact: at rest the unknown drag is zero and b
holds what the model gets wrong statically; sliding at v adds the drag A v per drone, which is
not separated (docs/interaction.md measures it). The estimate lags the true wrench as the observer
does, by 1/observer_gain (0.1 s by default), and carries its noise (gain x rate noise x mass), which
a low-pass of `interaction.estimate_smoothing_s` may take down at the price of its lag.
"""
from __future__ import annotations

import math

import numpy as np

from fpr_control.common.compiled import kernel
from fpr_control.maths.reduced_model import generalized_forces_into
from fpr_control.maths.tool_jacobian import wrench_of_generalized_force_into

# Rows of the estimate's state (3, 6): the total wrench felt, the slow bias, the contact wrench (total - bias).
TOTAL, BIAS, CONTACT = range(3)


@kernel
def missed_generalized_force_into(address, q, disturbance, out):
    """M(q) d (9,): the generalised force behind the accelerations d the model misses, by two RNEA calls."""
    rest, gravity = np.zeros(9), np.empty(9)
    generalized_forces_into(address, q, rest, disturbance, out)
    generalized_forces_into(address, q, rest, rest, gravity)
    for j in range(9):
        out[j] -= gravity[j]


@kernel
def estimate_contact_wrench_into(address, q, disturbance, tip, bias_time_constant, smoothing, dt, started, frozen,
                                 state):
    """One step of the estimate at the passive coordinates q (9,) from the observer's d (9,); state (3, 6).

    frozen: the mission says the tool may touch now (its bias is then held). Not started: the bias
    restarts at zero, as the observer does. dt <= 0 holds the bias. smoothing (s): the contact wrench
    is the total less the bias through a first-order low-pass of that time constant (0: none).
    """
    missed = np.empty(9)
    missed_generalized_force_into(address, q, disturbance, missed)
    wrench_of_generalized_force_into(q, tip, missed, state[TOTAL])
    if not started:
        state[BIAS] = 0.0
    if started and dt > 0.0 and not frozen:
        blend = 1.0 - math.exp(-dt / bias_time_constant)
        for j in range(6):
            state[BIAS, j] += blend * (state[TOTAL, j] - state[BIAS, j])
    keep = math.exp(-dt / smoothing) if started and smoothing > 0.0 and dt > 0.0 else 0.0
    for j in range(6):
        state[CONTACT, j] = keep * state[CONTACT, j] + (1.0 - keep) * (state[TOTAL, j] - state[BIAS, j])

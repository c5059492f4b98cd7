"""Interaction control on top of the passive controller: force along a direction, admittance elsewhere, at the tool.

In a mission's contact phase (`contact_mission`) the passive controller's step (eqs. 33, 26) is
changed in two places, both at the tool frame the controller believes in (`tool.*`):

- **Direct force control along n** (hybrid force/position). The generalised force G of eq. (26)
  exerts along n at the tool, the robot free to move otherwise, Lambda n . J_t M^-1 (G - c), Lambda
  the tool's mass along n (`interaction_wrench_into`). J_t^T (beta n, 0) is added to G so that this
  force is the push F (the setpoint, plus the integral of the force error below), less a damping of
  the tool's measured velocity along n (`interaction.force_damping`), less the slow bias of
  `contact_wrench_estimate` (the model error learnt before contact, so the drag and mass errors stay
  cancelled along n). Whatever eq. (33) asked along n is taken out: its PD, the couplings of the
  other coordinates' PD through M, and the disturbance observer's cancelling of the contact (which
  would push ever harder into the wall). Motion and orientation elsewhere stay the paper's
  controller, its observer cancelling the friction. The force does not depend on where the wall is
  or how stiff it is: neither is known to the controller.
- **Integral of the force error**, once contact is felt (`interaction.force_integral_gain`): the
  projection treats the other directions as free, but friction holds the tool along the wall too, so
  the push settles off the setpoint (5.22 N for 5 N in `fpr_sim/test/test_interaction.py` without
  it); the estimate sees the true contact force when the model is right (the bias is frozen), so an
  integral on the setpoint less the felt push removes that offset.
- **Admittance on the other translational axes** when the phase gives a stiffness K: the reference
  of the tool yields to the felt contact force f (projected off n) through the critically damped
  M_a x'' + D x' + K x = f with M_a = K / w^2, D = 2 M_a w (w = `interaction.admittance_frequency`);
  the offset x enters eq. (33) as a shift of the reference (nu += x'' + Kp x + Kd x'), so at rest the
  tool stands off by f / K.

Why a direct force law along n and not an admittance there (the reference moved by the force
error, the position loop pushing the tool into the wall): the position loop with the observer is
stiff, so an admittance's force is the wall's stiffness times that loop's error, and with the noise
of 1e-2 that error is of the order of a millimetre (the paper mission's mean errors are 1e-3 m),
i.e. about 5 N on the 5e3 N/m wall of `wall_push`, the size of the setpoint. The direct law's
force does not go through the position at all; measured on `wall_push` (docs/interaction.md) it
holds 5 N to 0.23 N RMSE, and to 0.30 N with the wall moved 4 mm from where the mission believes it.
A first try that only replaced the PD along n by a damping (without the projection) settled at
2.5 N with the platform pitched by 0.29 rad: the PD of the other coordinates pushes along n through
the couplings of M.

With the mission free of contact phases and no tool (the default) nothing here runs: the paper's
controller, bit for bit. With a tool, the wrench estimate runs (reported) and changes nothing.
"""
from __future__ import annotations

from collections import namedtuple

import numpy as np

from fpr_control.common.compiled import kernel
from fpr_control.controllers.contact_wrench_estimate import BIAS, CONTACT, estimate_contact_wrench_into
from fpr_control.maths.reduced_model import forward_dynamics_into, generalized_forces_into
from fpr_control.maths.tool_jacobian import tool_jacobian_into
from fpr_control.maths.trajectory import blend_into

# active (1,): 0 off, 1 the wrench estimate only, 2 also the phases' control; ends (N + 1,): the mission's segment
# end times; phases (N, 7): `ContactSchedule.table()`; state (6, 6): the estimate's three rows
# (`contact_wrench_estimate`), the admittance's offset and rate (3 + 3), what the step commanded (force-
# controlled (1/0), the force F, n (3), the segment) and the force error's integral (then zeros); jacobian (6, 9):
# J_t of the step.
InteractionKernel = namedtuple("InteractionKernel", "active ends phases state jacobian")
ADMITTANCE, COMMAND, INTEGRAL = 3, 4, 5
OFF, ESTIMATE, CONTROL = 0.0, 1.0, 2.0


def interaction_record(active: float, ends: np.ndarray, phases: np.ndarray) -> InteractionKernel:
    """The kernel's record: `active` (OFF, ESTIMATE or CONTROL), the segment ends and the phases' table."""
    return InteractionKernel(np.array([active]), np.ascontiguousarray(ends, dtype=float),
                             np.ascontiguousarray(phases, dtype=float), np.zeros((6, 6)), np.zeros((6, 9)))


@kernel
def _phase_at(t, ends, count):
    """The segment at t, and the fraction of it done (0 before it, 1 after the mission, which holds the last)."""
    index = min(max(np.searchsorted(ends, t, side="right") - 1, 0), count - 1)
    fraction = (t - ends[index]) / (ends[index + 1] - ends[index]) if ends.shape[0] > index + 1 else 1.0
    return index, min(max(fraction, 0.0), 1.0)


@kernel
def interaction_acceleration_into(t, dt, q, address, p, disturbance, interaction, started, acceleration):
    """The estimate of this step, the phase's command (`COMMAND` row), and the admittance's shift of nu_1 (9,)."""
    if interaction.active[0] == OFF:
        return
    state, jacobian, phases = interaction.state, interaction.jacobian, interaction.phases
    index, fraction = _phase_at(t, interaction.ends, phases.shape[0])
    phase = phases[index]
    controlling = interaction.active[0] == CONTROL
    tool_jacobian_into(q, p.tool_tip_position, jacobian)
    estimate_contact_wrench_into(address, q, disturbance, p.tool_tip_position, p.bias_time_constant,
                                 p.estimate_smoothing, dt, started, controlling and (phase[0] > 0.0 or phase[6] > 0.0),
                                 state)
    state[COMMAND] = 0.0
    state[COMMAND, 5] = index
    if not controlling:
        return
    if phase[0] > 0.0:
        shape = np.empty(1)
        blend_into(fraction, 0, shape)
        force = phase[1] + (phase[2] - phase[1]) * shape[0]
        state[COMMAND, 0], state[COMMAND, 1] = 1.0, force
        state[COMMAND, 2:5] = phase[3:6]
        felt = -(phase[3] * state[CONTACT, 0] + phase[4] * state[CONTACT, 1] + phase[5] * state[CONTACT, 2])
        if felt > p.contact_threshold and dt > 0.0:   # in contact: integrate, bounded by the largest force
            value = state[INTEGRAL, 0] + dt * p.force_integral_gain * (force - felt)
            state[INTEGRAL, 0] = min(max(value, -p.max_force), p.max_force)
    else:
        state[INTEGRAL, 0] = 0.0
    _admittance_into(phase, state, p, dt, started, acceleration)


@kernel
def _admittance_into(phase, state, p, dt, started, acceleration):
    """The admittance of the motion axes (module docstring), advanced over dt; its shift added to nu_1."""
    offset, rate = state[ADMITTANCE, 0:3], state[ADMITTANCE, 3:6]
    if phase[6] <= 0.0 or not started:
        offset[:], rate[:] = 0.0, 0.0
        return
    omega, direction, felt = p.admittance_frequency, phase[3:6], state[CONTACT, 0:3].copy()
    if phase[0] > 0.0:
        felt -= direction * (direction[0] * felt[0] + direction[1] * felt[1] + direction[2] * felt[2])
    for i in range(3):   # semi-implicit Euler: stable for omega dt < 1
        second = omega * omega * (felt[i] / phase[6] - offset[i]) - 2.0 * omega * rate[i]
        rate[i] += dt * second
        offset[i] += dt * rate[i]
        acceleration[i] += second + p.kp * offset[i] + p.kd * rate[i]


@kernel
def _along_tool(jacobian, direction, vector):
    """n . (J_t vector)[0:3]: the tool's motion along n for a rate or an acceleration of the coordinates (9,)."""
    total = 0.0
    for i in range(3):
        for j in range(9):
            total += direction[i] * jacobian[i, j] * vector[j]
    return total


@kernel
def interaction_wrench_into(address, q, q_dot, p, interaction, acceleration, generalized):
    """In a force phase: generalized (9,) += J_t^T (beta n, 0), so that its force at the tool along n is the push.

    The force a generalised force G exerts along n at a tool held there is Lambda n . J_t M^-1 (G - c), with
    Lambda = 1 / (n . J_t M^-1 J_t^T n) the tool's mass along n (the robot free to move otherwise); G = M nu_1 + c
    exerts Lambda n . J_t nu_1 (J_t_dot q_dot, the tool's centripetal acceleration, is left out: it is small at
    the rates of a contact). beta sets it to F - Lambda k_v v_n - n . b: the push, the damping of the tool's
    velocity along n, and the slow model error b cancelled; whatever nu_1 asked along n (the PD of eq. 33, the
    observer's cancelling of the contact, the couplings of the other coordinates' PD through M) is taken out.
    """
    state = interaction.state
    if interaction.active[0] != CONTROL or state[COMMAND, 0] == 0.0:
        return
    jacobian, direction = interaction.jacobian, state[COMMAND, 2:5].copy()
    column, rest, gravity, response = np.empty(9), np.zeros(9), np.empty(9), np.empty(9)
    for j in range(9):
        column[j] = jacobian[0, j] * direction[0] + jacobian[1, j] * direction[1] + jacobian[2, j] * direction[2]
    generalized_forces_into(address, q, rest, rest, gravity)
    forward_dynamics_into(address, q, rest, column + gravity, response)   # M^-1 J_t^T n
    mass = 1.0 / _along_tool(jacobian, direction, response)
    bias = direction[0] * state[BIAS, 0] + direction[1] * state[BIAS, 1] + direction[2] * state[BIAS, 2]
    beta = state[COMMAND, 1] + state[INTEGRAL, 0] - mass * (p.force_damping * _along_tool(jacobian, direction, q_dot)
                                       + _along_tool(jacobian, direction, acceleration)) - bias
    for j in range(9):
        generalized[j] += beta * column[j]


def contact_wrench(record: InteractionKernel) -> np.ndarray:
    """The contact wrench estimated at the last step (6,), force then torque at the tool, world frame."""
    return record.state[CONTACT].copy()


__all__ = ["InteractionKernel", "interaction_record", "interaction_acceleration_into", "interaction_wrench_into",
           "contact_wrench", "OFF", "ESTIMATE", "CONTROL"]

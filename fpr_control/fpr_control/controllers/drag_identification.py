"""Online identification of each drone's drag coefficients, the structured disturbance of eq. (42), for the feedforward.

The drag of eq. (42) is a force -A_i v_i on drone i, v_i its velocity in its own frame and A_i diagonal: linear in
nine coefficients a_ik (drone i, axis k), which the passive controller learns online from what it measures
(`control.drag_identification_*`; memory 0: off, the controller of before, bit for bit) and then compensates as it
would a believed `control.drag_model`, at the measured velocities, and feeds forward along the reference: the
feed-forward thrust plus the learnt drag at the reference's velocities, and the angles' first and second
derivatives of that thrust (`drag_feedforward_into`; the table's cannot hold a drag learnt in flight), outside the
feedback smoothing. The generic disturbance observer keeps what no model explains.

What it regresses, per control step over the interval h since the last measurement:
- the force residual: the passive rates' change over h minus the acceleration the model predicted for the thrusts
  sent (the disturbance observer's own prediction, `passive_controller.applied_acceleration_into`: ABA, AB2 at the
  interval's middle, the believed rotor lag and delay), turned into a generalised force (M e, two RNEA calls) and
  into each drone's world force by J^-T (eq. 22: M q_ddot + c = J^T t), plus the drag compensation the model
  had added (so that the sample is the whole drag force, whatever the estimate of the time); in drone i's frame,
  its negative y_ik = a_ik v_ik + b_ik (b_ik: what is not drag, e.g. a wind, a mass error, held constant);
- both y_ik and the drone velocity v_ik (J q_p_dot in the measured drone frame) through the same first-order
  low-pass (`control.drag_identification_filter_s`, exact for a held input), so the differentiated noise of the
  rates averages out on both sides alike (a filtered-regressor least squares, no acceleration measured);
- least squares with exponential forgetting (`control.drag_identification_memory_s`): exponentially weighted
  means of v, y, v^2, v y, whose slope cov(v, y) / var(v) is a_ik with the offset b_ik removed (a steady wind or a
  weight error does not bias it). An axis whose velocity's standard deviation over the memory is below
  `control.drag_identification_excitation` holds its coefficient (no excitation, no information: a hover would
  otherwise fit the noise); above, the estimate moves to the slope by 1 - excitation^2 / var(v) of the way,
  through the same low-pass (so a new estimate moves the feed-forward thrust smoothly); an axis never
  excited yet takes the mean of those learnt (the three drones are alike). Every coefficient is then projected
  onto `control.drag_identification_range` (an estimate the projection moved is reported:
  `AttitudeSetpoints.drag_at_bound`, -1 or +1 per coefficient, the node's diagnostics).

Why least squares and not a gradient law: the sufficient statistics give the least-squares slope over the whole
memory at once, scale-free (no adaptation gain to tune against the residual's size) and with the offset b removed
exactly, and the excitation test says plainly when it learns. Measured on the fast mission
(fpr_control/config/mission_fast.yaml, noise and drag on, seed 0, worst mean |error| over the paper's bounds,
passive / drone angles): this least squares (memory 1 s) 0.15 / 0.44; a normalised gradient law on the same
filtered signals, a_dot = g v e / (1 + v^2), b_dot = g e / (1 + v^2), e = y - a v - b, at its best gain g = 8
1.50 / 3.67 (g = 0.5: 3.49 / 6.75, too slow to learn within a segment; g = 30: 1.94 / 4.17, a and b trading off,
the estimates ending at 0.3-0.5 of the truth, where the least squares ends within 2 %).

The identification reads only the controller's own parameters, the measured state and the reference; never the
world's `disturbance.drag`. Its state is an array (11, N, 3), rows of (drone, axis): the estimate a (kg/s), the
filtered force y and velocity v, the weighted means of v, y, v^2 and v y, the passive rates measured last (as
(N, 3)), the compensation (world, N) the last step added to the thrusts, where the last projection acted (-1
low, +1 high, 0 not) and whether the axis was ever excited (1, else 0).
"""
from __future__ import annotations

import math

import numpy as np

from fpr_control.common.compiled import interpolate_into, kernel, matvec_into
from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.thrust_mapping import attitude_for_thrust_into
from fpr_control.maths.reduced_model import generalized_forces_into
from fpr_control.maths.rotations import rotation_into

ESTIMATE, FORCE, VELOCITY, MEAN_V, MEAN_Y, MEAN_VV, MEAN_VY, PREVIOUS_RATES, COMPENSATION, PROJECTED, LEARNT = \
    range(11)


def identification_state(params: RobotParameters) -> np.ndarray:
    """A fresh state (11, N, 3): every drone's estimate the believed drag (`control.drag_model`) in the range."""
    state = np.zeros((11, params.drone_count, 3))
    low, high = params.drag_identification_range
    state[ESTIMATE] = np.clip(np.asarray(params.drag_model, dtype=float), low, high)
    return state


def identifying(params: RobotParameters) -> bool:
    """Whether the identification is on (a memory > 0)."""
    return params.drag_identification_memory > 0.0


@kernel
def drag_compensation_into(drone_angles, tip_velocities, drag, out):
    """R_i A_i R_i^T v_i, minus the world drag of eq. (42) on each drone, into out (N, 3); drag (N, 3): row i the
    diagonal of drone i's A_i, v_i = rows of J q_p_dot (N, 3)."""
    rotation, local = np.empty((3, 3)), np.empty(3)
    for i in range(out.shape[0]):
        if drag[i, 0] == drag[i, 1] == drag[i, 2]:  # R a I R^T = a I: no attitude needed
            out[i] = drag[i, 0] * tip_velocities[i]
        else:
            rotation_into(drone_angles[i], rotation)
            matvec_into(rotation.T, tip_velocities[i], local)
            matvec_into(rotation, drag[i] * local, out[i])


@kernel
def _drone_forces(address, q, q_dot, jacobian, residual, out) -> bool:
    """Each drone's world force (9,) that explains the passive accelerations' residual (9,): J^-T M residual, M
    residual as two RNEA calls; False (out untouched) at an exactly singular J."""
    with_residual, without = np.empty(9), np.empty(9)
    generalized_forces_into(address, q, q_dot, residual, with_residual)
    generalized_forces_into(address, q, q_dot, np.zeros(9), without)
    solved = True
    try:
        out[:] = np.linalg.solve(np.ascontiguousarray(jacobian.T), with_residual - without)
    except Exception:  # numba raises LinAlgError for an exactly singular J: no sample this step
        solved = False
    return solved


@kernel
def identify_drag_into(address, q, q_dot, rates, drone_angles, jacobian, predicted, state, p, dt, started):
    """One step of the identification (the module docstring) over the dt (s) since the last measurement.

    q, q_dot (9,): the passive state the law runs on; rates (9,): the measured passive rates; drone_angles (3, 3):
    the measured drone angles; jacobian: J at q; predicted (9,): the model's acceleration over the interval for the
    thrusts sent; state: the identification's (9, 3, 3); p: the parameters' record. Not started, or dt <= 0: only
    the rates are kept, as the disturbance observer does."""
    previous = state[PREVIOUS_RATES].reshape(9)
    forces = np.empty(9)
    sampled = started and dt > 0.0
    if sampled:
        residual = (rates - previous) / dt - predicted
        sampled = _drone_forces(address, q, q_dot, jacobian, residual, forces)
    previous[:] = rates
    if not sampled:
        return
    blend = 1.0 - math.exp(-dt / p.drag_identification_filter)
    keep = math.exp(-dt / p.drag_identification_memory)
    threshold = p.drag_identification_excitation ** 2
    low, high = p.drag_identification_range[0], p.drag_identification_range[1]
    velocities, rotation = np.empty(9), np.empty((3, 3))
    matvec_into(jacobian, q_dot, velocities)
    force, velocity = np.empty(3), np.empty(3)
    for i in range(3):
        rotation_into(drone_angles[i], rotation)
        matvec_into(rotation.T, forces[3 * i:3 * i + 3] - state[COMPENSATION, i], force)
        matvec_into(rotation.T, velocities[3 * i:3 * i + 3], velocity)
        for k in range(3):
            state[FORCE, i, k] += blend * (-force[k] - state[FORCE, i, k])   # y = -drag force = a v + b
            state[VELOCITY, i, k] += blend * (velocity[k] - state[VELOCITY, i, k])
            v, y = state[VELOCITY, i, k], state[FORCE, i, k]
            state[MEAN_V, i, k] = keep * state[MEAN_V, i, k] + (1.0 - keep) * v
            state[MEAN_Y, i, k] = keep * state[MEAN_Y, i, k] + (1.0 - keep) * y
            state[MEAN_VV, i, k] = keep * state[MEAN_VV, i, k] + (1.0 - keep) * v * v
            state[MEAN_VY, i, k] = keep * state[MEAN_VY, i, k] + (1.0 - keep) * v * y
            variance = state[MEAN_VV, i, k] - state[MEAN_V, i, k] ** 2
            if variance > threshold:   # towards the slope, through the filter's low-pass (no step in the thrust)
                slope = (state[MEAN_VY, i, k] - state[MEAN_V, i, k] * state[MEAN_Y, i, k]) / variance
                step = blend * (1.0 - threshold / variance)
                estimate = state[ESTIMATE, i, k] + step * (slope - state[ESTIMATE, i, k])
                state[ESTIMATE, i, k] = min(max(estimate, low), high)
                state[PROJECTED, i, k] = 1.0 if estimate > high else (-1.0 if estimate < low else 0.0)
                state[LEARNT, i, k] = 1.0
    _pool_unlearnt(state)


@kernel
def _pool_unlearnt(state):
    """An axis never excited yet takes the mean of the coefficients learnt so far (the drones are alike; better
    than the believed drag once the data say otherwise); without any learnt, each keeps its own."""
    learnt = 0.0
    total = 0.0
    for i in range(3):
        for k in range(3):
            learnt += state[LEARNT, i, k]
            total += state[LEARNT, i, k] * state[ESTIMATE, i, k]
    if learnt > 0.0:
        for i in range(3):
            for k in range(3):
                if state[LEARNT, i, k] == 0.0:
                    state[ESTIMATE, i, k] = total / learnt


@kernel
def learnt_drag_into(state, jacobian, q_dot, drone_angles, compensation):
    """The learnt drag's compensation at the measured velocities J q_dot into compensation (N, 3), and into the
    state for the next step's sample."""
    velocities = np.empty(jacobian.shape[0])
    matvec_into(jacobian, q_dot, velocities)
    drag_compensation_into(drone_angles, velocities.reshape(compensation.shape), state[ESTIMATE], compensation)
    state[COMPENSATION] = compensation


@kernel
def _thrust_along_reference(tables, period, t, estimate, p, thrust, angles):
    """The feed-forward thrust (N, 3) with the learnt drag at the reference's velocity at time t, and its drone
    angles (eqs. 28-29): the table's thrust plus R A R^T v^d, R the drone frames of the angles that thrust gives
    (a second pass puts the drag in the frames it tilts them to)."""
    count = thrust.shape[0]
    velocity, drag, saturated = np.empty((count, 3)), np.zeros((count, 3)), np.empty(3)
    interpolate_into(tables[0], period, t, thrust)
    interpolate_into(tables[3], period, t, velocity)
    for _ in range(2):
        for i in range(count):
            attitude_for_thrust_into(thrust[i] + drag[i], p.min_thrust_z, p.max_thrust, p.yaw_reference, saturated,
                                     angles[i])
        drag_compensation_into(angles, velocity, estimate, drag)
    for i in range(count):
        attitude_for_thrust_into(thrust[i] + drag[i], p.min_thrust_z, p.max_thrust, p.yaw_reference, thrust[i],
                                 angles[i])


@kernel
def drag_feedforward_into(tables, period, t, estimate, p, feedforward, eta_dot, eta_ddot):
    """Along the reference with the learnt drag (N, 3) held: the feed-forward thrust into feedforward (N, 3) and its
    angles' first and second derivatives into eta_dot, eta_ddot (N, 3), by central differences over the table's
    period (as the table's own are); tables: the passive controller's feed-forward tables (4, n, N, 3), without a
    drag."""
    angles, thrust = np.empty((3,) + feedforward.shape), np.empty(feedforward.shape)
    for n in range(3):   # at t - period, t, t + period
        _thrust_along_reference(tables, period, t + (n - 1) * period, estimate, p, thrust, angles[n])
        if n == 1:
            feedforward[:] = thrust
    eta_dot[:] = (angles[2] - angles[0]) / (2.0 * period)
    eta_ddot[:] = (angles[2] - 2.0 * angles[1] + angles[0]) / (period * period)


@kernel
def _believed_drag_into(jacobian, q_dot, drone_angles, drag, out) -> bool:
    """The drag of the controller's believed model (control.drag_model) at the drones' velocities J q_dot into out
    (N, 3), zeros on entry; False, out untouched, without a believed drag."""
    if not (drag[0] > 0.0 or drag[1] > 0.0 or drag[2] > 0.0):
        return False
    tip_velocities, rows = np.empty(jacobian.shape[0]), np.empty(out.shape)
    matvec_into(jacobian, q_dot, tip_velocities)
    rows[:] = drag   # the same A for every drone
    drag_compensation_into(drone_angles.reshape(out.shape), tip_velocities.reshape(out.shape), rows, out)
    return True


@kernel
def drag_of_step_into(address, measured, controller, p, timing, compensation, feedforward, setpoints) -> bool:
    """The drag of a step of the passive controller into compensation (N, 3), zeros on entry; False (none)
    without a believed or identified drag.

    Identifying: `identify_drag_into` on the step's sample, `learnt_drag_into`, and the feed-forward along the
    reference into feedforward and setpoints' eta_dot^d, eta_ddot^d (`drag_feedforward_into`); else the believed
    drag (control.drag_model), already in the tables. measured: (q, q_dot, rates, drone_angles, jacobian) as those
    read them; controller: the `PassiveKernel` (its disturbance observer's prediction over the interval, a + s dt /
    2, is what the sample compares with); timing: (t, the tables' period, dt, started)."""
    q, q_dot, rates, drone_angles, jacobian = measured
    t, period, dt, started = timing
    if not p.drag_identification_memory > 0.0:
        return _believed_drag_into(jacobian, q_dot, drone_angles, p.drag_model, compensation)
    state, observer = controller.identification, controller.observer
    identify_drag_into(address, q, q_dot, rates, drone_angles, jacobian, observer[2] + (0.5 * dt) * observer[3],
                       state, p, dt, started)
    learnt_drag_into(state, jacobian, q_dot, drone_angles, compensation)
    drag_feedforward_into(controller.tables, period, t, state[ESTIMATE], p, feedforward, setpoints[2], setpoints[3])
    return True

"""Passive-architecture controller, section IV-A/B: feedback linearisation and PD, eqs. (24)-(26) and (33).

From the measured passive coordinates it computes each drone's desired world thrust t_i^d, then
the attitude setpoint that realises it (eqs. 28-29). The derivatives of the desired drone angles
are taken from the attitude feedforward (see `AttitudeFeedforward`): they are the derivatives of
the angles that the model needs along the reference trajectory, which is known in advance, so they
are exact and noise-free. The feedback part of eta^d moves too; its rate comes from the smoothing
filter below (a second-order low-pass: the rate of the smoothed feedback, never a derivative of
raw measurements, which would inject noise at the control rate).

With N = geometry.drone_count drones its arrays hold 6 + N passive coordinates and N x 3 thrusts; eq. (26)'s
thrusts come from `thrust_allocation.allocate_thrusts` (the paper's J^-T at N = 3, bit for bit).

Beyond the paper, three documented options (parameters; all 0 give the paper's controller):
- `control.feedback_smoothing_s`: t^d is split into its value along the reference (the
  feedforward, smooth and exact) and the rest, the feedback, which carries all the measurement
  noise (through the PD and through J, M, c evaluated on noisy coordinates); only the feedback
  part is low-passed, so the attitude setpoints stop jittering while the feedforward keeps no lag.
  Filtering the measured state instead (a Kalman filter on the double integrator of eq. 25 was
  tried) made matters worse: it turns white noise, which the slow PD loop rejects, into
  low-frequency estimate errors, which it follows.
- `control.drag_model`: what the controller believes of the drag of eq. (42) (the diagonal of A;
  default 0, unknown, as in the paper); its drag is added to t^d (drone velocities J q_p_dot,
  measured attitudes) and to the feedforward. It is never the world's `disturbance.drag`.
- `control.drag_identification_*`: each drone's drag learnt online from that start (`drag_identification`),
  compensated in its place and fed forward along the reference.
- `control.observer_gain`, `control.observer_limit`: a disturbance observer of what eq. (22) gets
  wrong (drag, mass and inertia errors, joint offsets), fed back into eq. (26) (see
  `disturbance_observer_into`).
- `control.believed_latency_s`, `control.believed_rotor_time_constant_s`: the law runs on the
  passive state predicted over the believed delay from the accelerations the model gave the thrusts
  sent since, through the believed rotor lag (`delay_compensation`); the drone angles it reads are
  carried over `control.believed_drone_latency_s` by their measured rates.

Why an observer and not an integral action: both remove a steady mass error's sag, but the errors
of a real robot are mostly not steady: a mass error acts through M q_p_ddot along the whole
mission, the drag through the velocities. An integral on the tracking error only sees such a force
once it has built up an error, and is as slow as the PD (Kp = Kd = 4: ~0.5 s); the observer sees it
in the velocities the model did not predict, within 1/observer_gain (0.1 s), before it becomes a
position error, and needs no anti-windup on the tracking loop. Measured (`fpr-robustness`, both
missions, seeds 0-4): with it every mass, inertia and drag error of the study stays within 0.8 of
the paper's bound (7-41 without), so an integral action, which would add a third state and its
windup to tune, was not added. Gain 10: 20 gave half the passive error but 1.4 times the
drone-angle noise (the estimate's noise, gain x rate noise, enters t^d).
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from fpr_control.common.compiled import interpolate_into, kernel, matvec_into, plain
from fpr_control.controllers.delay_compensation import (delivered_history, lag_decay, predict_over_delay_into,
                                                         remember_delivered_into)
from fpr_control.controllers.disturbance_observer import observe_disturbance_into
from fpr_control.controllers.drag_identification import (ESTIMATE as DRAG_ESTIMATE, PROJECTED as DRAG_PROJECTED,
                                                          drag_of_step_into, identification_state, identifying)
from fpr_control.controllers.interaction_control import (CONTROL, ESTIMATE, OFF, InteractionKernel,
                                                         interaction_acceleration_into, interaction_record,
                                                         interaction_wrench_into)
from fpr_control.maths.kinematics import leg_directions, singularity_measure_of
from fpr_control.common.parameters import ParameterError, RobotParameters
from fpr_control.maths.pinocchio_bridge import contiguous
from fpr_control.maths.reduced_model import ReducedModel, forward_dynamics_into, generalized_forces_into, jacobian_into
from fpr_control.controllers.thrust_allocation import allocate_thrusts
from fpr_control.controllers.thrust_mapping import (
    attitude_for_thrust_into,
    attitude_for_thrusts,
    thrust_direction_into,
    thrust_input_of,
)
from fpr_control.maths.trajectory import Mission, MissionTables, reference_into


def thrust_for_acceleration(model: ReducedModel, jacobian: np.ndarray, passive_coordinates: np.ndarray,
                            passive_rates: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
    """Eq. (26) at (q_p, q_p_dot) for q_p_ddot = nu_1: stacked world thrusts (3N,). `jacobian` is filled in place."""
    generalized = model.generalized_forces(passive_coordinates, passive_rates, acceleration)
    model.jacobian(passive_coordinates, out=jacobian)
    return allocate_thrusts(jacobian, generalized, model.params.min_thrust_z, model.params.max_thrust)


@kernel
def tracking_acceleration_into(q, q_dot, reference, kp, kd, error, out):
    """nu_1 = q_p_ddot^d - Kp (q_p - q_p^d) - Kd (q_p_dot - q_p_dot^d), eq. (33); error = q_p - q_p^d."""
    for j in range(q.shape[0]):
        error[j] = q[j] - reference[0, j]
        out[j] = reference[2, j] - kp * error[j] - kd * (q_dot[j] - reference[1, j])


@kernel
def disturbance_observer_into(q_dot, observer, gain, limit, dt, started):
    """The estimate d of the passive accelerations the model misses, q_p_ddot = M^-1 (J^T t - c) + d; observer (4, 9).

    observer = (v, d, a, s): the rates measured last and d (`disturbance_observer`), the
    acceleration the model predicted for the thrusts applied since (`applied_acceleration_into`:
    the model's ABA, so no Coriolis matrix is needed) and its slope over the interval before. M d
    is the generalised force the controller cancels in eq. (26). The prediction over an interval of
    dt is a + s dt / 2, a at the interval's middle (Adams-Bashforth 2 for any spacing): with a taken
    at its start, as Euler would, a moving robot shows a phantom d of dt/2 times the jerk (~1e-3
    m/s^2 on the paper's mission), which the PD then follows.
    """
    predicted = observer[2] + (0.5 * dt) * observer[3]
    observe_disturbance_into(q_dot, observer[0], observer[1], predicted, gain, limit, dt, started)


@kernel
def applied_acceleration_into(address, q, q_dot, drone_angles, jacobian, thrusts, drag, max_thrust, out):
    """M^-1 (J^T (t - drag) - c) (9,): eq. (22)'s accelerations for the thrusts t the drones produce from t^d (3, 3).

    Each drone gives u1 = z_i . t_i^d (eq. 30, clipped to [0, max_thrust] as the attitude controller
    does) along its measured z_i, not t_i^d itself: the attitude loop's lag is the drones' doing,
    not a disturbance for the observer to learn. drag (3, 3): the drag the controller believes in
    (`control.drag_model`), which is part of its model, not of the disturbance.
    """
    applied, generalized, direction = np.empty(jacobian.shape[0]), np.empty(jacobian.shape[1]), np.empty(3)
    for i in range(thrusts.shape[0]):
        thrust_direction_into(drone_angles[i], direction)
        u1 = min(max(thrust_input_of(thrusts[i], drone_angles[i]), 0.0), max_thrust)
        for k in range(3):
            applied[3 * i + k] = u1 * direction[k] - drag[i, k]
    matvec_into(jacobian.T, applied, generalized)
    forward_dynamics_into(address, q, q_dot, generalized, out)


@kernel
def feedback_low_pass_into(feedback, smoothed, pole, dt, started):
    """Critically damped second-order low-pass of the feedback part of t^d; smoothed (2, 3, 3): value and rate.

    x'' = p^2 (feedback - x) - 2 p x' with both poles at -p (`control.feedback_smoothing_s` = 2/p,
    the filter's delay, as the first-order filter of that time constant had), advanced by its exact
    solution over the dt since the last measurement with this feedback held over it, so any spacing
    gives the same filter (dt <= 0: held). The second order gives the rate x' of the smoothed
    feedback with the noise filtered twice, so that the desired angle rates can include it
    (`attitude_rate_of_feedback_into`). p = 0: no smoothing, rate 0.
    """
    value, rate = smoothed[0], smoothed[1]
    if not (started and pole > 0.0):
        value[:] = feedback
        rate[:] = 0.0
    elif dt > 0.0:
        decay = math.exp(-pole * dt)
        for i in range(feedback.shape[0]):
            for k in range(feedback.shape[1]):
                offset, slope = value[i, k] - feedback[i, k], rate[i, k]
                value[i, k] = feedback[i, k] + decay * ((1.0 + pole * dt) * offset + dt * slope)
                rate[i, k] = decay * ((1.0 - pole * dt) * slope - pole * pole * dt * offset)


@kernel
def attitude_rate_of_feedback_into(thrust, thrust_rate, min_thrust_z, max_thrust, yaw, eta_dot):
    """Adds to eta_dot^d (3,) the angle rates that the smoothed feedback's rate moves eqs. (28)-(29) by.

    The feedforward table holds the rates of the angles along the reference only; the feedback part
    of t^d moves eta^d too (a drag the model does not know, the observer's estimate), and an
    attitude loop told a zero rate for it lags behind it by ~ rate / 6 rad (the sliding surface of
    eq. 36). The derivative of the map of eqs. (28)-(29) is taken by central differences along
    the feedback's rate (a thrust step of 1e-4 s of it: far above rounding, far below curvature).
    """
    step = 1e-4
    ahead, behind, saturated = np.empty(3), np.empty(3), np.empty(3)
    attitude_for_thrust_into(thrust + step * thrust_rate, min_thrust_z, max_thrust, yaw, saturated, ahead)
    attitude_for_thrust_into(thrust - step * thrust_rate, min_thrust_z, max_thrust, yaw, saturated, behind)
    for k in range(2):
        eta_dot[k] += (ahead[k] - behind[k]) / (2.0 * step)


FEEDFORWARD_PERIOD_S = 0.005


def hover_setpoint(params: RobotParameters, model: ReducedModel, passive_coordinates: np.ndarray) -> np.ndarray:
    """Drone angles (N, 3) whose thrusts hold q_p at rest: eq. (26) with nu_1 = 0, then eqs. (28)-(29)."""
    size, count = model.size, model.size - 6
    thrusts = thrust_for_acceleration(model, np.empty((3 * count, size)), passive_coordinates, np.zeros(size),
                                      np.zeros(size))
    return attitude_for_thrusts(thrusts.reshape(count, 3), params.min_thrust_z, params.max_thrust,
                                params.yaw_reference)[2]


class AttitudeFeedforward:
    """Desired drone angles along the mission's reference, tabulated every 5 ms, and their derivatives.

    Built once per mission: the thrusts of eq. (26) with nu_1 = q_p_ddot^d on the reference (plus
    the drag compensation, if on), mapped to angles by eqs. (28)-(29), differentiated twice by
    central differences of the table. `tables` (4, n, 3, 3) holds the thrusts t_ff, eta_dot^d and
    eta_ddot^d per row of 5 ms, as `passive_step` interpolates them, and the drones' velocities J q_p_dot^d
    (for the learnt drag's feed-forward, `drag_identification.drag_feedforward_into`).
    """

    def __init__(self, mission: Mission, model: ReducedModel, params: RobotParameters) -> None:
        # The reference is a 9th-degree polynomial per segment: a 5 ms table resolves its angle
        # derivatives to far below the noise, at a tenth of the cost of one entry per control step.
        period = FEEDFORWARD_PERIOD_S
        times = np.arange(0.0, mission.duration + 2.0 * period, period)
        reference = np.ascontiguousarray(mission.evaluate(times, order=2))
        count = model.size - 6
        angles = np.empty((len(times), count, 3))
        thrust_table, velocities = np.empty((len(times), count, 3)), np.empty((len(times), count, 3))
        tabulated = np.zeros(3) if identifying(params) else np.asarray(params.drag_model, dtype=float)  # learnt: online
        _feedforward_rows(model.address, reference, tabulated, params.min_thrust_z,
                          params.max_thrust, params.yaw_reference, thrust_table, angles, velocities)
        rates = np.gradient(angles, period, axis=0)
        self.tables = np.stack([thrust_table, rates, np.gradient(rates, period, axis=0), velocities])


@kernel
def _feedforward_rows(address, reference, drag, min_thrust_z, max_thrust, yaw, thrust_table, angles, velocities):
    """Each row of the table: eq. (26) with nu_1 = q_p_ddot^d on the reference (3, n, 6 + N), drag, then (28)-(29);
    velocities (n, N, 3): the drones' J q_p_dot^d.

    One compiled loop: a 600 s mission is 120,000 rows (a few seconds; ~40 ms a mission second as a
    Python loop). The believed drag along the reference is taken in the world frame here (exact for
    the isotropic A of the paper)."""
    size, count = reference.shape[2], angles.shape[1]
    generalized, jacobian, tip_velocities = np.empty(size), np.empty((3 * count, size)), np.empty(3 * count)
    q, q_dot, q_ddot = np.empty(size), np.empty(size), np.empty(size)
    for k in range(reference.shape[1]):
        q[:], q_dot[:], q_ddot[:] = reference[0, k], reference[1, k], reference[2, k]
        generalized_forces_into(address, q, q_dot, q_ddot, generalized)
        jacobian_into(address, q, jacobian)
        thrusts = allocate_thrusts(jacobian, generalized, min_thrust_z, max_thrust).reshape(count, 3)
        matvec_into(jacobian, q_dot, tip_velocities)
        velocities[k] = tip_velocities.reshape(count, 3)
        for i in range(count):
            for j in range(3):
                thrusts[i, j] += drag[j] * tip_velocities[3 * i + j]
            attitude_for_thrust_into(thrusts[i], min_thrust_z, max_thrust, yaw, thrust_table[k, i], angles[k, i])


# The passive controller as `passive_step` reads it: the reduced model's bridge handle (address), the mission's
# `MissionTables`, the parameters (`RobotParameters.record`), the legs' radial directions (N, 3), the feedforward's
# tables (4, n, N, 3: thrusts, rates, accelerations, drone velocities), the smoothing's state (2, N, 3), the
# disturbance observer's (4, 6 + N, `disturbance_observer_into`), the accelerations believed delivered (k + 2, 6 + N,
# `delay_compensation`), the interaction control's record (`interaction_control.InteractionKernel`) and the drag
# identification's (11, N, 3, `drag_identification`).
PassiveKernel = namedtuple("PassiveKernel", "address mission parameters radial tables smoothed observer delivered "
                                            "interaction identification")
# What it writes each step: reference (3, 9), tracking_error (9,), setpoints (4, 3, 3) = t^d, eta^d, eta_dot^d,
# eta_ddot^d and saturated (3,).
SetpointArrays = namedtuple("SetpointArrays", "reference tracking_error setpoints saturated")


@kernel
def passive_step(t, dt, coordinates, rates, controller, started, out) -> float:
    """One step of the passive controller: eqs. (33), the observer, (26), drag model, feedforward, smoothing, (28)-(29).

    t: mission time; dt: the time since the last measurement (the filters and the observer integrate
    over it; <= 0 holds them); coordinates, rates (18,): the measured state; controller: a
    `PassiveKernel`; started: whether the filters hold a previous step; out: the `SetpointArrays`
    written. Returns the singularity measure (|det A| at N = 3) at the measured leg angles.
    """
    address, tables, smoothed, observer, delivered = controller.address, controller.tables, controller.smoothed, \
        controller.observer, controller.delivered
    p = controller.parameters[0]
    reference, tracking_error, setpoints, saturated = out
    size, count, delay, period = observer.shape[1], setpoints.shape[1], delivered.shape[0] - 2, 1.0 / p.control_rate_hz
    compensating = delay > 0 or p.believed_rotor_time_constant > 0.0 or p.believed_drone_latency > 0.0
    if compensating:   # the observer learns from the acceleration that moved the measured rates (AB2 as below)
        for j in range(size):
            observer[2, j] = delivered[delay, j]
            observer[3, j] = (delivered[delay, j] - delivered[delay + 1, j]) / period if started else 0.0
    disturbance_observer_into(rates[:size], observer, p.observer_gain, p.observer_limit, dt, started)
    q, q_dot, drone_angles = np.empty(size), np.empty(size), coordinates[size:].copy()
    predict_over_delay_into(delivered, observer[1], period, coordinates[:size], rates[:size], q, q_dot)
    if p.believed_drone_latency > 0.0:
        drone_angles += p.believed_drone_latency * rates[size:]
    reference_into(t, controller.mission, 2, reference)
    acceleration, generalized, jacobian = np.empty(size), np.empty(size), np.empty((3 * count, size))
    tracking_acceleration_into(q, q_dot, reference, p.kp, p.kd, tracking_error, acceleration)
    acceleration -= observer[1]
    interaction_acceleration_into(t, dt, q, address, p, observer[1], controller.interaction, started, acceleration)
    generalized_forces_into(address, q, q_dot, acceleration, generalized)
    interaction_wrench_into(address, q, q_dot, p, controller.interaction, acceleration, generalized)
    jacobian_into(address, q, jacobian)
    demanded = allocate_thrusts(jacobian, generalized, p.min_thrust_z, p.max_thrust).reshape(count, 3)
    compensation, feedforward = np.zeros((count, 3)), np.empty((count, 3))
    interpolate_into(tables[0], FEEDFORWARD_PERIOD_S, t, feedforward)
    interpolate_into(tables[1], FEEDFORWARD_PERIOD_S, t, setpoints[2])
    interpolate_into(tables[2], FEEDFORWARD_PERIOD_S, t, setpoints[3])
    if drag_of_step_into(address, (q, q_dot, rates[:size], drone_angles.reshape(count, 3), jacobian), controller, p,
                         (t, FEEDFORWARD_PERIOD_S, dt, started), compensation, feedforward, setpoints):
        demanded += compensation
    # Feedback smoothing: both poles at -2/T (a delay of T); 0: none.
    pole = 2.0 / p.feedback_smoothing if p.feedback_smoothing > 0.0 else 0.0
    feedback_low_pass_into(demanded - feedforward, smoothed, pole, dt, started)
    demanded = feedforward + smoothed[0]
    for i in range(count):
        saturated[i] = attitude_for_thrust_into(demanded[i], p.min_thrust_z, p.max_thrust, p.yaw_reference,
                                                setpoints[0, i], setpoints[1, i])
        attitude_rate_of_feedback_into(demanded[i], smoothed[1, i], p.min_thrust_z, p.max_thrust, p.yaw_reference,
                                       setpoints[2, i])
    if compensating:
        commanded = np.empty(size)
        applied_acceleration_into(address, q, q_dot, drone_angles.reshape(count, 3), jacobian, setpoints[0],
                                  compensation, p.max_thrust, commanded)
        remember_delivered_into(delivered, commanded, lag_decay(p.believed_rotor_time_constant, period), started)
    elif p.observer_gain > 0.0 or p.drag_identification_memory > 0.0:
        observer[3] = observer[2]   # the last prediction, until the slope replaces it
        applied_acceleration_into(address, q, q_dot, drone_angles.reshape(count, 3), jacobian, setpoints[0],
                                  compensation, p.max_thrust, observer[2])
        for j in range(size):   # no interval before this one: AB2 starts as Euler
            observer[3, j] = (observer[2, j] - observer[3, j]) / dt if started and dt > 0.0 else 0.0
    return singularity_measure_of(coordinates[6:size], controller.radial, p.platform_radius, p.leg_length)


@kernel
def _passive_update(t, dt, coordinates, rates, controller, started, out) -> float:
    """`passive_step` on the plain forms (`compiled.plain`) of a PassiveKernel and of SetpointArrays: the entry of
    `PassiveController.update`, the per-step call of the node."""
    named = PassiveKernel(controller[0], MissionTables(*controller[1]), controller[2], controller[3], controller[4],
                          controller[5], controller[6], controller[7], InteractionKernel(*controller[8]), controller[9])
    return passive_step(t, dt, coordinates, rates, named, started, SetpointArrays(*out))


class AttitudeSetpoints:
    """What the passive controller sends to the N attitude controllers (row i = drone i); rewritten each step."""

    def __init__(self, drones: int = 3) -> None:
        self.buffer = np.zeros((4, drones, 3))   # t^d, eta^d, eta_dot^d, eta_ddot^d: one array for the step kernel
        self.thrust_world, self.eta, self.eta_dot, self.eta_ddot = self.buffer
        self.saturated = np.zeros(drones, dtype=bool)
        self.singularity_margin = 0.0
        self.tracking_error = np.zeros(6 + drones)
        self.reference = np.zeros((3, 6 + drones))   # q_p^d and its two derivatives
        self.disturbance = np.zeros(6 + drones)      # the observer's estimate d (m/s^2, rad/s^2), as of this step
        self.disturbance_clamped = False    # some component of d at its bound
        self.drag_estimate = np.zeros((drones, 3))   # the identified drag (kg/s), row i drone i's diagonal of A
        self.drag_at_bound = np.zeros((drones, 3))   # where the range's projection moved it: -1 low, +1 high, 0 not
        self.arrays = SetpointArrays(self.reference, self.tracking_error, self.buffer, self.saturated)   # the kernel's
        self.plain_arrays = plain(self.arrays)


class PassiveController:
    """Eqs. (24)-(26), (28)-(29), (33); explicit state (the feedback smoothing), `reset()` to start over."""

    def __init__(self, params: RobotParameters, mission: Mission, model: ReducedModel | None = None,
                 contact=None) -> None:
        self.params = params
        self.model = model or ReducedModel(params)
        count = params.drone_count
        self._smoothed_feedback = np.zeros((2, count, 3))
        self._observer = np.zeros((4, 6 + count))
        self._delivered = delivered_history(params.believed_latency, params.dt, 6 + count)
        self._identification = identification_state(params)
        self._started = False   # the smoothing and the observer take their first values at the next step
        self._radial = np.ascontiguousarray(leg_directions(params)[0])
        self._parameters = params.record()
        self.setpoints = AttitudeSetpoints(count)
        self.load_mission(mission, contact)

    def load_mission(self, mission: Mission, contact=None) -> None:
        """A new mission; contact: its `contact_mission.ContactSchedule` (None: no contact phase)."""
        self.mission = mission
        phases = contact.table() if contact is not None else np.zeros((1, 7))
        active = CONTROL if contact is not None and contact.has_contact else \
            ESTIMATE if self.params.tool_geometry != "none" else OFF
        if active != OFF and self.params.drone_count != 3:   # its kernels hold the three-drone q_p (9,)
            raise ParameterError(f"geometry.drone_count = {self.params.drone_count}: the contact estimate and force "
                                 "control (tool.geometry, contact phases) run 3 drones only for now (docs/n_drones.md)")
        learnt = getattr(self, "interaction", None)
        self.interaction = interaction_record(active, mission.tables.ends, phases)
        if learnt is not None:   # as the observer's: the model error learnt holds across missions
            self.interaction.state[:3] = learnt.state[:3]
        self.feedforward = AttitudeFeedforward(mission, self.model, self.params)
        # Built once per mission: its arrays are the controller's own, changed in place (a dispatch reads them each
        # step)
        self._record = PassiveKernel(self.model.address, mission.tables, self._parameters, self._radial,
                                     self.feedforward.tables, self._smoothed_feedback, self._observer, self._delivered,
                                     self.interaction, self._identification)
        self._plain_record = plain(self._record)

    def retune(self, params: RobotParameters) -> list[str]:
        """Take new gains (`TUNABLE_KEYS`) from the next step on; returns the keys that changed.

        ValueError, changing nothing, if any other key differs: the model and its tables are built once.
        The filters' and the observer's states are kept (a gain change is not a restart)."""
        changed = self.params.tunable_differences(params, "the passive controller")
        self.params = params
        self._parameters[:] = params.record()   # in place: a compiled loop holding the record sees it
        return changed

    def reset(self) -> None:
        """Start over: the smoothing and the disturbance estimate restart from the next measured state.

        A new mission (`load_mission`) keeps the estimate: the world it learnt has not changed."""
        self._started = False
        self._observer[:] = 0.0
        self._delivered[:] = 0.0
        self.interaction.state[:] = 0.0
        self._identification[:] = identification_state(self.params)
        self.setpoints = AttitudeSetpoints(self.params.drone_count)

    def update(self, t: float, coordinates: np.ndarray, rates: np.ndarray,
               dt: float | None = None) -> AttitudeSetpoints:
        """One control step from the measured state (18 coordinates and rates) at mission time t.

        dt: the time since the last measurement (`MeasurementClock.elapsed`; default the control
        period; 0 holds the filters and the observer)."""
        out = self.setpoints
        dt = self.params.dt if dt is None else dt
        if not (math.isfinite(t) and math.isfinite(dt)):
            raise ValueError(f"mission time and interval must be finite, got {t!r} and {dt!r}")
        size = 6 + 4 * self.params.drone_count
        out.singularity_margin = _passive_update(float(t), float(dt), contiguous(coordinates, size, "coordinates"),
                                                 contiguous(rates, size, "rates"), self._plain_record, self._started,
                                                 out.plain_arrays)
        self.step_taken(out.singularity_margin)
        return out

    def step_taken(self, singularity_margin: float) -> None:
        """Note a step a compiled loop ran with `passive_step` on `kernel_record()` and `setpoints.arrays`."""
        out = self.setpoints
        out.singularity_margin = singularity_margin
        estimate = self._observer[1]
        out.disturbance[:] = estimate
        limit = self.params.observer_limit
        out.disturbance_clamped = any(abs(value) >= limit for value in estimate.tolist())  # no arrays: every step
        if self.params.drag_identification_memory > 0.0:
            out.drag_estimate[:] = self._identification[DRAG_ESTIMATE]
            out.drag_at_bound[:] = self._identification[DRAG_PROJECTED]
        self._started = True

    @property
    def started(self) -> bool:
        """Whether the smoothing and the observer hold a previous step (`passive_step`'s `started`)."""
        return self._started

    def kernel_record(self) -> PassiveKernel:
        """The controller as `passive_step` reads it: the model, the mission, the parameters and its state."""
        return self._record

"""Passive-architecture controller, section IV-A/B: feedback linearisation and PD, eqs. (24)-(26) and (33).

From the measured passive coordinates it computes each drone's desired world thrust t_i^d, then
the attitude setpoint that realises it (eqs. 28-29). The derivatives of the desired drone angles
are taken from the attitude feedforward (see `AttitudeFeedforward`): they are the derivatives of
the angles that the model needs along the reference trajectory, which is known in advance, so they
are exact and noise-free; the feedback part of eta^d is left to the sliding-mode loop (its
derivative, differentiated from noisy measurements, would inject noise at the control rate).

Beyond the paper, two documented options (parameters; both 0 give the paper's controller):
- `control.feedback_smoothing_s`: t^d is split into its value along the reference (the
  feedforward, smooth and exact) and the rest, the feedback, which carries all the measurement
  noise (through the PD and through J, M, c evaluated on noisy coordinates); only the feedback
  part is low-passed, so the attitude setpoints stop jittering while the feedforward keeps no lag.
  Filtering the measured state instead (a Kalman filter on the double integrator of eq. 25 was
  tried) made matters worse: it turns white noise, which the slow PD loop rejects, into
  low-frequency estimate errors, which it follows.
- `control.drag_compensation`: the drag of eq. (42), whose matrix A is a parameter, is added to
  t^d (drone velocities J q_p_dot, measured attitudes) and to the feedforward.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from .compiled import kernel, matvec_into, transposed_matvec_into
from .kinematics import leg_directions, singularity_measure_of
from .parameters import RobotParameters
from .reduced_model import ReducedModel
from .rotations import rotation_into
from .thrust_mapping import attitude_for_thrust_into, attitude_for_thrusts
from .trajectory import Mission


@kernel
def solve_thrusts(jacobian, generalized):
    """t^d = J^-T (M nu_1 + c), eq. (26), from J and the generalized forces; stacked world thrusts (9,).

    Near a singularity J^-T grows without bound; an exactly singular J falls back to the
    least-squares thrust, and the thrust saturation downstream bounds the rest.
    """
    transposed = np.ascontiguousarray(jacobian.T)
    try:
        return np.linalg.solve(transposed, generalized)
    except Exception:  # numba raises LinAlgError for an exactly singular J
        return np.linalg.lstsq(transposed, generalized)[0]


def thrust_for_acceleration(model: ReducedModel, jacobian: np.ndarray, passive_coordinates: np.ndarray,
                            passive_rates: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
    """Eq. (26) at (q_p, q_p_dot) for q_p_ddot = nu_1: stacked world thrusts (9,). `jacobian` is filled in place."""
    generalized = model.generalized_forces(passive_coordinates, passive_rates, acceleration)
    model.jacobian(passive_coordinates, out=jacobian)
    return solve_thrusts(jacobian, generalized)


@kernel
def tracking_acceleration_into(q, q_dot, reference, kp, kd, error, out):
    """nu_1 = q_p_ddot^d - Kp (q_p - q_p^d) - Kd (q_p_dot - q_p_dot^d), eq. (33); error = q_p - q_p^d."""
    for j in range(9):
        error[j] = q[j] - reference[0, j]
        out[j] = reference[2, j] - kp * error[j] - kd * (q_dot[j] - reference[1, j])


@kernel
def drag_compensation_into(drone_angles, tip_velocities, drag, out):
    """R_i A R_i^T v_i, minus the world drag of eq. (42) on each drone, into out (3, 3); v_i = rows of J q_p_dot."""
    rotation, local = np.empty((3, 3)), np.empty(3)
    for i in range(3):
        if drag[0] == drag[1] == drag[2]:  # R a I R^T = a I: no attitude needed
            out[i] = drag[0] * tip_velocities[i]
        else:
            rotation_into(drone_angles[i], rotation)
            transposed_matvec_into(rotation, tip_velocities[i], local)
            matvec_into(rotation, drag * local, out[i])


@kernel
def interpolate_into(table, period, t, out):
    """Row-linear interpolation of a table sampled every `period` s from t = 0, at t (held at both ends)."""
    position = min(max(t / period, 0.0), table.shape[0] - 1.0)
    index = min(int(position), table.shape[0] - 2)
    fraction = position - index
    out[:] = (1.0 - fraction) * table[index] + fraction * table[index + 1]


FEEDFORWARD_PERIOD_S = 0.005


def hover_setpoint(params: RobotParameters, model: ReducedModel, passive_coordinates: np.ndarray) -> np.ndarray:
    """Drone angles (3, 3) whose thrusts hold q_p at rest: eq. (26) with nu_1 = 0, then eqs. (28)-(29)."""
    thrusts = thrust_for_acceleration(model, np.empty((9, 9)), passive_coordinates, np.zeros(9), np.zeros(9))
    return attitude_for_thrusts(thrusts.reshape(3, 3), params.min_thrust_z, params.max_thrust,
                                params.yaw_reference)[2]


class AttitudeFeedforward:
    """Desired drone angles along the mission's reference, tabulated every 5 ms, and their derivatives.

    Built once per mission: the thrusts of eq. (26) with nu_1 = q_p_ddot^d on the reference (plus
    the drag compensation, if on), mapped to angles by eqs. (28)-(29), differentiated twice by
    central differences of the table.
    """

    def __init__(self, mission: Mission, model: ReducedModel, params: RobotParameters) -> None:
        # The reference is a 9th-degree polynomial per segment: a 5 ms table resolves its angle
        # derivatives to far below the noise, at a tenth of the cost of one entry per control step.
        self.dt = FEEDFORWARD_PERIOD_S
        times = np.arange(0.0, mission.duration + 2.0 * self.dt, self.dt)
        reference = mission.evaluate(times, order=2)
        jacobian = np.empty((9, 9))
        angles = np.empty((len(times), 3, 3))
        thrust_table = np.empty((len(times), 3, 3))
        drag = np.asarray(params.drag) * params.drag_compensation
        for k in range(len(times)):
            thrusts = thrust_for_acceleration(model, jacobian, reference[0, k], reference[1, k],
                                              reference[2, k]).reshape(3, 3)
            # The drag compensation along the reference; an anisotropic A is taken in the world
            # frame here (exact for the isotropic A of the paper).
            thrusts += drag * (jacobian @ reference[1, k]).reshape(3, 3)
            thrust_table[k], _, _ = attitude_for_thrusts(thrusts, params.min_thrust_z, params.max_thrust,
                                                         params.yaw_reference, angles=angles[k])
        self.thrusts = thrust_table
        self.rates = np.gradient(angles, self.dt, axis=0)
        self.accelerations = np.gradient(self.rates, self.dt, axis=0)

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(t_ff, eta_dot^d, eta_ddot^d), each (3 drones, 3), linearly interpolated at time t (held after the end)."""
        out = np.empty((3, 3, 3))
        for table, row in zip((self.thrusts, self.rates, self.accelerations), out):
            interpolate_into(table, self.dt, float(t), row)
        return out[0], out[1], out[2]


@kernel
def _finish_setpoints(t, thrusts, jacobian, q, q_dot, drone_angles, drag, drag_compensation, ff_period, ff_thrusts,
                      ff_rates, ff_accelerations, smoothing_gain, smoothed, started, min_thrust_z, max_thrust, yaw,
                      radial, platform_radius, leg_length, thrust_world, eta, eta_dot, eta_ddot, saturated) -> float:
    """From eq. (26)'s thrusts to the attitude setpoints: drag compensation, feedforward, smoothing, eqs. (28)-(29).

    Returns |det A| at the measured leg angles.
    """
    demanded = thrusts.reshape(3, 3).copy()
    if drag_compensation > 0.0:
        compensation, tip_velocities = np.empty((3, 3)), np.empty(9)
        matvec_into(jacobian, q_dot, tip_velocities)
        drag_compensation_into(drone_angles, tip_velocities.reshape(3, 3), drag, compensation)
        demanded += drag_compensation * compensation
    feedforward = np.empty((3, 3))
    interpolate_into(ff_thrusts, ff_period, t, feedforward)
    interpolate_into(ff_rates, ff_period, t, eta_dot)
    interpolate_into(ff_accelerations, ff_period, t, eta_ddot)
    # First-order low-pass of the feedback part only, started at its first value.
    if started and smoothing_gain < 1.0:
        smoothed += smoothing_gain * (demanded - feedforward - smoothed)
    else:
        smoothed[:] = demanded - feedforward
    demanded = feedforward + smoothed
    for i in range(3):
        saturated[i] = attitude_for_thrust_into(demanded[i], min_thrust_z, max_thrust, yaw, thrust_world[i], eta[i])
    return singularity_measure_of(q[6:9], radial, platform_radius, leg_length)


@dataclass
class AttitudeSetpoints:
    """What the passive controller sends to the three attitude controllers (row i = drone i); rewritten in place each step."""

    thrust_world: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    eta: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    eta_dot: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    eta_ddot: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    saturated: np.ndarray = field(default_factory=lambda: np.zeros(3, dtype=bool))
    singularity_margin: float = 0.0
    tracking_error: np.ndarray = field(default_factory=lambda: np.zeros(9))
    reference: np.ndarray = field(default_factory=lambda: np.zeros((3, 9)))  # q_p^d and its two derivatives


class PassiveController:
    """Eqs. (24)-(26), (28)-(29), (33); explicit state (the feedback smoothing), `reset()` to start over."""

    def __init__(self, params: RobotParameters, mission: Mission, model: ReducedModel | None = None) -> None:
        self.params = params
        self.model = model or ReducedModel(params)
        self._jacobian = np.empty((9, 9))
        self._acceleration = np.empty(9)
        self._smoothed_feedback = np.zeros((3, 3))
        self._smoothing_started = False
        # Feedback smoothing: alpha = dt / (T + dt); alpha = 1 (no smoothing) for T = 0.
        self._smoothing_gain = params.dt / (max(params.feedback_smoothing, 0.0) + params.dt)
        self._drag = np.asarray(params.drag, dtype=float)
        self._radial = np.ascontiguousarray(leg_directions(params)[0])
        self.setpoints = AttitudeSetpoints()
        self.load_mission(mission)

    def load_mission(self, mission: Mission) -> None:
        self.mission = mission
        self.feedforward = AttitudeFeedforward(mission, self.model, self.params)

    def reset(self) -> None:
        self._smoothing_started = False
        self.setpoints = AttitudeSetpoints()

    def update(self, t: float, coordinates: np.ndarray, rates: np.ndarray) -> AttitudeSetpoints:
        """One control step from the measured state (18 coordinates and rates) at mission time t."""
        params, out, model = self.params, self.setpoints, self.model
        q, q_dot = coordinates[:9], rates[:9]
        self.mission.reference_into(t, out.reference)
        tracking_acceleration_into(q, q_dot, out.reference, params.kp, params.kd, out.tracking_error,
                                   self._acceleration)
        thrusts = thrust_for_acceleration(model, self._jacobian, q, q_dot, self._acceleration)
        feedforward = self.feedforward
        out.singularity_margin = _finish_setpoints(
            t, thrusts, self._jacobian, q, q_dot, coordinates[9:].reshape(3, 3), self._drag,
            params.drag_compensation, feedforward.dt, feedforward.thrusts, feedforward.rates,
            feedforward.accelerations, self._smoothing_gain, self._smoothed_feedback, self._smoothing_started,
            params.min_thrust_z, params.max_thrust, params.yaw_reference, self._radial, params.platform_radius,
            params.leg_length, out.thrust_world, out.eta, out.eta_dot, out.eta_ddot, out.saturated)
        self._smoothing_started = True
        return out

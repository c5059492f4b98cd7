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
from scipy.linalg import lapack

from .kinematics import singularity_measure
from .parameters import RobotParameters
from .reduced_model import ReducedModel
from .rotations import bryant_rotation
from .thrust_mapping import attitude_for_thrusts
from .trajectory import Mission


def thrust_for_acceleration(model: ReducedModel, jacobian: np.ndarray, passive_coordinates: np.ndarray,
                            passive_rates: np.ndarray, acceleration: np.ndarray) -> np.ndarray:
    """t^d = J^-T (M nu_1 + c), eq. (26); stacked world thrusts (9,). `jacobian` is filled in place.

    Near a singularity J^-T grows without bound; an exactly singular J falls back to the
    least-squares thrust, and the thrust saturation downstream bounds the rest.
    """
    generalized = model.generalized_forces(passive_coordinates, passive_rates, acceleration)
    model.jacobian(passive_coordinates, out=jacobian)
    _, _, thrusts, info = lapack.dgesv(jacobian.T, generalized)
    if info != 0:
        thrusts = np.linalg.lstsq(jacobian.T, generalized, rcond=None)[0]
    return thrusts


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
        position = min(max(t / self.dt, 0.0), len(self.rates) - 1.0)
        index = min(int(position), len(self.rates) - 2)
        fraction = position - index
        return tuple((1.0 - fraction) * table[index] + fraction * table[index + 1]
                     for table in (self.thrusts, self.rates, self.accelerations))


@dataclass
class AttitudeSetpoints:
    """What the passive controller sends to the three attitude controllers (row i = drone i)."""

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
        self._smoothed_feedback: np.ndarray | None = None
        self._isotropic_drag = len(set(params.drag)) == 1
        self._jacobian = np.empty((9, 9))
        self.setpoints = AttitudeSetpoints()
        self.load_mission(mission)

    def load_mission(self, mission: Mission) -> None:
        self.mission = mission
        self.feedforward = AttitudeFeedforward(mission, self.model, self.params)

    def reset(self) -> None:
        self._smoothed_feedback = None
        self.setpoints = AttitudeSetpoints()

    def update(self, t: float, coordinates: np.ndarray, rates: np.ndarray) -> AttitudeSetpoints:
        """One control step from the measured state (18 coordinates and rates) at mission time t."""
        params, out = self.params, self.setpoints
        q, q_dot = coordinates[:9], rates[:9]
        out.reference = reference = self.mission.evaluate(t, order=2)
        np.subtract(q, reference[0], out=out.tracking_error)
        acceleration = reference[2] - params.kp * out.tracking_error - params.kd * (q_dot - reference[1])  # eq. 33
        thrusts = thrust_for_acceleration(self.model, self._jacobian, q, q_dot, acceleration).reshape(3, 3)
        if params.drag_compensation > 0.0:
            thrusts += params.drag_compensation * self.drag_force_opposite(coordinates[9:].reshape(3, 3),
                                                                           (self._jacobian @ q_dot).reshape(3, 3))
        feedforward, out.eta_dot, out.eta_ddot = self.feedforward.at(t)
        thrusts = feedforward + self.smooth(thrusts - feedforward)
        out.thrust_world, out.saturated, _ = attitude_for_thrusts(thrusts, params.min_thrust_z, params.max_thrust,
                                                                  params.yaw_reference, angles=out.eta)
        out.singularity_margin = float(singularity_measure(q[6:9], params))
        return out

    def smooth(self, feedback: np.ndarray) -> np.ndarray:
        """First-order low-pass (time constant `feedback_smoothing`) of the feedback thrusts, started at the first value."""
        if self._smoothed_feedback is None or self.params.feedback_smoothing <= 0.0:
            self._smoothed_feedback = feedback.copy()
        else:
            self._smoothed_feedback += (self.params.dt / (self.params.feedback_smoothing + self.params.dt)) * \
                (feedback - self._smoothed_feedback)
        return self._smoothed_feedback

    def drag_force_opposite(self, drone_angles: np.ndarray, tip_velocities: np.ndarray) -> np.ndarray:
        """R_i A R_i^T v_i, minus the world drag of eq. (42) on each drone (3, 3), with v_i = J q_p_dot."""
        if self._isotropic_drag:  # R a I R^T = a I: no attitude needed
            return self.params.drag[0] * tip_velocities
        rotation = bryant_rotation(drone_angles)
        local = np.einsum("ikj,ik->ij", rotation, tip_velocities) * np.asarray(self.params.drag)
        return np.einsum("ijk,ik->ij", rotation, local)

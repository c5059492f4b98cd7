"""Passive-architecture controller, section IV-A/B: feedback linearisation and PD, eqs. (24)-(26) and (33).

From the measured passive coordinates it computes each drone's desired world thrust t_i^d, then
the attitude setpoint that realises it (eqs. 28-29). The derivatives of the desired drone angles
are taken from the attitude feedforward (see `AttitudeFeedforward`): they are the derivatives of
the angles that the model needs along the reference trajectory, which is known in advance, so they
are exact and noise-free; the feedback part of eta^d is left to the sliding-mode loop (its
derivative, differentiated from noisy measurements, would inject noise at the control rate).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import lapack

from .kinematics import singularity_measure
from .parameters import RobotParameters
from .reduced_model import ReducedModel
from .state_filter import DoubleIntegratorFilter
from .thrust_mapping import desired_roll_pitch, saturate_thrust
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


class AttitudeFeedforward:
    """Desired drone angles along the mission's reference, tabulated at the control rate, and their derivatives.

    Built once per mission: the thrusts of eq. (26) with nu_1 = q_p_ddot^d on the reference, mapped
    to angles by eqs. (28)-(29), differentiated twice by central differences of the table.
    """

    def __init__(self, mission: Mission, model: ReducedModel, params: RobotParameters) -> None:
        self.dt = params.dt
        times = np.arange(0.0, mission.duration + 2.0 * self.dt, self.dt)
        reference = mission.evaluate(times, order=2)
        jacobian = np.empty((9, 9))
        angles = np.empty((len(times), 3, 3))
        for k in range(len(times)):
            thrusts = thrust_for_acceleration(model, jacobian, reference[0, k], reference[1, k], reference[2, k])
            thrusts, _ = saturate_thrust(thrusts.reshape(3, 3), params.min_thrust_z, params.max_thrust)
            angles[k, :, 0], angles[k, :, 1] = desired_roll_pitch(thrusts)
        angles[:, :, 2] = params.yaw_reference
        self.rates = np.gradient(angles, self.dt, axis=0)
        self.accelerations = np.gradient(self.rates, self.dt, axis=0)

    def derivatives(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(eta_dot^d, eta_ddot^d), each (3 drones, 3), linearly interpolated at time t (held after the end)."""
        position = min(max(t / self.dt, 0.0), len(self.rates) - 1.0)
        index = min(int(position), len(self.rates) - 2)
        fraction = position - index
        rates = (1.0 - fraction) * self.rates[index] + fraction * self.rates[index + 1]
        accelerations = (1.0 - fraction) * self.accelerations[index] + fraction * self.accelerations[index + 1]
        return rates, accelerations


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


class PassiveController:
    """Eqs. (24)-(26), (28)-(29), (33) with a measurement filter; explicit state, `reset()` to start over."""

    def __init__(self, params: RobotParameters, mission: Mission, filter_acceleration_noise: float = 0.5,
                 model: ReducedModel | None = None) -> None:
        self.params = params
        self.model = model or ReducedModel(params)
        self.filter = DoubleIntegratorFilter(9, params.dt, filter_acceleration_noise, params.noise_amplitude / np.sqrt(3),
                                             params.rate_noise_amplitude / np.sqrt(3))
        self._jacobian = np.empty((9, 9))
        self.setpoints = AttitudeSetpoints()
        self.load_mission(mission)

    def load_mission(self, mission: Mission) -> None:
        self.mission = mission
        self.feedforward = AttitudeFeedforward(mission, self.model, self.params)

    def reset(self) -> None:
        self.filter.reset()
        self.setpoints = AttitudeSetpoints()

    def update(self, t: float, passive_coordinates: np.ndarray, passive_rates: np.ndarray) -> AttitudeSetpoints:
        """One control step from measured q_p, q_p_dot at mission time t."""
        params, out = self.params, self.setpoints
        q, q_dot = self.filter.update(passive_coordinates, passive_rates)
        reference = self.mission.evaluate(t, order=2)
        np.subtract(q, reference[0], out=out.tracking_error)
        acceleration = reference[2] - params.kp * out.tracking_error - params.kd * (q_dot - reference[1])  # eq. 33
        thrusts = thrust_for_acceleration(self.model, self._jacobian, q, q_dot, acceleration)
        out.thrust_world, out.saturated = saturate_thrust(thrusts.reshape(3, 3), params.min_thrust_z,
                                                          params.max_thrust)
        out.eta[:, 0], out.eta[:, 1] = desired_roll_pitch(out.thrust_world)
        out.eta[:, 2] = params.yaw_reference
        out.eta_dot, out.eta_ddot = self.feedforward.derivatives(t)
        out.singularity_margin = float(singularity_measure(q[6:9], params))
        self.filter.predict(acceleration)
        return out

"""Measurement filter for coordinates that the closed loop turns into double integrators (eqs. 25 and 35).

Under the control laws, each passive coordinate obeys q_ddot = nu_1 and each drone angle
eta_ddot = nu_2, with nu known to the controller. A steady-state Kalman filter on that model, fed
with the noisy coordinate and rate measurements and the commanded acceleration, removes most of the
white measurement noise without the lag of a plain low-pass filter. Model errors (drag,
attitude lag, the neglected rotor dynamics) enter as the process noise `acceleration_noise`.
Gains come from the discrete algebraic Riccati equation (scipy), once, at construction.
"""
from __future__ import annotations

import numpy as np
from scipy.linalg import solve_discrete_are


def kalman_gain(dt: float, acceleration_noise: float, position_noise: float, rate_noise: float) -> np.ndarray:
    """Steady-state gain K (2x2) of x = [position, rate], x+ = F x + G a, measured z = x + v (variances given as std)."""
    transition = np.array([[1.0, dt], [0.0, 1.0]])
    input_map = np.array([[0.5 * dt * dt], [dt]])
    process = acceleration_noise ** 2 * (input_map @ input_map.T) + 1e-18 * np.eye(2)
    measurement = np.diag([position_noise ** 2, rate_noise ** 2])
    covariance = solve_discrete_are(transition.T, np.eye(2), process, measurement)  # a priori covariance
    return covariance @ np.linalg.inv(covariance + measurement)


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angle(s) wrapped into [-pi, pi)."""
    return np.remainder(angle + np.pi, 2.0 * np.pi) - np.pi


class DoubleIntegratorFilter:
    """Filters n independent coordinates: predict with the commanded acceleration, correct with the measurement."""

    def __init__(self, size: int, dt: float, acceleration_noise: float, position_noise: float,
                 rate_noise: float, angular: bool = False) -> None:
        self.dt = dt
        self.angular = angular  # wrap position errors into (-pi, pi] so an angle crossing +-pi is no jump
        self.enabled = acceleration_noise > 0.0 and (position_noise > 0.0 or rate_noise > 0.0)
        self.gain = kalman_gain(dt, acceleration_noise, max(position_noise, 1e-12), max(rate_noise, 1e-12)) \
            if self.enabled else np.eye(2)
        self.position = np.zeros(size)
        self.rate = np.zeros(size)
        self.initialised = False

    def reset(self) -> None:
        self.initialised = False

    def update(self, position: np.ndarray, rate: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Correct the prediction with a measurement; returns the filtered (position, rate) (owned arrays)."""
        if not self.initialised or not self.enabled:
            self.position[:] = position
            self.rate[:] = rate
            self.initialised = True
            return self.position, self.rate
        position_error = position - self.position
        if self.angular:
            position_error = wrap_angle(position_error)
        rate_error = rate - self.rate
        gain = self.gain
        self.position += gain[0, 0] * position_error + gain[0, 1] * rate_error
        self.rate += gain[1, 0] * position_error + gain[1, 1] * rate_error
        return self.position, self.rate

    def predict(self, acceleration: np.ndarray) -> None:
        """Propagate one step with the commanded acceleration (call after computing the command)."""
        if self.initialised and self.enabled:
            self.position += self.dt * self.rate + 0.5 * self.dt * self.dt * acceleration
            self.rate += self.dt * acceleration

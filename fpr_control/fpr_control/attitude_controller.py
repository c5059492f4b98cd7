"""Sliding-mode attitude controller of one or several quadrotors, eqs. (34)-(37) with the sat() of eq. (41).

sigma = (eta_dot - eta_dot^d) + lambda (eta - eta^d)                       (36)
nu_2  = eta_ddot^d - lambda (eta_dot - eta_dot^d) - Ks sat(sigma / eps)  (37), (41)
tau   = the torque giving eta_ddot = nu_2 by eq. (21)                       (34)
u1    = z_i . t_i^d with the drone's measured attitude                      (30)
Arrays may hold one drone (shape (3,)) or all three (shape (3, 3)).
"""
from __future__ import annotations

import numpy as np

from .drone_attitude import attitude_torque
from .parameters import RobotParameters
from .thrust_mapping import thrust_input


def sliding_mode_acceleration(error: np.ndarray, error_rate: np.ndarray, eta_ddot_desired: np.ndarray,
                              smc_lambda: float, smc_ks: float, smc_eps: float) -> np.ndarray:
    """nu_2 of eq. (37) with sign() replaced by the boundary-layer sat() of eq. (41)."""
    sigma = error_rate + smc_lambda * error
    return eta_ddot_desired - smc_lambda * error_rate - smc_ks * np.clip(sigma / smc_eps, -1.0, 1.0)


class AttitudeController:
    """Eqs. (30), (34)-(37), (41) for one drone or several at once. Stateless: `reset()` is there for symmetry."""

    def __init__(self, params: RobotParameters) -> None:
        self.params = params
        self.inertia = params.drone_inertia_matrix

    def reset(self) -> None:
        """Nothing to forget: the law uses the current measurement and setpoint only."""

    def update(self, eta: np.ndarray, eta_dot: np.ndarray, thrust_world: np.ndarray, eta_desired: np.ndarray,
               eta_dot_desired: np.ndarray, eta_ddot_desired: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u1, tau) from the measured attitude and the setpoint: u1 shape (drones,) and tau (drones, 3)."""
        params = self.params
        nu2 = sliding_mode_acceleration(wrap_angle(eta - eta_desired), eta_dot - eta_dot_desired, eta_ddot_desired,
                                        params.smc_lambda, params.smc_ks, params.smc_eps)
        torque = attitude_torque(eta, eta_dot, nu2, self.inertia)
        thrust = np.clip(thrust_input(thrust_world, eta), 0.0, params.max_thrust)
        return thrust, torque


def wrap_angle(angle: np.ndarray) -> np.ndarray:
    """Angle differences wrapped into [-pi, pi), so a yaw error across +-pi is small, not 2 pi."""
    return np.remainder(angle + np.pi, 2.0 * np.pi) - np.pi

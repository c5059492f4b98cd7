"""Attitude dynamics of one quadrotor in its absolute Bryant angles, eq. (21) and its inverse.

tau = I (T eta_ddot + T_dot eta_dot) + (T eta_dot) x I (T eta_dot), with omega = T eta_dot (eq. 19-20).
Both functions take one drone (eta of shape (3,)) or all three at once (shape (3, 3)).
"""
from __future__ import annotations

import numpy as np

from .rotations import angular_velocity_matrix, angular_velocity_matrix_rate, cross


def attitude_torque(eta: np.ndarray, eta_dot: np.ndarray, eta_ddot: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """Body torque tau that produces the angle accelerations eta_ddot, eq. (21)."""
    transform = angular_velocity_matrix(eta)
    omega = np.einsum("...ij,...j->...i", transform, eta_dot)
    omega_dot = (np.einsum("...ij,...j->...i", transform, eta_ddot)
                 + np.einsum("...ij,...j->...i", angular_velocity_matrix_rate(eta, eta_dot), eta_dot))
    return omega_dot @ inertia.T + cross(omega, omega @ inertia.T)


def attitude_acceleration(eta: np.ndarray, eta_dot: np.ndarray, tau: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """eta_ddot under the body torque tau: eq. (21) solved for the accelerations."""
    transform = angular_velocity_matrix(eta)
    omega = np.einsum("...ij,...j->...i", transform, eta_dot)
    omega_dot = np.linalg.solve(inertia, (tau - cross(omega, omega @ inertia.T))[..., None])[..., 0]
    rhs = omega_dot - np.einsum("...ij,...j->...i", angular_velocity_matrix_rate(eta, eta_dot), eta_dot)
    return np.linalg.solve(transform, rhs[..., None])[..., 0]

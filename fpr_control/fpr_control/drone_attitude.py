"""Attitude dynamics of one quadrotor in its absolute Bryant angles, eq. (21) and its inverse.

tau = I (T eta_ddot + T_dot eta_dot) + (T eta_dot) x I (T eta_dot), with omega = T eta_dot (eq. 19-20).
The kernels (`*_into`) serve one drone; the public functions one drone (eta of shape (3,)) or
several at once (shape (n, 3)).
"""
from __future__ import annotations

import numpy as np

from .compiled import kernel, map_rows, matvec_into
from .rotations import angular_velocity_matrix_into, angular_velocity_matrix_rate_into, cross_into


@kernel
def _omega_and_bias(eta, eta_dot, inertia):
    """(T, T_dot eta_dot, omega x I omega) of one drone, omega = T eta_dot."""
    transform, rate = np.empty((3, 3)), np.empty((3, 3))
    angular_velocity_matrix_into(eta, transform)
    angular_velocity_matrix_rate_into(eta, eta_dot, rate)
    omega, momentum, rate_term, gyroscopic = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    matvec_into(transform, eta_dot, omega)
    matvec_into(inertia, omega, momentum)
    cross_into(omega, momentum, gyroscopic)
    matvec_into(rate, eta_dot, rate_term)
    return transform, rate_term, gyroscopic


@kernel
def attitude_torque_into(eta, eta_dot, eta_ddot, inertia, out):
    """Body torque tau that produces the angle accelerations eta_ddot, eq. (21), of one drone into out (3,)."""
    transform, rate_term, gyroscopic = _omega_and_bias(eta, eta_dot, inertia)
    omega_dot = np.empty(3)
    matvec_into(transform, eta_ddot, omega_dot)
    omega_dot += rate_term
    matvec_into(inertia, omega_dot, out)
    out += gyroscopic


@kernel
def attitude_acceleration_into(eta, eta_dot, tau, inertia, out):
    """eta_ddot under the body torque tau: eq. (21) solved for the accelerations, into out (3,)."""
    transform, rate_term, gyroscopic = _omega_and_bias(eta, eta_dot, inertia)
    out[:] = np.linalg.solve(transform, np.linalg.solve(inertia, tau - gyroscopic) - rate_term)


@kernel
def _torques(eta, eta_dot, eta_ddot, inertia, out):
    for i in range(eta.shape[0]):
        attitude_torque_into(eta[i], eta_dot[i], eta_ddot[i], inertia, out[i])


@kernel
def _accelerations(eta, eta_dot, tau, inertia, out):
    for i in range(eta.shape[0]):
        attitude_acceleration_into(eta[i], eta_dot[i], tau[i], inertia, out[i])


def _inertia(inertia) -> np.ndarray:
    inertia = np.ascontiguousarray(inertia, dtype=float)
    if inertia.shape != (3, 3):
        raise ValueError(f"inertia must be a 3x3 matrix, got shape {inertia.shape}")
    return inertia


def attitude_torque(eta: np.ndarray, eta_dot: np.ndarray, eta_ddot: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """Body torque tau that produces the angle accelerations eta_ddot, eq. (21)."""
    return map_rows(_torques, (3,), eta, eta_dot, eta_ddot, constants=(_inertia(inertia),))


def attitude_acceleration(eta: np.ndarray, eta_dot: np.ndarray, tau: np.ndarray, inertia: np.ndarray) -> np.ndarray:
    """eta_ddot under the body torque tau: eq. (21) solved for the accelerations."""
    return map_rows(_accelerations, (3,), eta, eta_dot, tau, constants=(_inertia(inertia),))

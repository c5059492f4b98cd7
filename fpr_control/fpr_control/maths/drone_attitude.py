"""Attitude dynamics of one quadrotor in its absolute Bryant angles, eq. (21): the torque for given angle accelerations.

tau = I (T eta_ddot + T_dot eta_dot) + (T eta_dot) x I (T eta_dot), with omega = T eta_dot (eq. 19-20).
The kernel serves one drone (the attitude controller's eq. 34).
"""
from __future__ import annotations

import numpy as np

from fpr_control.common.compiled import kernel, matvec_into
from fpr_control.maths.rotations import angular_velocity_matrix_into, angular_velocity_matrix_rate_into, cross_into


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

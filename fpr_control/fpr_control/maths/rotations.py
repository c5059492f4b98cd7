"""Bryant-angle conventions of the paper (eq. 1 and 20): R = Rx(phi) Ry(theta) Rz(psi) and omega = T(eta) eta_dot.

Each convention is one compiled kernel on one body (`*_into`, writing into `out`), which the
other kernels call directly; the public functions take angles as arrays whose last axis is
(phi, theta, psi), so one call serves one drone (shape (3,)), all three (shape (3, 3)) or a grid.
"""
from __future__ import annotations

import math

import numpy as np

from fpr_control.common.compiled import kernel, map_rows


@kernel
def cross_into(a, b, out):
    """out = a x b for 3-vectors."""
    out[0] = a[1] * b[2] - a[2] * b[1]
    out[1] = a[2] * b[0] - a[0] * b[2]
    out[2] = a[0] * b[1] - a[1] * b[0]


@kernel
def rotation_into(eta, out):
    """R = Rx(phi) Ry(theta) Rz(psi) (eq. 1), local frame -> world, of one body into out (3, 3)."""
    sphi, stheta, spsi = math.sin(eta[0]), math.sin(eta[1]), math.sin(eta[2])
    cphi, ctheta, cpsi = math.cos(eta[0]), math.cos(eta[1]), math.cos(eta[2])
    out[0, 0] = ctheta * cpsi
    out[0, 1] = -ctheta * spsi
    out[0, 2] = stheta
    out[1, 0] = cphi * spsi + sphi * stheta * cpsi
    out[1, 1] = cphi * cpsi - sphi * stheta * spsi
    out[1, 2] = -sphi * ctheta
    out[2, 0] = sphi * spsi - cphi * stheta * cpsi
    out[2, 1] = sphi * cpsi + cphi * stheta * spsi
    out[2, 2] = cphi * ctheta


@kernel
def angles_into(rotation, out):
    """Inverse of `rotation_into`, theta in [-pi/2, pi/2], into out (3,)."""
    out[0] = math.atan2(-rotation[1, 2], rotation[2, 2])
    out[1] = math.atan2(rotation[0, 2], math.hypot(rotation[1, 2], rotation[2, 2]))
    out[2] = math.atan2(-rotation[0, 1], rotation[0, 0])


@kernel
def angular_velocity_matrix_into(eta, out):
    """T(eta) of eq. (20), body-frame omega = T eta_dot, into out (3, 3).

    Derived from R = Rx Ry Rz (omega = R^T (phi_dot x + Rx theta_dot y + Rx Ry psi_dot z));
    it agrees with the paper's matrix, and test_rotations checks it against R numerically.
    """
    stheta, spsi = math.sin(eta[1]), math.sin(eta[2])
    ctheta, cpsi = math.cos(eta[1]), math.cos(eta[2])
    out[0, 0], out[0, 1], out[0, 2] = ctheta * cpsi, spsi, 0.0
    out[1, 0], out[1, 1], out[1, 2] = -ctheta * spsi, cpsi, 0.0
    out[2, 0], out[2, 1], out[2, 2] = stheta, 0.0, 1.0


@kernel
def angular_velocity_matrix_rate_into(eta, eta_dot, out):
    """dT/dt along the motion (eta, eta_dot), as eq. (21) needs it, into out (3, 3)."""
    stheta, spsi = math.sin(eta[1]), math.sin(eta[2])
    ctheta, cpsi = math.cos(eta[1]), math.cos(eta[2])
    theta_dot, psi_dot = eta_dot[1], eta_dot[2]
    out[0, 0] = -stheta * cpsi * theta_dot - ctheta * spsi * psi_dot
    out[0, 1], out[0, 2] = cpsi * psi_dot, 0.0
    out[1, 0] = stheta * spsi * theta_dot - ctheta * cpsi * psi_dot
    out[1, 1], out[1, 2] = -spsi * psi_dot, 0.0
    out[2, 0], out[2, 1], out[2, 2] = ctheta * theta_dot, 0.0, 0.0


@kernel
def angle_rates_into(eta, omega, out):
    """eta_dot = T(eta)^-1 omega (eq. 20 inverted in closed form), body-frame omega, into out (3,)."""
    spsi, cpsi = math.sin(eta[2]), math.cos(eta[2])
    phi_dot = (cpsi * omega[0] - spsi * omega[1]) / math.cos(eta[1])
    out[0], out[1], out[2] = phi_dot, spsi * omega[0] + cpsi * omega[1], omega[2] - math.sin(eta[1]) * phi_dot


@kernel
def _rotations(eta, out):
    for i in range(eta.shape[0]):
        rotation_into(eta[i], out[i])


@kernel
def _angles(rotation, out):
    for i in range(rotation.shape[0]):
        angles_into(rotation[i], out[i])


@kernel
def _angular_velocity_matrices(eta, out):
    for i in range(eta.shape[0]):
        angular_velocity_matrix_into(eta[i], out[i])


@kernel
def _angular_velocity_matrix_rates(eta, eta_dot, out):
    for i in range(eta.shape[0]):
        angular_velocity_matrix_rate_into(eta[i], eta_dot[i], out[i])


@kernel
def _angle_rates(eta, omega, out):
    for i in range(eta.shape[0]):
        angle_rates_into(eta[i], omega[i], out[i])


@kernel
def _crosses(a, b, out):
    for i in range(a.shape[0]):
        cross_into(a[i], b[i], out[i])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis, broadcasting the leading ones."""
    return map_rows(_crosses, (3,), a, b)


def bryant_rotation(eta: np.ndarray) -> np.ndarray:
    """R = Rx(phi) Ry(theta) Rz(psi) (eq. 1): maps a vector from the local frame to the world. Shape (..., 3, 3)."""
    return map_rows(_rotations, (3, 3), eta)


def bryant_angles(rotation: np.ndarray) -> np.ndarray:
    """Inverse of `bryant_rotation`, with theta in [-pi/2, pi/2]. Shape (..., 3)."""
    rotation = np.asarray(rotation, dtype=float)
    if rotation.shape[-2:] != (3, 3):
        raise ValueError(f"expected rotation matrices (..., 3, 3), got shape {rotation.shape}")
    out = np.empty(rotation.shape[:-1])
    _angles(np.ascontiguousarray(rotation.reshape(-1, 3, 3)), out.reshape(-1, 3))
    return out


def angular_velocity_matrix(eta: np.ndarray) -> np.ndarray:
    """T(eta) of eq. (20): body-frame angular velocity omega = T(eta) @ eta_dot. Shape (..., 3, 3)."""
    return map_rows(_angular_velocity_matrices, (3, 3), eta)


def angular_velocity_matrix_rate(eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
    """dT/dt along the motion (eta, eta_dot), as eq. (21) needs it. Shape (..., 3, 3)."""
    return map_rows(_angular_velocity_matrix_rates, (3, 3), eta, eta_dot)


def angle_rates(eta: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """eta_dot = T(eta)^-1 omega, the inverse of eq. (20), from body-frame angular velocities. Shape (..., 3)."""
    return map_rows(_angle_rates, (3,), eta, omega)

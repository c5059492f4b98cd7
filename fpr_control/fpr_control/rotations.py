"""Bryant-angle conventions of the paper (eq. 1 and 20): R = Rx(phi) Ry(theta) Rz(psi) and omega = T(eta) eta_dot.

Every function takes angles as arrays whose last axis is (phi, theta, psi), so one
call serves one drone (shape (3,)) or all three at once (shape (3, 3)).
"""
from __future__ import annotations

import numpy as np


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis; np.cross's axis handling costs more than the product for 3-vectors."""
    out = np.empty(np.broadcast_shapes(np.shape(a), np.shape(b)))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def bryant_rotation(eta: np.ndarray) -> np.ndarray:
    """R = Rx(phi) Ry(theta) Rz(psi) (eq. 1): maps a vector from the local frame to the world. Shape (..., 3, 3)."""
    eta = np.asarray(eta, dtype=float)
    sphi, stheta, spsi = np.sin(eta[..., 0]), np.sin(eta[..., 1]), np.sin(eta[..., 2])
    cphi, ctheta, cpsi = np.cos(eta[..., 0]), np.cos(eta[..., 1]), np.cos(eta[..., 2])
    rotation = np.empty(eta.shape[:-1] + (3, 3))
    rotation[..., 0, 0] = ctheta * cpsi
    rotation[..., 0, 1] = -ctheta * spsi
    rotation[..., 0, 2] = stheta
    rotation[..., 1, 0] = cphi * spsi + sphi * stheta * cpsi
    rotation[..., 1, 1] = cphi * cpsi - sphi * stheta * spsi
    rotation[..., 1, 2] = -sphi * ctheta
    rotation[..., 2, 0] = sphi * spsi - cphi * stheta * cpsi
    rotation[..., 2, 1] = sphi * cpsi + cphi * stheta * spsi
    rotation[..., 2, 2] = cphi * ctheta
    return rotation


def bryant_angles(rotation: np.ndarray) -> np.ndarray:
    """Inverse of `bryant_rotation`, with theta in [-pi/2, pi/2]. Shape (..., 3)."""
    rotation = np.asarray(rotation, dtype=float)
    eta = np.empty(rotation.shape[:-2] + (3,))
    eta[..., 0] = np.arctan2(-rotation[..., 1, 2], rotation[..., 2, 2])
    eta[..., 1] = np.arctan2(rotation[..., 0, 2], np.hypot(rotation[..., 1, 2], rotation[..., 2, 2]))
    eta[..., 2] = np.arctan2(-rotation[..., 0, 1], rotation[..., 0, 0])
    return eta


def angular_velocity_matrix(eta: np.ndarray) -> np.ndarray:
    """T(eta) of eq. (20): body-frame angular velocity omega = T(eta) @ eta_dot. Shape (..., 3, 3).

    Derived from R = Rx Ry Rz (omega = R^T (phi_dot x + Rx theta_dot y + Rx Ry psi_dot z));
    it agrees with the paper's matrix, and test_rotations checks it against R numerically.
    """
    eta = np.asarray(eta, dtype=float)
    stheta, spsi = np.sin(eta[..., 1]), np.sin(eta[..., 2])
    ctheta, cpsi = np.cos(eta[..., 1]), np.cos(eta[..., 2])
    matrix = np.zeros(eta.shape[:-1] + (3, 3))
    matrix[..., 0, 0] = ctheta * cpsi
    matrix[..., 0, 1] = spsi
    matrix[..., 1, 0] = -ctheta * spsi
    matrix[..., 1, 1] = cpsi
    matrix[..., 2, 0] = stheta
    matrix[..., 2, 2] = 1.0
    return matrix


def angular_velocity_matrix_rate(eta: np.ndarray, eta_dot: np.ndarray) -> np.ndarray:
    """dT/dt along the motion (eta, eta_dot), as eq. (21) needs it. Shape (..., 3, 3)."""
    eta = np.asarray(eta, dtype=float)
    eta_dot = np.asarray(eta_dot, dtype=float)
    stheta, spsi = np.sin(eta[..., 1]), np.sin(eta[..., 2])
    ctheta, cpsi = np.cos(eta[..., 1]), np.cos(eta[..., 2])
    theta_dot, psi_dot = eta_dot[..., 1], eta_dot[..., 2]
    rate = np.zeros(eta.shape[:-1] + (3, 3))
    rate[..., 0, 0] = -stheta * cpsi * theta_dot - ctheta * spsi * psi_dot
    rate[..., 0, 1] = cpsi * psi_dot
    rate[..., 1, 0] = stheta * spsi * theta_dot - ctheta * cpsi * psi_dot
    rate[..., 1, 1] = -spsi * psi_dot
    rate[..., 2, 0] = ctheta * theta_dot
    return rate

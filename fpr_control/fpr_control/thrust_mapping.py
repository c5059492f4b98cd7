"""From a desired world thrust vector to a drone attitude and thrust input: eqs. (27)-(31), with saturation.

Saturation, in this order, per drone: an upward component t_z below `min_thrust_z` is raised to
it (eq. 28 needs t_z > 0; the horizontal components are kept, so the drone tilts at most to
atan(|t_xy| / min_thrust_z)); then a vector longer than `max_thrust` is scaled down to that length,
direction kept. Both are reported per drone.
"""
from __future__ import annotations

import numpy as np


def saturate_thrust(thrust_world: np.ndarray, min_thrust_z: float, max_thrust: float) -> tuple[np.ndarray, np.ndarray]:
    """Saturated copy of desired thrust vectors (..., 3) and a boolean (...) flag of which were changed."""
    saturated = np.array(thrust_world, dtype=float)
    low = saturated[..., 2] < min_thrust_z
    saturated[..., 2] = np.maximum(saturated[..., 2], min_thrust_z)
    norm = np.linalg.norm(saturated, axis=-1)
    high = norm > max_thrust
    saturated *= np.where(high, max_thrust / norm, 1.0)[..., None]
    return saturated, low | high


def desired_roll_pitch(thrust_world: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """phi^d = -atan2(t_y, t_z) (eq. 28) and theta^d = asin(t_x / |t|) (eq. 29)."""
    thrust_world = np.asarray(thrust_world, dtype=float)
    roll = -np.arctan2(thrust_world[..., 1], thrust_world[..., 2])
    pitch = np.arcsin(np.clip(thrust_world[..., 0] / np.linalg.norm(thrust_world, axis=-1), -1.0, 1.0))
    return roll, pitch


def attitude_for_thrusts(thrust_world: np.ndarray, min_thrust_z: float, max_thrust: float, yaw: float,
                         angles: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(saturated thrusts, saturation flags, desired angles (..., 3)): saturation, then eqs. (28)-(29), yaw given.

    `angles`, if given, receives the angles in place (and is returned)."""
    saturated, flags = saturate_thrust(thrust_world, min_thrust_z, max_thrust)
    angles = np.empty(saturated.shape) if angles is None else angles
    angles[..., 0], angles[..., 1] = desired_roll_pitch(saturated)
    angles[..., 2] = yaw
    return saturated, flags, angles


def thrust_direction(eta: np.ndarray) -> np.ndarray:
    """The drone's z axis in the world, R(eta) [0, 0, 1] = [s_theta, -s_phi c_theta, c_phi c_theta] (eq. 27)."""
    eta = np.asarray(eta, dtype=float)
    cos_theta = np.cos(eta[..., 1])
    direction = np.empty(eta.shape)
    direction[..., 0] = np.sin(eta[..., 1])
    direction[..., 1] = -np.sin(eta[..., 0]) * cos_theta
    direction[..., 2] = np.cos(eta[..., 0]) * cos_theta
    return direction


def thrust_input(thrust_world: np.ndarray, eta: np.ndarray) -> np.ndarray:
    """u1 = z_i . t_i^d (eq. 30): the desired thrust projected on the drone's measured z axis."""
    return np.einsum("...k,...k->...", thrust_direction(eta), thrust_world)

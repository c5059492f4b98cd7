"""From a desired world thrust vector to a drone attitude and thrust input: eqs. (27)-(31), with saturation.

Saturation, in this order, per drone: an upward component t_z below `min_thrust_z` is raised to
it (eq. 28 needs t_z > 0; the horizontal components are kept, so the drone tilts at most to
atan(|t_xy| / min_thrust_z)); then a vector longer than `max_thrust` is scaled down to that length,
direction kept. Both are reported per drone.

The kernels (`*_into`, `*_of`) serve one drone; `attitude_for_thrusts` takes arrays (..., 3).
"""
from __future__ import annotations

import math

import numpy as np

from fpr_control.common.compiled import as_rows, kernel


@kernel
def saturate_thrust_into(thrust_world, min_thrust_z, max_thrust, out) -> bool:
    """out = the saturated copy of one desired thrust vector; returns whether it was changed."""
    out[:] = thrust_world
    low = out[2] < min_thrust_z
    if low:
        out[2] = min_thrust_z
    norm = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2])
    high = norm > max_thrust
    if high:
        out *= max_thrust / norm
    return low or high


@kernel
def roll_pitch_of(thrust_world):
    """(phi^d, theta^d) = (-atan2(t_y, t_z), asin(t_x / |t|)), eqs. (28)-(29)."""
    norm = math.sqrt(thrust_world[0] ** 2 + thrust_world[1] ** 2 + thrust_world[2] ** 2)
    return (-math.atan2(thrust_world[1], thrust_world[2]),
            math.asin(min(max(thrust_world[0] / norm, -1.0), 1.0)))


@kernel
def attitude_for_thrust_into(thrust_world, min_thrust_z, max_thrust, yaw, saturated, angles) -> bool:
    """Saturation, then eqs. (28)-(29) with the given yaw, for one drone; returns the saturation flag."""
    flag = saturate_thrust_into(thrust_world, min_thrust_z, max_thrust, saturated)
    angles[0], angles[1] = roll_pitch_of(saturated)
    angles[2] = yaw
    return flag


@kernel
def thrust_direction_into(eta, out):
    """The drone's z axis in the world, R(eta) [0, 0, 1] = [s_theta, -s_phi c_theta, c_phi c_theta] (eq. 27)."""
    cos_theta = math.cos(eta[1])
    out[0] = math.sin(eta[1])
    out[1] = -math.sin(eta[0]) * cos_theta
    out[2] = math.cos(eta[0]) * cos_theta


@kernel
def thrust_input_of(thrust_world, eta) -> float:
    """u1 = z_i . t_i^d (eq. 30): the desired thrust projected on the drone's measured z axis."""
    direction = np.empty(3)
    thrust_direction_into(eta, direction)
    return direction[0] * thrust_world[0] + direction[1] * thrust_world[1] + direction[2] * thrust_world[2]


@kernel
def _attitudes(thrust_world, min_thrust_z, max_thrust, yaw, saturated, flags, angles):
    for i in range(thrust_world.shape[0]):
        flags[i] = attitude_for_thrust_into(thrust_world[i], min_thrust_z, max_thrust, yaw, saturated[i], angles[i])


def attitude_for_thrusts(thrust_world: np.ndarray, min_thrust_z: float, max_thrust: float, yaw: float,
                         angles: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(saturated thrusts, saturation flags, desired angles (..., 3)): saturation, then eqs. (28)-(29), yaw given.

    `angles`, if given, receives the angles in place (and is returned)."""
    rows, shape = as_rows(thrust_world)
    saturated, flags, angle_rows = np.empty(rows.shape), np.empty(len(rows), dtype=np.bool_), np.empty(rows.shape)
    _attitudes(rows, float(min_thrust_z), float(max_thrust), float(yaw), saturated, flags, angle_rows)
    if angles is None:
        angles = angle_rows.reshape(shape + (3,))
    else:
        angles[...] = angle_rows.reshape(shape + (3,))
    return saturated.reshape(shape + (3,)), flags.reshape(shape), angles

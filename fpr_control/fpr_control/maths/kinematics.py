"""Closed-form kinematics of the passive architecture: leg-tip positions O_i and the singularity measure.

Conventions (docs/conventions.md): R_i = l_r [cos g_i, sin g_i, 0] in F_p, u_i = [cos g_i, sin g_i, 0],
r_i = [-sin g_i, cos g_i, 0], O_i = R_i + l_leg (cos q_i u_i - sin q_i z_p) in F_p, for N = geometry.drone_count
legs (i = 1..N). All functions broadcast over leading axes, so a whole grid of configurations is one call.

The singularity measure (`singularity_measure`, `singularity_measure_of`): with N = 3 drones the paper's |det A|
(eqs. 8-9), unchanged. For any N it is the smallest singular value of the normalised constraint matrix K
(3N x (6 + N), `constraint_matrix_into`), the leg tips' velocities in F_p per unit platform velocity, platform
angular velocity (in F_p, so that the platform's Bryant angles and pose do not enter, as they do not in det A) and
leg rates: row block i = [I3, -[O_i]x / L, e_i dO_i/dq_i / l_leg], L = l_r + l_leg, so every column is
dimensionless. The drones' thrusts reach the passive coordinates through K^T (eq. 22's J^T, up to the pose and the
Bryant rates), so K losing rank is the loss of control the paper's det A detects; at N = 3 both vanish together
and on a random grid over the workspace they rank the configurations alike (Spearman correlation above 0.9,
fpr_control/test/test_kinematics.py). Missions and goals are refused below `control.singularity_threshold` on
whichever applies (`trajectory.check_mission`).
"""
from __future__ import annotations

import functools
import math

import numpy as np

from fpr_control.common.compiled import kernel, map_rows
from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.rotations import bryant_rotation, cross_into


@functools.lru_cache(maxsize=16)
def leg_directions(params: RobotParameters) -> tuple[np.ndarray, np.ndarray]:
    """(u, r): radial directions u_i and revolute axes r_i in F_p, each of shape (3 legs, 3); read-only."""
    gamma = np.asarray(params.attachment_angles)
    radial = np.stack([np.cos(gamma), np.sin(gamma), np.zeros(len(gamma))], axis=1)
    axis = np.stack([-np.sin(gamma), np.cos(gamma), np.zeros(len(gamma))], axis=1)
    radial.flags.writeable = axis.flags.writeable = False
    return radial, axis


@kernel
def leg_tip_in_platform_into(leg_angle, radial, platform_radius, leg_length, out):
    """O_i in F_p of one leg: R_i + l_leg (cos q_i u_i - sin q_i z_p), into out (3,)."""
    reach = platform_radius + leg_length * math.cos(leg_angle)  # along u_i
    out[0], out[1], out[2] = reach * radial[0], reach * radial[1], -leg_length * math.sin(leg_angle)


@kernel
def singularity_matrix_into(leg_angles, radial, platform_radius, leg_length, out):
    """A of eq. (9) at leg angles (3,) into out (4, 4); see `singularity_matrix`."""
    tips = np.empty((3, 3))
    for i in range(3):
        sin_q = math.sin(leg_angles[i])
        out[i, 0], out[i, 1] = sin_q * radial[i, 0], sin_q * radial[i, 1]
        out[i, 2], out[i, 3] = math.cos(leg_angles[i]), -platform_radius * sin_q
        leg_tip_in_platform_into(leg_angles[i], radial[i], platform_radius, leg_length, tips[i])
    normal = np.empty(3)
    cross_into(tips[1] - tips[0], tips[2] - tips[0], normal)
    normal /= math.sqrt(normal[0] ** 2 + normal[1] ** 2 + normal[2] ** 2)
    out[3, :3] = normal
    out[3, 3] = -(normal[0] * tips[0, 0] + normal[1] * tips[0, 1] + normal[2] * tips[0, 2])


@kernel
def constraint_matrix_into(leg_angles, radial, platform_radius, leg_length, out):
    """K (3N x (6 + N)) of the module docstring at leg angles (N,), into out (zeros off its blocks)."""
    scale = 1.0 / (platform_radius + leg_length)
    tip = np.empty(3)
    out[:] = 0.0
    for i in range(leg_angles.shape[0]):
        leg_tip_in_platform_into(leg_angles[i], radial[i], platform_radius, leg_length, tip)
        sin_q, cos_q = math.sin(leg_angles[i]), math.cos(leg_angles[i])
        for k in range(3):
            out[3 * i + k, k] = 1.0
            out[3 * i + k, 6 + i] = -sin_q * radial[i, k] - (cos_q if k == 2 else 0.0)   # dO_i/dq_i / l_leg
        # -[O_i]x / L: the tip's velocity v_p + omega x O_i, omega's columns
        out[3 * i, 4], out[3 * i, 5] = tip[2] * scale, -tip[1] * scale
        out[3 * i + 1, 3], out[3 * i + 1, 5] = -tip[2] * scale, tip[0] * scale
        out[3 * i + 2, 3], out[3 * i + 2, 4] = tip[1] * scale, -tip[0] * scale


@kernel
def singularity_measure_of(leg_angles, radial, platform_radius, leg_length) -> float:
    """The singularity measure at leg angles (N,): |det A| (eqs. 8-9) for N = 3, else the smallest singular value
    of K (the module docstring)."""
    if leg_angles.shape[0] != 3:
        count = leg_angles.shape[0]
        constraints = np.empty((3 * count, 6 + count))
        constraint_matrix_into(leg_angles, radial, platform_radius, leg_length, constraints)
        if not np.all(np.isfinite(constraints)):
            return np.nan
        return np.linalg.svd(constraints)[1][-1]
    matrix = np.empty((4, 4))
    singularity_matrix_into(leg_angles, radial, platform_radius, leg_length, matrix)
    if not np.all(np.isfinite(matrix)):
        return np.nan   # numpy's det gives NaN here; numba's would raise
    return abs(np.linalg.det(matrix))


@kernel
def _tips(leg_angles, radial, platform_radius, leg_length, out):
    for n in range(leg_angles.shape[0]):
        for i in range(leg_angles.shape[1]):
            leg_tip_in_platform_into(leg_angles[n, i], radial[i], platform_radius, leg_length, out[n, i])


@kernel
def _measures(leg_angles, radial, platform_radius, leg_length, out):
    for n in range(leg_angles.shape[0]):
        out[n] = singularity_measure_of(leg_angles[n], radial, platform_radius, leg_length)


@kernel
def _singularity_matrices(leg_angles, radial, platform_radius, leg_length, out):
    for n in range(leg_angles.shape[0]):
        singularity_matrix_into(leg_angles[n], radial, platform_radius, leg_length, out[n])


def leg_tips_in_platform(leg_angles: np.ndarray, params: RobotParameters) -> np.ndarray:
    """O_i in F_p for leg angles of shape (..., N); returns (..., N legs, 3)."""
    return map_rows(_tips, (params.drone_count, 3), leg_angles, width=params.drone_count,
                    constants=(leg_directions(params)[0], params.platform_radius, params.leg_length))


def leg_tip_positions(passive_coordinates: np.ndarray, params: RobotParameters) -> np.ndarray:
    """World positions of the leg tips O_i (the drone centres) for q_p of shape (..., 6 + N); returns (..., N, 3)."""
    passive_coordinates = np.asarray(passive_coordinates, dtype=float)
    platform_rotation = bryant_rotation(passive_coordinates[..., 3:6])
    local = leg_tips_in_platform(passive_coordinates[..., 6:6 + params.drone_count], params)
    return passive_coordinates[..., None, 0:3] + np.einsum("...jk,...ik->...ij", platform_rotation, local)


def singularity_matrix(leg_angles: np.ndarray, params: RobotParameters) -> np.ndarray:
    """A of eq. (9) (N = 3 only), rows [a_i, b_i, c_i, d_i] with unit normals, written in F_p; shape (..., 4, 4).

    Plane P_i (i = 1..3) passes through O_i and contains the leg direction S1_i and the revolute
    axis S2_i = r_i; its unit normal is S1_i x r_i = cos q_i z_p + sin q_i u_i and its offset
    d_i = -n_i . O_i = -l_r sin q_i. P_4 passes through O_1, O_2, O_3. A rigid motion of the whole
    robot multiplies A by the inverse of a unit-determinant homogeneous matrix, so det A does not
    depend on the platform pose, which is why only the leg angles enter.
    """
    return map_rows(_singularity_matrices, (4, 4), leg_angles,
                    constants=(leg_directions(params)[0], params.platform_radius, params.leg_length))


def singularity_measure(leg_angles: np.ndarray, params: RobotParameters) -> np.ndarray:
    """The singularity measure of leg angles (..., N), zero exactly at the singularities of the passive
    architecture; shape (...): |det A| (eqs. 8-9) for N = 3, the smallest singular value of K otherwise."""
    if params.drone_count == 3:
        return np.abs(np.linalg.det(singularity_matrix(leg_angles, params)))
    leg_angles = np.asarray(leg_angles, dtype=float)
    rows = np.ascontiguousarray(leg_angles.reshape(-1, params.drone_count))
    out = np.empty(len(rows))
    _measures(rows, np.ascontiguousarray(leg_directions(params)[0]), params.platform_radius, params.leg_length, out)
    return out.reshape(leg_angles.shape[:-1])


def constraint_matrix(leg_angles: np.ndarray, params: RobotParameters) -> np.ndarray:
    """K of the module docstring at leg angles (N,): (3N, 6 + N)."""
    count = params.drone_count
    out = np.empty((3 * count, 6 + count))
    constraint_matrix_into(np.ascontiguousarray(leg_angles, dtype=float), leg_directions(params)[0],
                           params.platform_radius, params.leg_length, out)
    return out

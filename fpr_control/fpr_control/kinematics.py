"""Closed-form kinematics of the passive architecture: leg-tip positions O_i and the singularity measure det A (eqs. 8-9).

Conventions (DESIGN.md): R_i = l_r [cos g_i, sin g_i, 0] in F_p, u_i = [cos g_i, sin g_i, 0],
r_i = [-sin g_i, cos g_i, 0], O_i = R_i + l_leg (cos q_i u_i - sin q_i z_p) in F_p.
All functions broadcast over leading axes, so a whole grid of configurations is one call.
"""
from __future__ import annotations

import functools

import numpy as np

from .parameters import RobotParameters
from .rotations import bryant_rotation, cross


@functools.lru_cache(maxsize=16)
def leg_directions(params: RobotParameters) -> tuple[np.ndarray, np.ndarray]:
    """(u, r): radial directions u_i and revolute axes r_i in F_p, each of shape (3 legs, 3); read-only."""
    gamma = params.attachment_angles
    radial = np.stack([np.cos(gamma), np.sin(gamma), np.zeros(3)], axis=1)
    axis = np.stack([-np.sin(gamma), np.cos(gamma), np.zeros(3)], axis=1)
    radial.flags.writeable = axis.flags.writeable = False
    return radial, axis


def leg_tips_in_platform(leg_angles: np.ndarray, params: RobotParameters) -> np.ndarray:
    """O_i in F_p for leg angles of shape (..., 3); returns (..., 3 legs, 3)."""
    leg_angles = np.asarray(leg_angles, dtype=float)
    radial, _ = leg_directions(params)
    reach = params.platform_radius + params.leg_length * np.cos(leg_angles)  # along u_i
    tips = reach[..., :, None] * radial
    tips[..., 2] = -params.leg_length * np.sin(leg_angles)
    return tips


def leg_tip_positions(passive_coordinates: np.ndarray, params: RobotParameters) -> np.ndarray:
    """World positions of the leg tips O_i (the drone centres) for q_p of shape (..., 9); returns (..., 3, 3)."""
    passive_coordinates = np.asarray(passive_coordinates, dtype=float)
    platform_rotation = bryant_rotation(passive_coordinates[..., 3:6])
    local = leg_tips_in_platform(passive_coordinates[..., 6:9], params)
    return passive_coordinates[..., None, 0:3] + np.einsum("...jk,...ik->...ij", platform_rotation, local)


def singularity_matrix(leg_angles: np.ndarray, params: RobotParameters) -> np.ndarray:
    """A of eq. (9), rows [a_i, b_i, c_i, d_i] with unit normals, written in F_p; shape (..., 4, 4).

    Plane P_i (i = 1..3) passes through O_i and contains the leg direction S1_i and the revolute
    axis S2_i = r_i; its unit normal is S1_i x r_i = cos q_i z_p + sin q_i u_i and its offset
    d_i = -n_i . O_i = -l_r sin q_i. P_4 passes through O_1, O_2, O_3. A rigid motion of the whole
    robot multiplies A by the inverse of a unit-determinant homogeneous matrix, so det A does not
    depend on the platform pose, which is why only the leg angles enter.
    """
    leg_angles = np.asarray(leg_angles, dtype=float)
    radial, _ = leg_directions(params)
    sin_q, cos_q = np.sin(leg_angles), np.cos(leg_angles)
    matrix = np.empty(leg_angles.shape[:-1] + (4, 4))
    matrix[..., :3, :3] = sin_q[..., :, None] * radial
    matrix[..., :3, 2] = cos_q
    matrix[..., :3, 3] = -params.platform_radius * sin_q
    tips = leg_tips_in_platform(leg_angles, params)
    normal = cross(tips[..., 1, :] - tips[..., 0, :], tips[..., 2, :] - tips[..., 0, :])
    normal /= np.linalg.norm(normal, axis=-1, keepdims=True)
    matrix[..., 3, :3] = normal
    matrix[..., 3, 3] = -np.einsum("...k,...k->...", normal, tips[..., 0, :])
    return matrix


def singularity_measure(leg_angles: np.ndarray, params: RobotParameters) -> np.ndarray:
    """|det A| (eqs. 8-9): zero exactly at the singularities of the passive architecture; shape (...)."""
    return np.abs(np.linalg.det(singularity_matrix(leg_angles, params)))

"""The tool frame's Jacobian in the passive coordinates, and the wrench at the tool a generalised force stands for.

The tool frame is fixed in F_p at `tool.tip_position` (docs/interaction.md). Its origin is
p_t = O_p + R(eta_p) r_t, so its velocity and the platform's angular velocity, both in the world, are

    [v_t; omega] = J_t q_p_dot,   J_t = [[I, -[a]x E, 0], [0, E, 0]]   (6 x 9),

with a = R r_t the lever from O_p to the tool and E = R T(eta_p) the map from Bryant rates to the
world angular velocity (eq. 20 rotated to the world). The legs do not move the tool: the last
three columns are zero. A wrench w = (F, tau) on the platform at the tool (force, then torque
about the tool frame's origin, world frame: the suite's wrench convention) does the generalised
work J_t^T w, whose platform rows are (F, E^T (tau + a x F)). `wrench_of_generalized_force_into`
inverts those six rows in closed form; the legs' rows hold nothing a tool wrench can explain.
"""
from __future__ import annotations

import numpy as np

from fpr_control.common.compiled import kernel, matvec_into
from fpr_control.maths.rotations import angular_velocity_matrix_into, cross_into, rotation_into


@kernel
def _lever_and_rates_into(q, tip, lever, world_rates):
    """a = R(eta_p) r_t (3,) and E = R T(eta_p) (3, 3) at the passive coordinates q (9,)."""
    rotation, body_rates = np.empty((3, 3)), np.empty((3, 3))
    rotation_into(q[3:6], rotation)
    angular_velocity_matrix_into(q[3:6], body_rates)
    matvec_into(rotation, tip, lever)
    for i in range(3):
        for j in range(3):
            world_rates[i, j] = rotation[i, 0] * body_rates[0, j] + rotation[i, 1] * body_rates[1, j] + \
                rotation[i, 2] * body_rates[2, j]


@kernel
def tool_jacobian_into(q, tip, out):
    """J_t (6, 9) at q (9,): [v_t; omega] = J_t q_p_dot for the tool origin `tip` (3,) in F_p (world frame)."""
    lever, world_rates = np.empty(3), np.empty((3, 3))
    _lever_and_rates_into(q, tip, lever, world_rates)
    out[:] = 0.0
    for i in range(3):
        out[i, i] = 1.0
        for j in range(3):   # -[a]x E: row i is -(a x E_j)_i for column j
            column = world_rates[:, j]
            out[i, 3 + j] = -(lever[(i + 1) % 3] * column[(i + 2) % 3] - lever[(i + 2) % 3] * column[(i + 1) % 3])
            out[3 + i, 3 + j] = world_rates[i, j]


@kernel
def wrench_of_generalized_force_into(q, tip, generalized, out):
    """The wrench w (6,) at the tool whose J_t^T w has the platform rows of `generalized` (9,): F = g[0:3], then
    tau = E^-T g[3:6] - a x F. E is singular only where eq. (20) is (theta_p = +-pi/2)."""
    lever, world_rates, moment, lever_moment = np.empty(3), np.empty((3, 3)), np.empty(3), np.empty(3)
    _lever_and_rates_into(q, tip, lever, world_rates)
    moment[:] = np.linalg.solve(np.ascontiguousarray(world_rates.T), np.ascontiguousarray(generalized[3:6]))
    force = generalized[0:3]
    cross_into(lever, force, lever_moment)
    for i in range(3):
        out[i] = force[i]
        out[3 + i] = moment[i] - lever_moment[i]


def tool_jacobian(passive_coordinates: np.ndarray, tip_position) -> np.ndarray:
    """J_t (6, 9) at q_p for a tool origin in F_p (see the module's docstring)."""
    out = np.empty((6, 9))
    tool_jacobian_into(np.ascontiguousarray(passive_coordinates, dtype=float),
                       np.ascontiguousarray(tip_position, dtype=float), out)
    return out


def wrench_of_generalized_force(passive_coordinates: np.ndarray, tip_position, generalized: np.ndarray) -> np.ndarray:
    """The tool wrench (6,) behind the platform rows of a generalised force (9,) (see the module's docstring)."""
    out = np.empty(6)
    wrench_of_generalized_force_into(np.ascontiguousarray(passive_coordinates, dtype=float),
                                     np.ascontiguousarray(tip_position, dtype=float),
                                     np.ascontiguousarray(generalized, dtype=float), out)
    return out

"""The plant's internal coordinates: the sizes of its state, its drone frames and the ZYX joint charts of its bodies.

What `plant.Plant` and its compiled kernels (`plant_kernels`) share of the layout described in
`plant.py`'s docstring: the fixed rotations that place the platform's and the drones' spherical ZYX
joints in each of their two charts, the exact change of chart of a body between two steps, and a
drone's joint coordinates from its frame (`Plant.to_internal`).
"""
from __future__ import annotations

import math

import numpy as np



def coordinate_count(drones: int) -> int:
    """The plant's configuration size for N drones: platform 6, N legs, 3 angles per drone (6 + 4N)."""
    return 6 + 4 * drones


def state_size(drones: int) -> int:
    """The internal state's size for N drones: configuration, velocity and one chart per body (platform, drones)."""
    return 2 * coordinate_count(drones) + 1 + drones


def drones_of_state(size: int) -> int:
    """N from an internal state's size (`state_size` inverted)."""
    return (size - 13) // 9


NQ = coordinate_count(3)   # the paper's three drones, the layout of the compiled closed loop
STATE_SIZE = state_size(3)
CHART = slice(2 * NQ, STATE_SIZE)

# Platform: Rx(phi) Ry(theta) Rz(psi) = P Rz(phi) Ry(-theta) Rx(psi) P^T (P symmetric, P @ P = I).
# The platform frame is R_p = R_J P^T in both charts; chart k places the joint by P_CHARTS[k].
P_PLATFORM = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
P_CHARTS = (P_PLATFORM, np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]))
# Drone frame D in the drone joint's child frame J: x_D = y_J, y_D = z_J, z_D = x_J, so that
# R_D = R_J G = R_J[:, [1, 2, 0]] and omega_D = G^T omega_J = omega_J[[1, 2, 0]].
G_DRONE_BODY = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
BODY_FROM_JOINT = np.array([1, 2, 0])
DRONE_OMEGA = 3 + BODY_FROM_JOINT    # omega_D within a drone joint's spatial velocity (v, omega_J)
# Drone charts: the joint's parent frame in the leg frame (x_leg along the leg, y_leg = r_i).
# A ZYX joint is singular when x_J (= z_D) is along the parent's z axis: z_P = y_leg = r_i for
# chart 0, z_P = x_leg for chart 1; the two singular directions are perpendicular.
F_CHARTS = (np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),   # (z_leg, x_leg, y_leg)
             np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))   # (y_leg, z_leg, x_leg)
SWITCH_BELOW = 0.5   # |cos b| under which a body changes chart (the other one has >= sqrt(3)/2)
TWO_PI = 2.0 * math.pi


def slot_angle(slot: int, drones: int) -> int:
    """Chart slots: 0 = platform, 1..N = drones; the index of the slot's first joint angle in the configuration."""
    return 3 if slot == 0 else 6 + drones + 3 * (slot - 1)




def zyx_matrix(a: float, b: float, c: float) -> np.ndarray:
    """Rz(a) Ry(b) Rx(c), the rotation of Pinocchio's JointModelSphericalZYX at (a, b, c)."""
    sa, ca, sb, cb, sc, cc = math.sin(a), math.cos(a), math.sin(b), math.cos(b), math.sin(c), math.cos(c)
    return np.array([[ca * cb, ca * sb * sc - sa * cc, ca * sb * cc + sa * sc],
                     [sa * cb, sa * sb * sc + ca * cc, sa * sb * cc - ca * sc],
                     [-sb, cb * sc, cb * cc]])


def zyx_subspace(b: float, c: float) -> np.ndarray:
    """Motion subspace S of the ZYX joint: child-frame angular velocity = S (a, b, c)_dot."""
    sb, cb, sc, cc = math.sin(b), math.cos(b), math.sin(c), math.cos(c)
    return np.array([[-sb, 0.0, 1.0], [cb * sc, cc, 0.0], [cb * cc, -sc, 0.0]])


def switch_chart(state: np.ndarray, slot: int) -> None:
    """Re-express one body's joint angles and rates in its other chart, in place (exact).

    Both charts give the same child frame J: parent_old R_old = parent_new R_new, and the
    child-frame angular velocity relative to the parent, S(b, c) (a, b, c)_dot, is chart-free.
    """
    drones = drones_of_state(state.size)
    nq = coordinate_count(drones)
    old = int(state[2 * nq + slot])
    new = 1 - old
    k = slot_angle(slot, drones)
    parents = P_CHARTS if slot == 0 else F_CHARTS
    a, b, c = state[k:k + 3].tolist()
    rel = parents[new].T @ parents[old] @ zyx_matrix(a, b, c)
    a2 = math.atan2(rel[1, 0], rel[0, 0])
    b2 = math.atan2(-rel[2, 0], math.hypot(rel[0, 0], rel[1, 0]))
    c2 = math.atan2(rel[2, 1], rel[2, 2])
    omega_rel = zyx_subspace(b, c) @ state[nq + k:nq + k + 3]
    state[nq + k:nq + k + 3] = np.linalg.solve(zyx_subspace(b2, c2), omega_rel)
    state[k:k + 3] = (a2, b2, c2)
    state[2 * nq + slot] = float(new)


def drone_joint_coordinates(parent, parent_omega, drone_axes, drone_omega):
    """Joint angles, rates and chart of one drone from its frame and angular velocity.

    parent: rows of R_P (chart-0 parent frame of the drone joint, in the world); parent_omega:
    its angular velocity expressed in P; drone_axes: x_D, y_D, z_D in the world (the columns of
    R_D); drone_omega: omega_D in the drone frame.
    """
    atan2, hypot, sin, cos = math.atan2, math.hypot, math.sin, math.cos
    # R_J = R_D G^T has the columns (z_D, x_D, y_D); omega_J = G omega_D = (omega_D[2], omega_D[0], omega_D[1]).
    x_d, y_d, z_d = drone_axes
    w_d = drone_omega
    (p00, p01, p02), (p10, p11, p12), (p20, p21, p22) = parent
    o0, o1, o2 = parent_omega
    pw = (p00 * o0 + p01 * o1 + p02 * o2, p10 * o0 + p11 * o1 + p12 * o2, p20 * o0 + p21 * o1 + p22 * o2)
    chart = 0.0
    # Chart 0's b: sin(-b) = z_P . x_J with z_P the third column of R_P.
    if math.sqrt(max(0.0, 1.0 - (p02 * z_d[0] + p12 * z_d[1] + p22 * z_d[2]) ** 2)) < SWITCH_BELOW:
        chart = 1.0
        f = F_CHARTS[0].T @ F_CHARTS[1]            # R_P(chart 1) = R_P(chart 0) F0^T F1
        r = np.array(parent) @ f
        (p00, p01, p02), (p10, p11, p12), (p20, p21, p22) = r.tolist()   # (R_P omega_P is chart-free)
    # R_rel = R_P^T R_J = Rz(a) Ry(b) Rx(c); entry (k, l) = (column k of R_P) . (column l of R_J).
    r00 = p00 * z_d[0] + p10 * z_d[1] + p20 * z_d[2]
    r10 = p01 * z_d[0] + p11 * z_d[1] + p21 * z_d[2]
    r20 = p02 * z_d[0] + p12 * z_d[1] + p22 * z_d[2]
    r21 = p02 * x_d[0] + p12 * x_d[1] + p22 * x_d[2]
    r22 = p02 * y_d[0] + p12 * y_d[1] + p22 * y_d[2]
    a = atan2(r10, r00)
    b = atan2(-r20, hypot(r00, r10))
    c = atan2(r21, r22)
    # Relative angular velocity in J: omega_J - R_rel^T omega_P = omega_J - R_J^T (R_P omega_P).
    wx = w_d[2] - (z_d[0] * pw[0] + z_d[1] * pw[1] + z_d[2] * pw[2])
    wy = w_d[0] - (x_d[0] * pw[0] + x_d[1] * pw[1] + x_d[2] * pw[2])
    wz = w_d[1] - (y_d[0] * pw[0] + y_d[1] * pw[1] + y_d[2] * pw[2])
    # Inverse of the ZYX joint's motion subspace S(b, c).
    sb, cb, sc, cc = sin(b), cos(b), sin(c), cos(c)
    a_d = (sc * wy + cc * wz) / cb
    return (a, b, c), (a_d, cc * wy - sc * wz, wx + sb * a_d), chart

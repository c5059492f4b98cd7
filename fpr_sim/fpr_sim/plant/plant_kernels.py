"""The plant's compiled kernels: what `plant.Plant` and a compiled loop (`fpr_sim.loop.closed_loop`) step it with.

They run on a plant's `kernel_record()` (a `PlantKernel`) and on its C++ step (`plant_step`): the
RK4 step and the accelerations under the drone wrenches, the conversion of a state to the paper's
coordinates, the chart check, the drone wrenches of thrusts and torques, and those of a wind
through the drag of eq. (42).
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from fpr_control.common.compiled import kernel
from fpr_control.maths.rotations import angle_rates_into, angles_into

from fpr_sim.plant.joint_charts import SWITCH_BELOW, TWO_PI
from fpr_sim.plant.plant_step import accelerations_c, contact_wrench_c, frames_c, rk4_step_c

# A plant as a compiled loop steps it: the step's handle (address), per drone the wrench per unit input (input_map,
# N x 4 x 6), the inputs' wrenches (N x 6), per drone the drag map (N x 6 x 6), per drone the wind's wrench per unit
# of wind in the drone joint frame (wind_map, N x 6 x 3), the step's result (2 x nq), the frames' scratch
# (N + 1 x 3 x 3, N + 1 x 6), zeros for `near` and the charts the handle has loaded (N + 1,).
PlantKernel = namedtuple("PlantKernel", "address input_map wrenches drag_map_t wind_map new rotations velocities "
                                        "no_near loaded_charts")


@kernel
def _body_coordinates(rotation, omega, near, use_near, angles, rates):
    """A body's Bryant angles and their rates from its frame (rotation, omega in the body frame):
    `fpr_control.maths.rotations`' angles and T(eta)^-1; with use_near, phi and psi are shifted by whole turns to
    the values nearest near's (3,)."""
    angles_into(rotation, angles)
    if use_near:
        for k in (0, 2):
            angles[k] += TWO_PI * np.round((near[k] - angles[k]) / TWO_PI)
    angle_rates_into(angles, omega, rates)


@kernel
def _paper_coordinates(state, joint_rotations, joint_velocities, near, use_near, q, qdot):
    """Paper (q, qdot) from the drones' and the platform's joint frames after forward kinematics (`frames_c`).

    Platform and legs: the internal values, theta_p = -b, in the platform's chart 0; in chart 1
    (tumbling), R_p = R_J P_0 and omega_p = P_0 omega_J, whose columns and entries are R_J's and
    omega_J's permuted (P_0 = [[0, 0, 1], [0, -1, 0], [1, 0, 0]]), then its Bryant angles.
    Drones: R_D = R_J G, i.e. R_D[k, l] = R_J[k, (l + 1) % 3], and omega_D = omega_J[[1, 2, 0]].
    With use_near, the phi and psi of the drones (and of a platform in chart 1) are the values nearest near's (6 + 4N,).
    Joint frames: the N drones', then the platform's (row N).
    """
    nq = q.shape[0]
    drones = (nq - 6) // 4
    for j in range(6 + drones):
        q[j], qdot[j] = state[j], state[nq + j]
    q[4], qdot[4] = -q[4], -qdot[4]
    rotation, omega = np.empty((3, 3)), np.empty(3)
    if state[2 * nq] != 0.0:
        for k in range(3):
            rotation[k, 0], rotation[k, 1], rotation[k, 2] = \
                joint_rotations[drones, k, 2], -joint_rotations[drones, k, 1], joint_rotations[drones, k, 0]
        omega[0], omega[1], omega[2] = joint_velocities[drones, 5], -joint_velocities[drones, 4], \
            joint_velocities[drones, 3]
        _body_coordinates(rotation, omega, near[3:6], use_near, q[3:6], qdot[3:6])
    for i in range(drones):
        for k in range(3):
            for col in range(3):
                rotation[k, col] = joint_rotations[i, k, (col + 1) % 3]
        omega[0], omega[1], omega[2] = joint_velocities[i, 4], joint_velocities[i, 5], joint_velocities[i, 3]
        first = 6 + drones + 3 * i
        _body_coordinates(rotation, omega, near[first:first + 3], use_near, q[first:first + 3],
                          qdot[first:first + 3])


@kernel
def _plain(array, size) -> bool:
    """Whether the bridge may read `array` as `size` doubles of plain memory (numba checks no bounds)."""
    return array.flags.c_contiguous and array.size == size


@kernel
def _layout(state, wrenches) -> int:
    """nq = 6 + 4N of a state for N drones (N = rows of `wrenches`), or 0 if the sizes disagree."""
    drones = wrenches.shape[0]
    nq = 6 + 4 * drones
    return nq if _plain(state, 2 * nq + 1 + drones) and _plain(wrenches, 6 * drones) else 0


@kernel
def rk4_into(address, state, wrenches, drag_map_t, drag, h, new) -> float:
    """One RK4 step of the internal (q, v) = state[:2 nq] in the bridge into new (2, nq); its squared norm."""
    nq = _layout(state, wrenches)
    if not (nq > 0 and _plain(new, 2 * nq) and _plain(drag_map_t, 36 * wrenches.shape[0])):
        raise ValueError("rk4_into needs C-contiguous arrays: state (13 + 9N,), new (2, 6 + 4N), wrenches (N, 6), "
                         "drag (N, 6, 6)")
    return rk4_step_c(address, state[:nq].ctypes, state[nq:2 * nq].ctypes, wrenches.ctypes, drag_map_t.ctypes,
                      1 if drag else 0, h, new[0].ctypes, new[1].ctypes)


@kernel
def accelerations_into(address, state, wrenches, drag_map_t, drag, out):
    """The nq internal accelerations at state[:2 nq] under the drone wrenches (and the drag, with drag) into out."""
    nq = _layout(state, wrenches)
    if not (nq > 0 and _plain(out, nq) and _plain(drag_map_t, 36 * wrenches.shape[0])):
        raise ValueError("accelerations_into needs C-contiguous arrays: state (13 + 9N,), out (6 + 4N,), wrenches "
                         "(N, 6), drag (N, 6, 6)")
    accelerations_c(address, state[:nq].ctypes, state[nq:2 * nq].ctypes, wrenches.ctypes, drag_map_t.ctypes,
                    1 if drag else 0, out.ctypes)


@kernel
def frames_into(address, state, rotations, velocities):
    """The drone joints' and the platform's frames of `state` (`frames_c`): rotations (N + 1, 3, 3), velocities
    (N + 1, 6)."""
    drones = rotations.shape[0] - 1
    nq = 6 + 4 * drones
    if not (_plain(state, 2 * nq + 1 + drones) and _plain(rotations, 9 * (drones + 1))
            and _plain(velocities, 6 * (drones + 1))):
        raise ValueError("frames_into needs C-contiguous arrays: state (13 + 9N,), rotations (N + 1, 3, 3), "
                         "velocities (N + 1, 6)")
    frames_c(address, state[:nq].ctypes, state[nq:2 * nq].ctypes, rotations.ctypes, velocities.ctypes)


@kernel
def to_paper_into(address, state, near, use_near, rotations, velocities, q, qdot):
    """`Plant.to_paper`: the compiled step's kinematics (`frames_into`), then `_paper_coordinates`."""
    frames_into(address, state, rotations, velocities)
    _paper_coordinates(state, rotations, velocities, near, use_near, q, qdot)


@kernel
def in_loaded_charts(state, loaded_charts) -> bool:
    """True if `state` needs no chart change and is in the charts the model has loaded (else: `Plant.rechart`)."""
    drones = loaded_charts.shape[0] - 1
    nq = 6 + 4 * drones
    for slot in range(drones + 1):
        first = 3 if slot == 0 else 6 + drones + 3 * (slot - 1)   # joint_charts.slot_angle
        if state[2 * nq + slot] != loaded_charts[slot] or abs(math.cos(state[first + 1])) < SWITCH_BELOW:
            return False
    return True


@kernel
def input_wrenches_into(u1, tau, input_map, out) -> int:
    """Drone wrenches in the joint frames (N, 6) from thrusts and torques (input_map: per drone, N x 4 x 6): 0, or 1
    for a non-finite, 2 a negative thrust."""
    for i in range(u1.shape[0]):
        if not (math.isfinite(u1[i]) and math.isfinite(tau[i, 0]) and math.isfinite(tau[i, 1])
                and math.isfinite(tau[i, 2])):
            return 1
        if u1[i] < 0.0:
            return 2
    for i in range(u1.shape[0]):
        for j in range(6):
            out[i, j] = u1[i] * input_map[i, 0, j] + tau[i, 0] * input_map[i, 1, j] \
                + tau[i, 1] * input_map[i, 2, j] + tau[i, 2] * input_map[i, 3, j]
    return 0


@kernel
def add_wind_wrenches(joint_rotations, wind, wind_map, wrenches):
    """Add to the drone wrenches (N, 6) the drag's share of a wind (3,) in the world: wind_map[i] @ (R_J^T wind) per
    drone i, R_J its joint frame's rotation (joint_rotations[i], from `frames_into` or `to_paper_into`)."""
    for i in range(wrenches.shape[0]):
        local = np.empty(3)
        for k in range(3):
            local[k] = joint_rotations[i, 0, k] * wind[0] + joint_rotations[i, 1, k] * wind[1] \
                + joint_rotations[i, 2, k] * wind[2]
        for j in range(6):
            wrenches[i, j] += wind_map[i, j, 0] * local[0] + wind_map[i, j, 1] * local[1] \
                + wind_map[i, j, 2] * local[2]


@kernel
def contact_wrench_into(address, out):
    """`Plant.contact_wrench` into out (6,), for a compiled loop."""
    if not _plain(out, 6):
        raise ValueError("contact_wrench_into needs a C-contiguous out (6,)")
    contact_wrench_c(address, out.ctypes)

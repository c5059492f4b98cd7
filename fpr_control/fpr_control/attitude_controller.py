"""Sliding-mode attitude controller of one or several quadrotors, eqs. (34)-(37) with the sat() of eq. (41).

sigma = (eta_dot - eta_dot^d) + lambda (eta - eta^d)                       (36)
nu_2  = eta_ddot^d - lambda (eta_dot - eta_dot^d) - Ks sat(sigma / eps)  (37), (41)
tau   = the torque giving eta_ddot = nu_2 by eq. (21)                       (34)
u1    = z_i . t_i^d with the drone's measured attitude                      (30)
Arrays may hold one drone (shape (3,)) or several (shape (n, 3)); one compiled call serves all.
"""
from __future__ import annotations

import math

import numpy as np

from .compiled import as_rows, kernel
from .drone_attitude import attitude_torque_into
from .parameters import RobotParameters
from .thrust_mapping import thrust_input_of


@kernel
def wrapped_angle(angle: float) -> float:
    """An angle difference wrapped into [-pi, pi), so a yaw error across +-pi is small, not 2 pi."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


@kernel
def sliding_mode_acceleration_into(error, error_rate, eta_ddot_desired, smc_lambda, smc_ks, smc_eps, out):
    """nu_2 of eq. (37) with sign() replaced by the boundary-layer sat() of eq. (41), one drone into out (3,)."""
    for k in range(3):
        sigma = error_rate[k] + smc_lambda * error[k]
        out[k] = eta_ddot_desired[k] - smc_lambda * error_rate[k] - smc_ks * min(max(sigma / smc_eps, -1.0), 1.0)


@kernel
def attitude_control_into(eta, eta_dot, thrust_world, eta_desired, eta_dot_desired, eta_ddot_desired, inertia,
                          smc_lambda, smc_ks, smc_eps, max_thrust, thrust, torque) -> bool:
    """(u1, tau) of drones i = 0..n-1 (rows of the (n, 3) inputs) into thrust (n,) and torque (n, 3).

    Returns False, writing nothing, if the arrays' shapes do not agree.
    """
    n = eta.shape[0]
    for array in (eta, eta_dot, thrust_world, eta_desired, eta_dot_desired, eta_ddot_desired, torque):
        if array.shape[0] != n or array.shape[1] != 3:
            return False
    if thrust.shape[0] != n:
        return False
    error, error_rate, nu2 = np.empty(3), np.empty(3), np.empty(3)
    for i in range(n):
        for k in range(3):
            error[k] = wrapped_angle(eta[i, k] - eta_desired[i, k])
            error_rate[k] = eta_dot[i, k] - eta_dot_desired[i, k]
        sliding_mode_acceleration_into(error, error_rate, eta_ddot_desired[i], smc_lambda, smc_ks, smc_eps, nu2)
        attitude_torque_into(eta[i], eta_dot[i], nu2, inertia, torque[i])
        thrust[i] = min(max(thrust_input_of(thrust_world[i], eta[i]), 0.0), max_thrust)
    return True


def sliding_mode_acceleration(error: np.ndarray, error_rate: np.ndarray, eta_ddot_desired: np.ndarray,
                              smc_lambda: float, smc_ks: float, smc_eps: float) -> np.ndarray:
    """nu_2 of eq. (37) with the sat() of eq. (41), for arrays (..., 3)."""
    error, error_rate, eta_ddot_desired = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (error, error_rate, eta_ddot_desired)))
    (error_rows, shape), (rate_rows, _), (desired_rows, _) = (as_rows(a) for a in
                                                               (error, error_rate, eta_ddot_desired))
    out = np.empty(error_rows.shape)
    for i in range(len(out)):
        sliding_mode_acceleration_into(error_rows[i], rate_rows[i], desired_rows[i], float(smc_lambda),
                                       float(smc_ks), float(smc_eps), out[i])
    return out.reshape(shape + (3,))


class AttitudeController:
    """Eqs. (30), (34)-(37), (41) for one drone or several at once. Stateless: `reset()` is there for symmetry."""

    def __init__(self, params: RobotParameters) -> None:
        self.params = params
        self.inertia = np.ascontiguousarray(params.drone_inertia_matrix, dtype=float)
        self._gains = (float(params.smc_lambda), float(params.smc_ks), float(params.smc_eps), float(params.max_thrust))

    def reset(self) -> None:
        """Nothing to forget: the law uses the current measurement and setpoint only."""

    def update(self, eta: np.ndarray, eta_dot: np.ndarray, thrust_world: np.ndarray, eta_desired: np.ndarray,
               eta_dot_desired: np.ndarray, eta_ddot_desired: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u1, tau) from the measured attitude and the setpoint: u1 shape (drones,) and tau (drones, 3)."""
        arrays = [np.asarray(a, dtype=float) for a in (eta, eta_dot, thrust_world, eta_desired, eta_dot_desired,
                                                       eta_ddot_desired)]
        one_drone = arrays[0].ndim == 1
        if one_drone:
            arrays = [a.reshape(1, -1) if a.ndim == 1 else a for a in arrays]
        count = len(arrays[0]) if arrays[0].ndim == 2 else 0
        thrust, torque = np.empty(count), np.empty((count, 3))
        if any(a.ndim != 2 for a in arrays) or not attitude_control_into(*arrays, self.inertia, *self._gains,
                                                                        thrust, torque):
            raise ValueError("attitude controller inputs must all have shape (3,) or all (n, 3), got "
                             f"{[a.shape for a in arrays]}")
        return (thrust[0], torque[0]) if one_drone else (thrust, torque)

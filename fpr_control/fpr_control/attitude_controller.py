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

from .compiled import kernel, map_rows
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
def attitude_control_into(eta, eta_dot, setpoints, inertia, gains, thrust, torque) -> bool:
    """(u1, tau) of drones i = 0..n-1 into thrust (n,) and torque (n, 3).

    eta, eta_dot: (n, 3) measured; setpoints: (4, n, 3), the stack t^d, eta^d, eta_dot^d, eta_ddot^d;
    gains: (lambda, Ks, eps, max_thrust). Returns False, writing nothing, if the shapes disagree.
    """
    n = eta.shape[0]
    if (eta.shape[1] != 3 or eta_dot.shape[0] != n or eta_dot.shape[1] != 3 or setpoints.shape[0] != 4
            or setpoints.shape[1] != n or setpoints.shape[2] != 3 or thrust.shape[0] != n or torque.shape[0] != n
            or torque.shape[1] != 3):
        return False
    smc_lambda, smc_ks, smc_eps, max_thrust = gains[0], gains[1], gains[2], gains[3]
    error, error_rate, nu2 = np.empty(3), np.empty(3), np.empty(3)
    for i in range(n):
        for k in range(3):
            error[k] = wrapped_angle(eta[i, k] - setpoints[1, i, k])
            error_rate[k] = eta_dot[i, k] - setpoints[2, i, k]
        sliding_mode_acceleration_into(error, error_rate, setpoints[3, i], smc_lambda, smc_ks, smc_eps, nu2)
        attitude_torque_into(eta[i], eta_dot[i], nu2, inertia, torque[i])
        thrust[i] = min(max(thrust_input_of(setpoints[0, i], eta[i]), 0.0), max_thrust)
    return True


@kernel
def _sliding_mode_rows(error, error_rate, eta_ddot_desired, smc_lambda, smc_ks, smc_eps, out):
    for i in range(error.shape[0]):
        sliding_mode_acceleration_into(error[i], error_rate[i], eta_ddot_desired[i], smc_lambda, smc_ks, smc_eps,
                                       out[i])


def sliding_mode_acceleration(error: np.ndarray, error_rate: np.ndarray, eta_ddot_desired: np.ndarray,
                              smc_lambda: float, smc_ks: float, smc_eps: float) -> np.ndarray:
    """nu_2 of eq. (37) with the sat() of eq. (41), for arrays (..., 3)."""
    return map_rows(_sliding_mode_rows, (3,), error, error_rate, eta_ddot_desired,
                    constants=(float(smc_lambda), float(smc_ks), float(smc_eps)))


class AttitudeController:
    """Eqs. (30), (34)-(37), (41) for one drone or several at once. Stateless: `reset()` is there for symmetry."""

    def __init__(self, params: RobotParameters) -> None:
        self.params = params
        self.inertia = np.ascontiguousarray(params.drone_inertia_matrix, dtype=float)
        self.gains = np.array([params.smc_lambda, params.smc_ks, params.smc_eps, params.max_thrust], dtype=float)

    def reset(self) -> None:
        """Nothing to forget: the law uses the current measurement and setpoint only."""

    def update(self, eta: np.ndarray, eta_dot: np.ndarray, thrust_world: np.ndarray, eta_desired: np.ndarray,
               eta_dot_desired: np.ndarray, eta_ddot_desired: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u1, tau) from the measured attitude and the setpoint: u1 shape (drones,) and tau (drones, 3).

        All arrays have shape (3,) for one drone or (n, 3) for n drones.
        """
        shapes = [np.shape(a) for a in (eta, eta_dot, thrust_world, eta_desired, eta_dot_desired, eta_ddot_desired)]
        if len(set(shapes)) != 1 or shapes[0][-1:] != (3,) or len(shapes[0]) > 2:
            raise ValueError(f"attitude controller inputs must all have shape (3,) or all (n, 3), got {shapes}")
        setpoints = np.asarray([thrust_world, eta_desired, eta_dot_desired, eta_ddot_desired],
                               dtype=float).reshape(4, -1, 3)
        thrust, torque = self.update_stacked(np.asarray(eta, dtype=float).reshape(-1, 3),
                                             np.asarray(eta_dot, dtype=float).reshape(-1, 3), setpoints)
        return (thrust[0], torque[0]) if len(shapes[0]) == 1 else (thrust, torque)

    def update_stacked(self, eta: np.ndarray, eta_dot: np.ndarray,
                       setpoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`update` for n drones from float arrays: eta, eta_dot (n, 3) and setpoints (4, n, 3), the stack of
        t^d, eta^d, eta_dot^d, eta_ddot^d (the passive controller's `AttitudeSetpoints.buffer`)."""
        count = len(eta)
        thrust, torque = np.empty(count), np.empty((count, 3))
        if not attitude_control_into(eta, eta_dot, setpoints, self.inertia, self.gains, thrust, torque):
            raise ValueError(f"expected eta, eta_dot of shape (n, 3) and setpoints (4, n, 3), got {np.shape(eta)}, "
                             f"{np.shape(eta_dot)} and {np.shape(setpoints)}")
        return thrust, torque

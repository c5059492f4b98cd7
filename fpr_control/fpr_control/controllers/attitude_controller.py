"""Sliding-mode attitude controller of one or several quadrotors, eqs. (34)-(37) with the sat() of eq. (41).

sigma = (eta_dot - eta_dot^d) + lambda (eta - eta^d)                       (36)
nu_2  = eta_ddot^d - lambda (eta_dot - eta_dot^d) - Ks sat(sigma / eps)  (37), (41)
tau   = the torque giving eta_ddot = nu_2 by eq. (21)                       (34)
u1    = z_i . t_i^d with the drone's measured attitude                      (30)
Arrays may hold one drone (shape (3,)) or several (shape (n, 3)); one compiled call serves all.

Beyond the paper (`control.attitude_observer_gain`, 0 gives the paper's law): eq. (21) is exact
only for a drone whose spherical joint is at its centre of mass. An offset joint, or an inertia
error, adds an angular acceleration that the switching term Ks sat(sigma / eps) (at most Ks =
10 rad/s^2, a P gain Ks / eps inside the boundary layer) cannot hold: a 1 cm offset under a
~20 N leg force is ~0.2 N m, ~15 rad/s^2 on the paper's drone. A disturbance observer
(`attitude_observer_into`) estimates that acceleration d_a from the measured angle rates and the
acceleration commanded in the last step, and the torque of eq. (34) is computed for nu_2 - d_a.
Sizing (`fpr-robustness` measured the choice): the observer's noise is its gain times the rate
noise (80 x 1e-2 / sqrt(3) ~ 0.5 rad/s^2, ~7e-3 N m on the paper's drone), its time constant
1/gain = 12.5 ms is well inside the sliding surface's 1/lambda = 67 ms; at gain 40 a 2 cm offset
doubled the drone-angle error on the short mission. The boundary layer is left as the paper's:
no switching gain is raised, so no chattering is added (torque RMS +25 % at nominal, all noise).

With a believed drone latency or rotor lag (`delay_compensation`), the law runs on the angles
predicted over the delay from the angle accelerations commanded since, through the believed lag,
and the observer compares the measured rates with the one that moved them.
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from fpr_control.common.compiled import kernel, plain
from fpr_control.controllers.delay_compensation import (delivered_history, lag_decay, predict_over_delay_into,
                                                         remember_delivered_into)
from fpr_control.controllers.disturbance_observer import observe_disturbance_into
from fpr_control.maths.drone_attitude import attitude_torque_into
from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.thrust_mapping import thrust_input_of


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
def attitude_observer_into(eta_dot, observer, gain, limit, dt, started):
    """The estimate d_a of the angle accelerations eq. (21) misses, eta_ddot = nu_2 + d_a, of one drone (3, 3).

    observer = (v, d_a, c): the angle rates measured last and d_a (`disturbance_observer`), and c,
    the angle acceleration commanded since (nu_2 - d_a, what the torque was computed for); dt: the
    time since that measurement.
    """
    observe_disturbance_into(eta_dot, observer[0], observer[1], observer[2], gain, limit, dt, started)


# The attitude controllers as `attitude_control_into` reads them: the drones' inertia (3, 3), the parameters
# (`RobotParameters.record`), each drone's `attitude_observer_into` state (n, 3, 3) and the angle accelerations its
# rotors were believed to deliver (n, k + 2, 3, `delay_compensation`).
AttitudeKernel = namedtuple("AttitudeKernel", "inertia parameters observer delivered")


@kernel
def attitude_control_into(eta, eta_dot, setpoints, controller, dt, started, thrust, torque) -> bool:
    """(u1, tau) of drones i = 0..n-1 into thrust (n,) and torque (n, 3).

    eta, eta_dot: (n, 3) measured; setpoints: (4, n, 3), the stack t^d, eta^d, eta_dot^d, eta_ddot^d;
    controller: an `AttitudeKernel`; dt: the time since the last measurement (<= 0 holds the
    observers); started: whether its observers hold a previous step. Returns False, writing nothing,
    if the shapes disagree.
    """
    inertia, observer, delivered, p = controller.inertia, controller.observer, controller.delivered, \
        controller.parameters[0]
    n = eta.shape[0]
    if (eta.shape[1] != 3 or eta_dot.shape[0] != n or eta_dot.shape[1] != 3 or setpoints.shape[0] != 4
            or setpoints.shape[1] != n or setpoints.shape[2] != 3 or thrust.shape[0] != n or torque.shape[0] != n
            or torque.shape[1] != 3 or observer.shape[0] != n or observer.shape[1] != 3 or observer.shape[2] != 3):
        return False
    smc_lambda, smc_ks, smc_eps, max_thrust = p.smc_lambda, p.smc_ks, p.smc_eps, p.max_thrust
    error, error_rate, nu2 = np.empty(3), np.empty(3), np.empty(3)
    delay = delivered.shape[1] - 2
    compensating = delay > 0 or p.believed_rotor_time_constant > 0.0
    period = 1.0 / p.control_rate_hz
    decay = lag_decay(p.believed_rotor_time_constant, period)
    angles, rates = np.empty(3), np.empty(3)
    for i in range(n):
        if compensating:   # the observer learns from the acceleration that moved the measured rates
            observer[i, 2] = delivered[i, delay]
        attitude_observer_into(eta_dot[i], observer[i], p.attitude_observer_gain, p.attitude_observer_limit, dt,
                               started)
        predict_over_delay_into(delivered[i], observer[i, 1], period, eta[i], eta_dot[i], angles, rates)
        for k in range(3):
            error[k] = wrapped_angle(angles[k] - setpoints[1, i, k])
            error_rate[k] = rates[k] - setpoints[2, i, k]
        sliding_mode_acceleration_into(error, error_rate, setpoints[3, i], smc_lambda, smc_ks, smc_eps, nu2)
        nu2 -= observer[i, 1]
        observer[i, 2] = nu2
        if compensating:
            remember_delivered_into(delivered[i], nu2, decay, started)
        attitude_torque_into(angles, rates, nu2, inertia, torque[i])
        thrust[i] = min(max(thrust_input_of(setpoints[0, i], angles), 0.0), max_thrust)
    return True


@kernel
def _attitude_update(eta, eta_dot, setpoints, controller, dt, started, thrust, torque) -> bool:
    """`attitude_control_into` on the plain form (`compiled.plain`) of an AttitudeKernel: the entry of
    `AttitudeController.update_stacked`, the per-step call of the node."""
    return attitude_control_into(eta, eta_dot, setpoints, AttitudeKernel(*controller), dt, started, thrust, torque)


class AttitudeController:
    """Eqs. (30), (34)-(37), (41) and the attitude observer for `drones` drones; `reset()` forgets the observer."""

    def __init__(self, params: RobotParameters, drones: int | None = None) -> None:
        drones = params.drone_count if drones is None else drones   # one node runs one drone: drones=1
        self.params = params
        self.inertia = np.ascontiguousarray(params.drone_inertia_matrix, dtype=float)
        self.parameters = params.record()
        self.observer = np.zeros((drones, 3, 3))
        self.delivered = np.stack([delivered_history(params.believed_drone_latency, params.dt, 3)] * drones)
        self.started = False
        # Its arrays change in place: a compiled loop holding the record sees them
        self._record = AttitudeKernel(self.inertia, self.parameters, self.observer, self.delivered)
        self._plain_record = plain(self._record)

    def kernel_record(self) -> AttitudeKernel:
        """The controllers as `attitude_control_into` reads them."""
        return self._record

    @property
    def disturbance(self) -> np.ndarray:
        """Each drone's estimate d_a (drones, 3) of the angle accelerations eq. (21) misses (rad/s^2), a copy."""
        return self.observer[:, 1].copy()

    @property
    def disturbance_clamped(self) -> np.ndarray:
        """Per drone: some component of d_a at its bound (`control.attitude_observer_limit`)."""
        return np.array([self.drone_disturbance_clamped(drone) for drone in range(len(self.observer))])

    def drone_disturbance_clamped(self, drone: int = 0) -> bool:
        """`disturbance_clamped[drone]`, without arrays (the node asks it every step)."""
        limit = self.params.attitude_observer_limit
        return any(abs(value) >= limit for value in self.observer[drone, 1].tolist())

    def retune(self, params: RobotParameters) -> list[str]:
        """Take new gains (`TUNABLE_KEYS`) from the next step on; returns the keys that changed.

        ValueError, changing nothing, if any other key differs. The observer's state is kept."""
        changed = self.params.tunable_differences(params, "the attitude controller")
        self.params = params
        self.parameters[:] = params.record()   # in place: a compiled loop holding the record sees it
        return changed

    def reset(self) -> None:
        """Forget the observer and the commands' history: they restart from the next measurement."""
        self.observer[:] = 0.0
        self.delivered[:] = 0.0
        self.started = False

    def update(self, eta: np.ndarray, eta_dot: np.ndarray, thrust_world: np.ndarray, eta_desired: np.ndarray,
               eta_dot_desired: np.ndarray, eta_ddot_desired: np.ndarray,
               dt: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(u1, tau) from the measured attitude and the setpoint: u1 shape (drones,) and tau (drones, 3).

        All arrays have shape (3,) for one drone or (n, 3) for n drones; dt as in `update_stacked`.
        """
        shapes = [np.shape(a) for a in (eta, eta_dot, thrust_world, eta_desired, eta_dot_desired, eta_ddot_desired)]
        if len(set(shapes)) != 1 or shapes[0][-1:] != (3,) or len(shapes[0]) > 2:
            raise ValueError(f"attitude controller inputs must all have shape (3,) or all (n, 3), got {shapes}")
        setpoints = np.asarray([thrust_world, eta_desired, eta_dot_desired, eta_ddot_desired],
                               dtype=float).reshape(4, -1, 3)
        thrust, torque = self.update_stacked(np.asarray(eta, dtype=float).reshape(-1, 3),
                                             np.asarray(eta_dot, dtype=float).reshape(-1, 3), setpoints, dt)
        return (thrust[0], torque[0]) if len(shapes[0]) == 1 else (thrust, torque)

    def update_stacked(self, eta: np.ndarray, eta_dot: np.ndarray, setpoints: np.ndarray,
                       dt: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """`update` for n drones from float arrays: eta, eta_dot (n, 3) and setpoints (4, n, 3), the stack of
        t^d, eta^d, eta_dot^d, eta_ddot^d (the passive controller's `AttitudeSetpoints.buffer`).

        dt: the time since the last measurement (`MeasurementClock.elapsed`; default the control period;
        0 holds the observers)."""
        count = len(eta)
        dt = self.params.dt if dt is None else float(dt)
        if not math.isfinite(dt):
            raise ValueError(f"the interval since the last measurement must be finite, got {dt!r}")
        thrust, torque = np.empty(count), np.empty((count, 3))
        if not _attitude_update(eta, eta_dot, setpoints, self._plain_record, dt, self.started, thrust, torque):
            raise ValueError(f"expected eta, eta_dot of shape ({len(self.observer)}, 3) and setpoints "
                             f"(4, {len(self.observer)}, 3), got {np.shape(eta)}, {np.shape(eta_dot)} and "
                             f"{np.shape(setpoints)}")
        self.started = True
        return thrust, torque

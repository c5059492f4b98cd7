"""The wind the drones fly in: a steady wind plus Dryden turbulence (MIL-F-8785C), seeded, one value per step.

The air's velocity at step k, in the world frame, is w[k] = W + M y[k], W = wind.velocity and y the
turbulence along the steady wind (u), across it (v, horizontal) and up (w), M their axes in the
world: u along W's horizontal part (the world's x if it has none), w up, v = w x u. Each component
is white noise through its Dryden filter of MIL-F-8785C, with V = |W| (Taylor's frozen turbulence:
a near-hovering robot meets the field as the steady wind carries it past) and T = L / V:

    H_u(s) = sigma_u sqrt(2 T_u / pi) / (1 + T_u s)
    H_v(s) = sigma_v sqrt(T_v / pi) (1 + sqrt(3) T_v s) / (1 + T_v s)^2, likewise H_w

whose outputs have variance sigma^2 and autocorrelations sigma_u^2 exp(-tau / T_u) and
sigma_v^2 (1 - tau / (2 T_v)) exp(-tau / T_v). Each filter is realised in state space, scaled to its
stationary variance sigma^2, and discretised exactly for white noise (Van Loan: x[k+1] = Phi x[k] +
noise of the covariance the continuous filter accumulates over a step), starting from its stationary
distribution, so the sampled turbulence has exactly the model's statistics at any step.
The wind acts through the drag of eq. (42) (`Plant.step(wind=...)`): no drag, no wind.
"""
from __future__ import annotations

import math

import numpy as np
import scipy.linalg

from fpr_control.common.compiled import kernel
from fpr_control.common.parameters import ParameterError, RobotParameters

from fpr_sim.plant.step_draws import WIND_STREAM, StepDraws, purpose_generator

__all__ = ["Wind", "dryden_filter", "turbulence_axes"]


def dryden_filter(sigma: float, length: float, airspeed: float, order: int) -> tuple[np.ndarray, ...]:
    """One Dryden component as (A, B, C) in state space, C scaled so the stationary output variance is sigma^2:
    order 1 the longitudinal form H_u, order 2 the lateral and vertical form H_v, H_w (module docstring)."""
    time_scale = length / airspeed
    if order == 1:
        a, b, c = np.array([[-1.0 / time_scale]]), np.array([[1.0]]), np.array([[1.0]])
    else:   # (1 + sqrt(3) T s) / (T s + 1)^2 in controllable form
        a = np.array([[0.0, 1.0], [-1.0 / time_scale ** 2, -2.0 / time_scale]])
        b = np.array([[0.0], [1.0]])
        c = np.array([[1.0, math.sqrt(3.0) * time_scale]])
    stationary = scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)
    return a, b, c * (sigma / math.sqrt((c @ stationary @ c.T)[0, 0]))


def _discretised(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Phi, Q, P): the exact step of x' = A x + B n (n unit white noise) over dt, x[k+1] = Phi x[k] + e,
    e ~ N(0, Q) (Van Loan's matrix exponential), and the stationary covariance P."""
    n = len(a)
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n], block[:n, n:], block[n:, n:] = -a, b @ b.T, a.T
    exponential = scipy.linalg.expm(block * dt)
    phi = exponential[n:, n:].T
    covariance = phi @ exponential[:n, n:]
    return phi, (covariance + covariance.T) / 2.0, scipy.linalg.solve_continuous_lyapunov(a, -b @ b.T)


def turbulence_axes(mean: np.ndarray) -> np.ndarray:
    """(3, 3) whose columns are the turbulence's u, v, w axes in the world for the steady wind `mean`."""
    horizontal = np.array([mean[0], mean[1], 0.0])
    norm = np.linalg.norm(horizontal)
    u = horizontal / norm if norm > 0.0 else np.array([1.0, 0.0, 0.0])
    up = np.array([0.0, 0.0, 1.0])
    return np.column_stack([u, np.cross(up, u), up])


class Wind:
    """The air's velocity over the run (module docstring): `velocity(step)` (3,), `draws.rows` for a loop."""

    def __init__(self, params: RobotParameters, seed: int | None = 0) -> None:
        self.mean = np.array(params.wind_velocity)
        sigma = np.array(params.turbulence_intensity)
        airspeed = float(np.linalg.norm(self.mean))
        self.active = bool(np.any(self.mean) or np.any(sigma))
        if np.any(sigma) and airspeed == 0.0:
            raise ParameterError("wind.turbulence_intensity needs a steady wind (wind.velocity): the Dryden "
                                 "turbulence is frozen in the air the steady wind carries past the robot")
        if not np.any(sigma):
            self.draws = StepDraws(lambda count: np.tile(self.mean, (count, 1)))
            return
        filters = [dryden_filter(s, length, airspeed, order)
                   for s, length, order in zip(sigma, params.turbulence_length, (1, 2, 2))]
        steps = [_discretised(a, b, params.dt) for a, b, _ in filters]
        self.transition = scipy.linalg.block_diag(*(phi for phi, _, _ in steps))
        self.noise_gain = scipy.linalg.block_diag(*(np.linalg.cholesky(q) for _, q, _ in steps))
        self.output = turbulence_axes(self.mean) @ scipy.linalg.block_diag(*(c for _, _, c in filters))
        generator = purpose_generator(seed, WIND_STREAM)
        start = scipy.linalg.block_diag(*(np.linalg.cholesky(p) for _, _, p in steps))
        self._state = start @ generator.standard_normal(len(self.transition))   # stationary from the start

        def block(count: int) -> np.ndarray:
            rows = np.empty((count, 3))
            _filter_rows(self.transition, self.noise_gain, self.output, self.mean, self._state,
                         generator.standard_normal((count, len(self.transition))), rows)
            return rows

        self.draws = StepDraws(block)

    def velocity(self, step: int) -> np.ndarray:
        """The air's velocity in the world at step `step` (m/s), a fresh (3,)."""
        return self.draws.row(step).copy()


@kernel
def _filter_rows(transition, noise_gain, output, mean, state, normals, rows):
    """rows[k] = mean + output @ x[k], x[k + 1] = transition @ x[k] + noise_gain @ normals[k]; state: x, in place."""
    size = len(state)
    following = np.empty(size)
    for k in range(len(rows)):
        for i in range(3):
            rows[k, i] = mean[i] + np.dot(output[i], state)
        for i in range(size):
            following[i] = np.dot(transition[i], state) + np.dot(noise_gain[i], normals[k])
        state[:] = following

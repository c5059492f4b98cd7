"""Shared fixtures of fpr_control's tests."""
import numpy as np
import pytest

from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.rotations import angular_velocity_matrix, angular_velocity_matrix_rate


@pytest.fixture
def params() -> RobotParameters:
    return RobotParameters()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20180101)


def random_passive_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A non-singular q_p (legs in the nominal workspace) and a random q_p_dot."""
    q = np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-0.6, 0.6, 3), rng.uniform(-1.4, -0.2, 3)])
    return q, rng.normal(size=9)


def angle_accelerations(eta, eta_dot, tau, inertia) -> np.ndarray:
    """The oracle of the drones' attitude dynamics: eta_ddot (..., 3) under body torques tau, by Euler's equations
    I omega_dot + omega x I omega = tau with omega = T(eta) eta_dot (eq. 20) and omega_dot = T eta_ddot + T_dot
    eta_dot."""
    eta, eta_dot, tau = (np.asarray(a, dtype=float) for a in (eta, eta_dot, tau))
    transform = angular_velocity_matrix(eta)
    omega = (transform @ eta_dot[..., None])[..., 0]
    omega_dot = np.linalg.solve(inertia, (tau - np.cross(omega, omega @ inertia.T))[..., None])[..., 0]
    rate_term = (angular_velocity_matrix_rate(eta, eta_dot) @ eta_dot[..., None])[..., 0]
    return np.linalg.solve(transform, (omega_dot - rate_term)[..., None])[..., 0]

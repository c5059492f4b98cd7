"""Eq. (21) against Euler's equations with omega = T eta_dot differentiated numerically, and against their inverse."""
import numpy as np
from conftest import angle_accelerations

from fpr_control.maths.drone_attitude import attitude_torque_into
from fpr_control.maths.rotations import angular_velocity_matrix


def attitude_torque(eta, eta_dot, eta_ddot, inertia):
    out = np.empty(3)
    attitude_torque_into(np.asarray(eta, dtype=float), np.asarray(eta_dot, dtype=float),
                         np.asarray(eta_ddot, dtype=float), inertia, out)
    return out


def test_torque_matches_euler_equations_along_a_path(params, rng):
    inertia = params.drone_inertia_matrix
    coefficients = rng.normal(scale=0.5, size=(3, 3))  # eta(t) = a + b t + c t^2 per angle

    def eta(t):
        return coefficients[:, 0] + coefficients[:, 1] * t + coefficients[:, 2] * t ** 2

    def omega(t, h=1e-6):
        return angular_velocity_matrix(eta(t)) @ ((eta(t + h) - eta(t - h)) / (2 * h))

    h = 1e-5
    for t in np.linspace(-1, 1, 7):
        w = omega(t)
        w_dot = (omega(t + h) - omega(t - h)) / (2 * h)
        expected = inertia @ w_dot + np.cross(w, inertia @ w)
        torque = attitude_torque(eta(t), coefficients[:, 1] + 2 * coefficients[:, 2] * t, 2 * coefficients[:, 2],
                                 inertia)
        np.testing.assert_allclose(torque, expected, atol=1e-6)


def test_the_torque_gives_its_accelerations_back_through_eulers_equations(params, rng):
    inertia = params.drone_inertia_matrix
    eta, eta_dot, eta_ddot = rng.uniform(-1, 1, (3, 3)), rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    torque = np.array([attitude_torque(*row, inertia) for row in zip(eta, eta_dot, eta_ddot)])
    np.testing.assert_allclose(angle_accelerations(eta, eta_dot, torque, inertia), eta_ddot, atol=1e-10)

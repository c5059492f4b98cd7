"""Bryant-angle conventions: R = Rx Ry Rz, its inverse, and T(eta) of eq. (20) against finite differences of R."""
import numpy as np

from fpr_control.maths.rotations import (
    angle_rates,
    angular_velocity_matrix,
    angular_velocity_matrix_rate,
    bryant_angles,
    bryant_rotation,
)


def elemental(axis, angle):
    c, s = np.cos(angle), np.sin(angle)
    return {"x": np.array([[1, 0, 0], [0, c, -s], [0, s, c]]),
            "y": np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]),
            "z": np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])}[axis]


def test_rotation_is_the_product_rx_ry_rz(rng):
    for eta in rng.uniform(-3, 3, (20, 3)):
        expected = elemental("x", eta[0]) @ elemental("y", eta[1]) @ elemental("z", eta[2])
        np.testing.assert_allclose(bryant_rotation(eta), expected, atol=1e-15)


def test_angles_invert_rotation_and_broadcast(rng):
    eta = rng.uniform(-1.5, 1.5, (4, 3, 3))
    np.testing.assert_allclose(bryant_angles(bryant_rotation(eta)), eta, atol=1e-12)


def test_thrust_direction_matches_eq_27(rng):
    for phi, theta, psi in rng.uniform(-1, 1, (10, 3)):
        z_axis = bryant_rotation(np.array([phi, theta, psi]))[:, 2]
        np.testing.assert_allclose(z_axis, [np.sin(theta), -np.sin(phi) * np.cos(theta),
                                            np.cos(phi) * np.cos(theta)], atol=1e-15)


def test_t_of_eta_gives_body_angular_velocity(rng):
    h = 1e-6
    for _ in range(20):
        eta, eta_dot = rng.uniform(-1.2, 1.2, 3), rng.normal(size=3)
        rotation = bryant_rotation(eta)
        rotation_dot = (bryant_rotation(eta + h * eta_dot) - bryant_rotation(eta - h * eta_dot)) / (2 * h)
        skew = rotation.T @ rotation_dot  # [omega_body]x
        omega_numeric = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        np.testing.assert_allclose(angular_velocity_matrix(eta) @ eta_dot, omega_numeric, atol=1e-8)


def test_t_rate_is_the_time_derivative_of_t(rng):
    h = 1e-6
    for _ in range(20):
        eta, eta_dot = rng.uniform(-1.2, 1.2, 3), rng.normal(size=3)
        numeric = (angular_velocity_matrix(eta + h * eta_dot) - angular_velocity_matrix(eta - h * eta_dot)) / (2 * h)
        np.testing.assert_allclose(angular_velocity_matrix_rate(eta, eta_dot), numeric, atol=1e-8)


def test_angle_rates_invert_t_of_eta(rng):
    eta, omega = rng.uniform(-1.4, 1.4, (50, 3)), rng.normal(size=(50, 3))
    np.testing.assert_allclose(
        angle_rates(eta, omega),
        np.linalg.solve(angular_velocity_matrix(eta), omega[..., None])[..., 0],
        rtol=1e-12,
        atol=1e-12,
    )

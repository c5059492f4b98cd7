"""The sliding-mode attitude controller (fpr_control.controllers.attitude_controller): eqs. (30), (34)-(37) with the
sat() of (41)."""
import numpy as np
from conftest import angle_accelerations

from fpr_control.controllers.attitude_controller import AttitudeController, sliding_mode_acceleration_into


def sliding_mode(error, error_rate, eta_ddot_desired, smc_lambda, smc_ks, smc_eps):
    """The oracle of eqs. (36)-(37) and (41): nu_2 = eta_ddot^d - lambda e_dot - Ks sat((e_dot + lambda e) / eps)."""
    sigma = error_rate + smc_lambda * error
    return eta_ddot_desired - smc_lambda * error_rate - smc_ks * np.clip(sigma / smc_eps, -1.0, 1.0)


def sliding_mode_kernel(error, error_rate, eta_ddot_desired, smc_lambda, smc_ks, smc_eps):
    out = np.empty(3)
    sliding_mode_acceleration_into(np.asarray(error, dtype=float), np.asarray(error_rate, dtype=float),
                                   np.asarray(eta_ddot_desired, dtype=float), smc_lambda, smc_ks, smc_eps, out)
    return out


def test_sliding_mode_on_the_surface_feeds_forward_and_saturates_outside(rng):
    for _ in range(20):
        error, error_rate, desired = rng.normal(scale=0.2, size=(3, 3))
        np.testing.assert_allclose(sliding_mode_kernel(error, error_rate, desired, 15, 10, 1),
                                   sliding_mode(error, error_rate, desired, 15, 10, 1), rtol=1e-13, atol=1e-13)
    zero = np.zeros(3)
    desired = np.array([0.1, -0.2, 0.3])
    np.testing.assert_allclose(sliding_mode_kernel(zero, zero, desired, 15, 10, 1), desired)
    far = sliding_mode_kernel(np.array([1.0, -1.0, 0.0]), zero, zero, 15, 10, 1)
    np.testing.assert_allclose(far, [-10.0, 10.0, 0.0])  # |sigma| > eps: -Ks sign(sigma)
    inside = sliding_mode_kernel(np.array([0.01, 0, 0]), zero, zero, 15, 10, 1)
    np.testing.assert_allclose(inside, [-10 * 0.15, 0, 0])  # -Ks sigma / eps


def test_attitude_torque_produces_the_sliding_mode_acceleration(params, rng):
    noiseless = params.replace(noise_amplitude=0.0, rate_noise_amplitude=0.0, attitude_observer_gain=0.0)
    controller = AttitudeController(noiseless)
    eta, eta_dot = rng.uniform(-0.3, 0.3, (3, 3)), rng.normal(scale=0.2, size=(3, 3))
    setpoint = [rng.uniform(-0.3, 0.3, (3, 3)), rng.normal(size=(3, 3)), rng.normal(size=(3, 3))]
    thrust, torque = controller.update(eta, eta_dot, np.array([[0, 0, 20.0]] * 3), *setpoint)
    expected = sliding_mode(eta - setpoint[0], eta_dot - setpoint[1], setpoint[2], 15, 10, 1)
    np.testing.assert_allclose(angle_accelerations(eta, eta_dot, torque, params.drone_inertia_matrix), expected,
                               atol=1e-10)
    np.testing.assert_allclose(thrust, 20.0 * np.cos(eta[:, 0]) * np.cos(eta[:, 1]))


def test_the_clamp_flag_of_one_drone_is_a_component_at_the_observer_limit(params):
    controller = AttitudeController(params, drones=3)
    limit = params.attitude_observer_limit
    controller.observer[0, 1] = [0.5 * limit, -0.999 * limit, 0.0]
    controller.observer[1, 1] = [0.0, -limit, 0.0]
    controller.observer[2, 1] = [0.0, 0.0, 1.5 * limit]
    expected = np.any(np.abs(controller.observer[:, 1]) >= limit, axis=1)  # the oracle
    assert expected.tolist() == [False, True, True]
    assert [controller.drone_disturbance_clamped(i) for i in range(3)] == expected.tolist()
    assert controller.disturbance_clamped.tolist() == expected.tolist()

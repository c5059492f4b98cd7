"""The disturbance observers of the passive and attitude loops: closed-form convergence, bounds, retuning."""
import math

import numpy as np
import pytest
from conftest import angle_accelerations

from fpr_control.controllers.attitude_controller import AttitudeController, attitude_observer_into
from fpr_control.controllers.passive_controller import PassiveController, disturbance_observer_into
from fpr_control.maths.trajectory import Mission

HOLD = Mission(np.array([0.0] * 6 + [-0.7854] * 3), np.zeros((0, 9)), np.zeros(0))   # hold the start


def _observe(kernel, rows, size, gain, limit, intervals, true_disturbance, predicted):
    """Feed an observer kernel the rates of a body whose acceleration is `predicted` + the true disturbance,
    measured after each of `intervals` (s; the first measurement at t = 0)."""
    state = np.zeros((rows, size))
    velocity = np.zeros(size)
    estimates = []
    for k, dt in enumerate(intervals):
        velocity = velocity + dt * (predicted + true_disturbance) if k else velocity
        kernel(velocity, state, gain, limit, dt, k > 0)
        estimates.append(state[1].copy())
        state[2] = predicted          # what the model expects over the next interval
        if rows == 4:
            state[3] = 0.0            # a constant prediction: no slope
    return np.array(estimates)


@pytest.mark.parametrize("kernel, rows, size", [(disturbance_observer_into, 4, 9), (attitude_observer_into, 3, 3)])
def test_an_observer_follows_a_constant_disturbance_as_a_first_order_lag_at_any_spacing(kernel, rows, size):
    """d_hat(t) = d (1 - exp(-gain t)) at every measurement, whatever the intervals between them: the lag's
    exact solution (uneven intervals of 0.2 to 30 ms, as a loaded computer delivers them)."""
    gain = 10.0
    true = np.linspace(-2.0, 2.0, size)
    for intervals in (np.full(600, 1e-3), np.random.default_rng(4).uniform(2e-4, 3e-2, 200)):
        intervals[0] = 0.0
        estimates = _observe(kernel, rows, size, gain, 50.0, intervals, true, predicted=np.full(size, 0.3))
        times = np.cumsum(intervals)[:, None]
        np.testing.assert_allclose(estimates, true * (1.0 - np.exp(-gain * times)), atol=1e-12)


@pytest.mark.parametrize("kernel, rows, size", [(disturbance_observer_into, 4, 9), (attitude_observer_into, 3, 3)])
def test_a_repeated_measurement_changes_no_estimate_and_the_next_interval_starts_from_it(kernel, rows, size):
    """dt = 0 (a repeated or stale stamp, or a gap too long to learn from): the estimate is held; the history
    restarts at that measurement, so the next interval learns from it alone."""
    gain, true = 40.0, np.full(size, 1.5)
    state = np.zeros((rows, size))
    kernel(np.zeros(size), state, gain, 50.0, 1e-3, False)
    kernel(1e-3 * true, state, gain, 50.0, 1e-3, True)
    learnt = state[1].copy()
    kernel(1e-3 * true + 0.4, state, gain, 50.0, 0.0, True)   # same time, another (noisy) sample: held
    np.testing.assert_array_equal(state[1], learnt)
    kernel(1e-3 * true + 0.4 + 1e-3 * true, state, gain, 50.0, 1e-3, True)   # from the re-based sample on
    np.testing.assert_allclose(state[1], learnt + (1.0 - math.exp(-gain * 1e-3)) * (true - learnt), atol=1e-12)


@pytest.mark.parametrize("kernel, rows, size", [(disturbance_observer_into, 4, 9), (attitude_observer_into, 3, 3)])
def test_an_estimate_beyond_its_bound_is_clamped_and_unwinds_at_once(kernel, rows, size):
    gain, dt, limit = 50.0, 1e-3, 1.0
    true = np.full(size, 5.0)
    estimates = _observe(kernel, rows, size, gain, limit, np.full(400, dt), true, predicted=np.zeros(size))
    assert np.all(np.abs(estimates) <= limit) and np.allclose(estimates[-1], limit)
    # The disturbance vanishes: no windup, the estimate leaves its bound within the step.
    state = np.zeros((rows, size))
    velocity = np.zeros(size)
    for k in range(400):
        kernel(velocity, state, gain, limit, dt, k > 0)
        state[2] = 0.0
        if rows == 4:
            state[3] = 0.0
        velocity = velocity + dt * (true if k < 200 else 0.0)
        if k == 201:
            assert np.all(state[1] < limit)
    # ...and decays from it as from any other value: exp(-gain dt)^198 ~ 5e-5 of the bound after 198 steps.
    assert np.all(np.abs(state[1]) < 1e-4 * limit)


def test_the_passive_prediction_is_exact_for_a_linearly_changing_acceleration_at_uneven_intervals():
    """a(t) = a0 + j t and no disturbance: the prediction a + s dt / 2 (s the slope over the interval before, as
    passive_step keeps it) is the interval's mean acceleration, so nothing is learnt; a prediction taken at the
    interval's start (Euler) would show a phantom d of j dt / 2."""
    a0, jerk = np.linspace(-1.0, 1.0, 9), np.linspace(2.0, -3.0, 9)
    intervals = np.random.default_rng(5).uniform(5e-4, 2e-2, 100)
    state, time, velocity = np.zeros((4, 9)), 0.0, np.zeros(9)
    for k, dt in enumerate(intervals):
        if k:   # the rates integrate a exactly: v(t) = a0 t + j t^2 / 2
            time += dt
            velocity = a0 * time + 0.5 * jerk * time ** 2
        disturbance_observer_into(velocity, state, 30.0, 50.0, dt, k > 0)
        previous, state[2] = state[2].copy(), a0 + jerk * time
        state[3] = (state[2] - previous) / dt if k else jerk   # a history before t = 0 with the same jerk
        if k:
            np.testing.assert_allclose(state[1], 0.0, atol=1e-9)


def test_observers_off_give_the_papers_controller_whatever_their_state():
    estimates = _observe(disturbance_observer_into, 4, 9, 0.0, 1.0, np.full(10, 1e-3), np.ones(9), np.zeros(9))
    assert not estimates.any()


def test_the_attitude_observer_cancels_a_constant_disturbance_torque(params):
    """A drone at rest under a constant torque tau_d: the estimate -> I^-1 tau_d, the angle error -> 0."""
    disturbance = np.array([0.2, -0.1, 0.05])
    inertia = params.drone_inertia_matrix
    errors = {}
    for gain in (params.attitude_observer_gain, 0.0):
        controller = AttitudeController(params.replace(attitude_observer_gain=gain), drones=1)
        eta, eta_dot, dt = np.zeros(3), np.zeros(3), params.dt
        zero = np.zeros(3)
        for _ in range(1000):
            _, torque = controller.update(eta, eta_dot, np.array([0, 0, 20.0]), zero, zero, zero)
            eta_ddot = angle_accelerations(eta, eta_dot, torque + disturbance, inertia)
            eta, eta_dot = eta + dt * eta_dot + 0.5 * dt * dt * eta_ddot, eta_dot + dt * eta_ddot
        errors[gain] = np.abs(eta).max()
        if gain:
            np.testing.assert_allclose(controller.disturbance[0], np.linalg.solve(inertia, disturbance), rtol=2e-2)
    assert errors[params.attitude_observer_gain] < 1e-3 * errors[0.0] and errors[0.0] > 0.05


def test_the_controllers_read_no_plant_only_parameter(params, rng):
    """Parameters that describe only the world (drag, noise, joint offset) change nothing the controllers compute."""
    world = params.replace(drag=(5.0, 3.0, 2.0), noise_amplitude=0.3, rate_noise_amplitude=0.2,
                           joint_offset=(0.02, -0.01, 0.03))
    outputs = []
    for p in (params, world):
        passive, attitude = PassiveController(p, HOLD), AttitudeController(p)
        inputs = np.random.default_rng(3)
        run = []
        for k in range(50):
            q = np.concatenate([HOLD.start, np.zeros(9)]) + inputs.uniform(-0.02, 0.02, 18)
            rates = inputs.uniform(-0.1, 0.1, 18)
            setpoint = passive.update(k * p.dt, q, rates)
            thrust, torque = attitude.update_stacked(q[9:].reshape(3, 3), rates[9:].reshape(3, 3), setpoint.buffer)
            run.append(np.concatenate([setpoint.buffer.ravel(), setpoint.disturbance, thrust, torque.ravel()]))
        outputs.append(np.array(run))
    np.testing.assert_array_equal(outputs[0], outputs[1])


def test_retuning_changes_the_gains_from_the_next_step_and_refuses_the_model(params):
    """A retuned controller computes what a fresh one with the new gains computes on the same state."""
    import pytest as _pytest
    new = params.replace(kp=6.0, kd=5.0, smc_lambda=12.0, smc_ks=14.0)
    state = np.concatenate([HOLD.start, np.zeros(9)]) + 0.01
    passive, attitude = PassiveController(params, HOLD), AttitudeController(params)
    gains = ["control.kp", "control.kd", "control.smc_lambda", "control.smc_ks"]
    assert passive.retune(new) == gains and attitude.retune(new) == gains
    fresh_passive, fresh_attitude = PassiveController(new, HOLD), AttitudeController(new)
    setpoints = passive.update(0.0, state, np.zeros(18)).buffer.copy()
    np.testing.assert_array_equal(setpoints, fresh_passive.update(0.0, state, np.zeros(18)).buffer)
    for mine, theirs in zip(attitude.update_stacked(state[9:].reshape(3, 3), np.zeros((3, 3)), setpoints),
                            fresh_attitude.update_stacked(state[9:].reshape(3, 3), np.zeros((3, 3)), setpoints)):
        np.testing.assert_array_equal(mine, theirs)
    with _pytest.raises(ValueError, match="drone.mass cannot change"):
        passive.retune(new.replace(drone_mass=2.0))
    with _pytest.raises(ValueError, match="drone.inertia cannot change while the attitude controller"):
        attitude.retune(new.replace(drone_inertia=(0.02, 0.02, 0.04)))
    assert passive.params == new and attitude.params == new   # a refused change changed nothing

"""The disturbance observers of the passive and attitude loops: closed-form convergence, bounds, retuning."""
import math

import numpy as np
import pytest
from conftest import angle_accelerations

from fpr_control.attitude_controller import AttitudeController, attitude_observer_into
from fpr_control.passive_controller import PassiveController, disturbance_observer_into
from fpr_control.trajectory import Mission

HOLD = Mission(np.array([0.0] * 6 + [-0.7854] * 3), np.zeros((0, 9)), np.zeros(0))   # hold the start


def _observe(kernel, rows, size, gain, limit, dt, steps, true_disturbance, predicted):
    """Feed an observer kernel the rates of a body whose acceleration is `predicted` + the true disturbance."""
    state = np.zeros((rows, size))
    velocity = np.zeros(size)
    estimates = []
    for k in range(steps):
        kernel(velocity, state, gain, limit, dt, k > 0)
        estimates.append(state[1].copy())
        state[2] = predicted          # what the model expects over the next step
        if rows == 4:
            state[3] = predicted      # a constant prediction: AB2 and Euler agree
        velocity = velocity + dt * (predicted + true_disturbance)
    return np.array(estimates)


@pytest.mark.parametrize("kernel, rows, size", [(disturbance_observer_into, 4, 9), (attitude_observer_into, 3, 3)])
def test_an_observer_follows_a_constant_disturbance_as_a_first_order_lag(kernel, rows, size):
    """d(t) = d_true (1 - (1 - gain dt)^k): the discrete first-order step response, time constant 1/gain."""
    gain, dt, steps = 10.0, 1e-3, 600
    true = np.linspace(-2.0, 2.0, size)
    estimates = _observe(kernel, rows, size, gain, 50.0, dt, steps, true, predicted=np.full(size, 0.3))
    k = np.arange(steps)[:, None]
    np.testing.assert_allclose(estimates, true * (1.0 - (1.0 - gain * dt) ** k), atol=1e-12)
    at_time_constant = int(round(1.0 / (gain * dt)))
    np.testing.assert_allclose(estimates[at_time_constant], true * (1.0 - math.exp(-1.0)), rtol=0.01)


@pytest.mark.parametrize("kernel, rows, size", [(disturbance_observer_into, 4, 9), (attitude_observer_into, 3, 3)])
def test_an_estimate_beyond_its_bound_is_clamped_and_unwinds_at_once(kernel, rows, size):
    gain, dt, limit = 50.0, 1e-3, 1.0
    true = np.full(size, 5.0)
    estimates = _observe(kernel, rows, size, gain, limit, dt, 400, true, predicted=np.zeros(size))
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
    # ...and decays from it as from any other value: (1 - gain dt)^199 ~ 4e-5 of the bound after 199 steps.
    assert np.all(np.abs(state[1]) < 1e-4 * limit)


def test_observers_off_give_the_papers_controller_whatever_their_state():
    estimates = _observe(disturbance_observer_into, 4, 9, 0.0, 1.0, 1e-3, 10, np.ones(9), np.zeros(9))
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

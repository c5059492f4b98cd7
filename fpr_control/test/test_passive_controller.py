"""The passive controller (eqs. 24-26, 33): the feedback smoothing, the feedforward table, the closed loop on the exact
model."""
from pathlib import Path

import numpy as np
from conftest import angle_accelerations

from fpr_control.controllers.attitude_controller import AttitudeController
from fpr_control.controllers.passive_controller import PassiveController, feedback_low_pass_into
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.rotations import bryant_rotation
from fpr_control.maths.trajectory import Mission

CONFIG = Path(__file__).resolve().parents[2] / "fpr_control" / "config"


def test_feedback_smoothing_cuts_setpoint_jitter_as_a_second_order_low_pass(params, rng):
    """Static measurements with white noise: both poles at -p = -2/T cut the jitter by sqrt(p dt / 4)."""
    mission = Mission(np.array([0.0] * 6 + [-0.7854] * 3), np.zeros((0, 9)), np.zeros(0))   # hold the start
    start = np.concatenate([mission.start, np.zeros(9)])
    jitter = {}
    for smoothing in (0.0, 0.03):
        controller = PassiveController(params.replace(feedback_smoothing=smoothing, observer_gain=0.0), mission)
        noise = np.random.default_rng(7)
        thrusts = [controller.update(0.0, start + noise.uniform(-0.01, 0.01, 18),
                                     noise.uniform(-0.01, 0.01, 18)).thrust_world.copy() for _ in range(6000)]
        jitter[smoothing] = np.std(np.array(thrusts[1000:]), axis=0)
    pole = 2.0 / 0.03
    # The integral of |p^2 / (jw + p)^2|^2 dw / 2 pi is p / 4; white noise of variance s^2 has density s^2 dt.
    np.testing.assert_allclose(jitter[0.03] / jitter[0.0], np.sqrt(pole * params.dt / 4.0), rtol=0.25)


def test_feedback_smoothing_follows_its_exact_step_response_at_uneven_intervals():
    """A feedback step u from rest, measured at uneven intervals: x(t) = u (1 - e^-pt (1 + pt)) and
    x'(t) = u p^2 t e^-pt, the critically damped low-pass's own solution, at every measurement; dt = 0 holds it."""
    pole, step = 25.0, np.arange(9.0).reshape(3, 3) - 4.0
    smoothed = np.zeros((2, 3, 3))
    feedback_low_pass_into(np.zeros((3, 3)), smoothed, pole, 0.0, False)
    time = 0.0
    for dt in np.random.default_rng(6).uniform(1e-4, 4e-2, 60):
        time += dt
        feedback_low_pass_into(step, smoothed, pole, dt, True)
        decay = np.exp(-pole * time)
        np.testing.assert_allclose(smoothed[0], step * (1.0 - decay * (1.0 + pole * time)), atol=1e-12)
        np.testing.assert_allclose(smoothed[1], step * pole ** 2 * time * decay, atol=1e-11)
    held = smoothed.copy()
    feedback_low_pass_into(step + 5.0, smoothed, pole, 0.0, True)
    np.testing.assert_array_equal(smoothed, held)


def test_closed_loop_on_the_exact_reduced_model_tracks_to_1e4(params):
    """The controllers on a plant that is their own model (eq. 22 + eq. 21), noise-free: mean errors below 1e-4."""
    mission = Mission.from_dict({"start": [0.0] * 6 + [-0.7854] * 3,
                                 "segments": [{"to": {"x": 0.3, "psi_p": 0.2, "q2": -1.0}, "duration": 1.5}]})
    clean = params.replace(noise_amplitude=0.0, rate_noise_amplitude=0.0)
    passive, attitude, model = PassiveController(clean, mission), AttitudeController(clean), ReducedModel(clean)
    # The noise-free loop must track with and without the feedback smoothing (default on).
    q, q_dot, eta_dot = mission.start.copy(), np.zeros(9), np.zeros((3, 3))
    eta = passive.update(0.0, np.concatenate([q, np.zeros(9)]), np.zeros(18)).eta.copy()
    passive.reset()
    passive_errors, attitude_errors, dt = [], [], clean.dt
    for k in range(int(1.8 / dt)):
        setpoint = passive.update(k * dt, np.concatenate([q, eta.ravel()]), np.concatenate([q_dot, eta_dot.ravel()]))
        thrust, torque = attitude.update(eta, eta_dot, setpoint.thrust_world, setpoint.eta, setpoint.eta_dot,
                                         setpoint.eta_ddot)
        passive_errors.append(np.abs(setpoint.tracking_error))
        attitude_errors.append(np.abs(eta - setpoint.eta))

        def rates(state):
            q, q_dot, eta, eta_dot = state
            world_thrusts = (bryant_rotation(eta)[:, :, 2] * thrust[:, None]).ravel()
            return (q_dot, model.forward_dynamics(q, q_dot, world_thrusts), eta_dot,
                    angle_accelerations(eta, eta_dot, torque, clean.drone_inertia_matrix))

        state = (q, q_dot, eta, eta_dot)
        k1 = rates(state)
        k2 = rates([x + 0.5 * dt * r for x, r in zip(state, k1)])
        k3 = rates([x + 0.5 * dt * r for x, r in zip(state, k2)])
        k4 = rates([x + dt * r for x, r in zip(state, k3)])
        q, q_dot, eta, eta_dot = (x + dt / 6 * (a + 2 * b + 2 * c + d) for x, a, b, c, d in zip(state, k1, k2, k3, k4))
    passive_errors, attitude_errors = np.array(passive_errors), np.array(attitude_errors)
    assert passive_errors.mean(axis=0).max() < 1e-4 and attitude_errors.mean(axis=0).max() < 1e-4
    assert passive_errors.max() < 1e-3 and attitude_errors.max() < 1e-3


def test_the_compiled_feedforward_table_is_eq_26_then_28_29_row_by_row(params):
    """Oracle: eq. (26) along the reference, the believed drag, then (28)-(29), one Python call per 5 ms row; and the
    drones' velocities along it."""
    from fpr_control.controllers.passive_controller import (
        FEEDFORWARD_PERIOD_S,
        AttitudeFeedforward,
        thrust_for_acceleration,
    )
    from fpr_control.controllers.thrust_mapping import attitude_for_thrusts

    believed = params.replace(drag_model=(1.0, 0.5, 2.0))
    mission = Mission.from_yaml(CONFIG / "mission_short.yaml")
    model = ReducedModel(believed)
    times = np.arange(0.0, mission.duration + 2.0 * FEEDFORWARD_PERIOD_S, FEEDFORWARD_PERIOD_S)
    reference = mission.evaluate(times, order=2)
    jacobian, angles, thrust_table = np.empty((9, 9)), np.empty((len(times), 3, 3)), np.empty((len(times), 3, 3))
    velocities = np.empty((len(times), 3, 3))   # the drones' along the reference, J q_p_dot^d
    for k in range(len(times)):
        thrusts = thrust_for_acceleration(model, jacobian, reference[0, k], reference[1, k], reference[2, k])
        velocities[k] = (jacobian @ reference[1, k]).reshape(3, 3)
        thrusts = thrusts.reshape(3, 3) + np.asarray(believed.drag_model) * (jacobian @ reference[1, k]).reshape(3, 3)
        thrust_table[k], _, _ = attitude_for_thrusts(thrusts, believed.min_thrust_z, believed.max_thrust,
                                                     believed.yaw_reference, angles=angles[k])
    rates = np.gradient(angles, FEEDFORWARD_PERIOD_S, axis=0)
    expected = np.stack([thrust_table, rates, np.gradient(rates, FEEDFORWARD_PERIOD_S, axis=0), velocities])
    np.testing.assert_allclose(AttitudeFeedforward(mission, model, believed).tables, expected, rtol=0, atol=1e-9)

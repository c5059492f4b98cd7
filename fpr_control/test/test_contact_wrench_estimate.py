"""The tool Jacobian and the sensorless contact wrench estimate, against finite differences and a known wrench."""
import math

import numpy as np
import pytest

from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.contact_wrench_estimate import BIAS, CONTACT, estimate_contact_wrench_into
from fpr_control.controllers.disturbance_observer import observe_disturbance_into
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.rotations import bryant_rotation
from fpr_control.maths.tool_jacobian import tool_jacobian, wrench_of_generalized_force

TIP = np.array([0.25, -0.04, -0.1])
POSE = np.array([0.1, -0.2, 0.3, 0.15, -0.2, 0.4, -0.7, -0.9, -0.6])


def finite_difference_jacobian(q, tip, step=1e-6):
    """[v_t; omega] per unit rate of each coordinate: the tool origin's motion and the world angular velocity
    from R(t) R(t)^T (the skew matrix of omega), by central differences."""
    out = np.zeros((6, 9))
    for j in range(9):
        ahead, behind = q.copy(), q.copy()
        ahead[j] += step
        behind[j] -= step
        position = [p[:3] + bryant_rotation(p[3:6]) @ tip for p in (ahead, behind)]
        out[:3, j] = (position[0] - position[1]) / (2 * step)
        skew = (bryant_rotation(ahead[3:6]) - bryant_rotation(behind[3:6])) / (2 * step) @ bryant_rotation(q[3:6]).T
        out[3:, j] = [skew[2, 1], skew[0, 2], skew[1, 0]]
    return out


def test_the_tool_jacobian_is_the_tool_frames_velocity():
    np.testing.assert_allclose(tool_jacobian(POSE, TIP), finite_difference_jacobian(POSE, TIP), atol=1e-8)


def test_the_wrench_map_inverts_the_generalised_work_of_a_tool_wrench():
    wrench = np.array([3.0, -2.0, 4.0, 0.1, -0.3, 0.2])
    generalized = finite_difference_jacobian(POSE, TIP).T @ wrench
    np.testing.assert_allclose(wrench_of_generalized_force(POSE, TIP, generalized), wrench, atol=1e-7)


def test_a_constant_wrench_at_the_tool_is_recovered_within_2_percent_after_five_time_constants():
    """The world: eq. (22) plus J_t^T w (J_t by finite differences), the robot held at rest by thrusts that balance
    the wrench; the observer sees the rates only (zero), the estimate maps its d to the tool. After 5 / gain the lag
    leaves exp(-5) = 0.7 % of w."""
    params = RobotParameters(tool_tip_position=tuple(TIP))
    model = ReducedModel(params)
    wrench = np.array([4.0, -3.0, 2.0, 0.2, -0.1, 0.3])
    rest, h = np.zeros(9), params.dt
    gravity = model.generalized_forces(POSE, rest, rest)
    held = np.linalg.solve(model.dynamics(POSE, rest).jacobian.T, gravity - finite_difference_jacobian(POSE, TIP).T
                           @ wrench)
    predicted = model.forward_dynamics(POSE, rest, held)   # what the model expects of these thrusts
    assert np.abs(predicted).max() > 0.1
    previous, estimate, state = np.zeros(9), np.zeros(9), np.zeros((3, 6))
    steps = int(round(5.0 / params.observer_gain / h))
    for k in range(steps + 1):   # the first step starts the observer's history
        observe_disturbance_into(rest, previous, estimate, predicted, params.observer_gain, params.observer_limit,
                                 h, k > 0)
        estimate_contact_wrench_into(model.address, POSE, estimate, TIP, 2.0, 0.0, h, k > 0, True, state)
    np.testing.assert_allclose(state[CONTACT], wrench, rtol=0.02)
    np.testing.assert_allclose(state[CONTACT], (1.0 - math.exp(-5.0)) * wrench, rtol=1e-7)   # the FD oracle
    assert not state[BIAS].any()   # frozen from the start: nothing taken for model error


def test_the_bias_learns_a_steady_model_error_out_of_contact_and_holds_it_when_frozen():
    params = RobotParameters()
    model = ReducedModel(params)
    error = np.zeros(9)
    error[0] = 0.5   # a steady 0.5 m/s^2 along x the model misses: 3.65 N at rest
    state = np.zeros((3, 6))
    for k in range(20000):   # 10 bias time constants (2 s) at 1 kHz
        estimate_contact_wrench_into(model.address, POSE, error, TIP, 2.0, 0.0, 1e-3, k > 0, False, state)
    assert state[BIAS, 0] == pytest.approx(params.total_mass * 0.5, rel=1e-3)   # M's first row: the total mass
    assert np.abs(state[CONTACT]).max() < 1e-3 * params.total_mass
    error[0] = 0.9
    before = state[BIAS].copy()
    estimate_contact_wrench_into(model.address, POSE, error, TIP, 2.0, 0.0, 1e-3, True, True, state)
    np.testing.assert_array_equal(state[BIAS], before)
    assert state[CONTACT, 0] == pytest.approx(params.total_mass * 0.4, rel=1e-4)   # less the bias left e^-10

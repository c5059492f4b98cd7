"""The online drag identification (fpr_control.controllers.drag_identification) on closed-form samples.

The samples are built here from eq. (22): a robot translating along x at v(t) = V sin(w t), each drone feeling a
drag force -a_i v e_x plus a constant force b_i, so the passive accelerations' residual the identification reads is
M^-1 J^T f exactly (M and J from the reduced model's dynamics, which the identification reaches only through RNEA
and its own solve). The true coefficients are known only here.
"""
import math

import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers import drag_identification as ident
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.trajectory import Mission

TRUE_DRAG = np.array([0.7, 1.3, 2.1])          # a_ix of drones 1-3 (kg/s)
CONSTANT = np.array([[0.4, -0.2, 1.0], [0.0, 0.3, -0.5], [-0.6, 0.0, 0.2]])   # b_i, world (N): not drag
PARAMS = RobotParameters(drag_identification_memory=1.0, drag_identification_filter=0.05,
                         drag_identification_excitation=0.1, drag_model=(0.5, 0.5, 0.5))


def _run(params, seconds, speed=1.5, noise=0.0, seed=0):
    """The identification's state after `seconds` of closed-form samples at 1 kHz; rate noise of std `noise`."""
    model = ReducedModel(params)
    q = np.ascontiguousarray(Mission.from_yaml(config_path("mission_short.yaml")).start)
    terms = model.dynamics(q, np.zeros(9))
    mass, jacobian = terms.mass_matrix.copy(), np.ascontiguousarray(terms.jacobian.copy())
    state, record = ident.identification_state(params), params.record()[0]
    rng = np.random.default_rng(seed)
    dt, previous, history = params.dt, np.zeros(9), []
    for k in range(int(round(seconds / dt))):
        velocity = speed * math.sin(2.0 * math.pi * 0.5 * k * dt)
        rates = np.zeros(9)
        rates[0] = velocity
        forces = CONSTANT.copy()
        forces[:, 0] -= TRUE_DRAG * velocity      # the drones' frames are the world's (drone angles 0)
        residual = np.linalg.solve(mass, jacobian.T @ forces.ravel())
        measured = rates + noise * rng.standard_normal(9)
        predicted = (rates - previous) / dt - residual   # what the model predicted: the rest is the residual
        ident.identify_drag_into(model.address, q, measured, measured, np.zeros((3, 3)), jacobian, predicted, state,
                                 record, dt, k > 0)
        previous = rates
        history.append(state[ident.ESTIMATE].copy())
    return state, np.array(history)


def test_it_converges_to_the_true_coefficients_within_five_memories():
    """A memory of 1 s: within 1 % of each drone's true a_x after 5 s (the zero means it started from weigh
    exp(-5)), the constant forces not biasing it; the unexcited axes (y, z: no velocity) take the mean of the
    learnt ones, and the first step, with no interval to learn from, holds the believed drag."""
    state, history = _run(PARAMS, 5.0)
    np.testing.assert_allclose(state[ident.ESTIMATE, :, 0], TRUE_DRAG, rtol=0.01)
    np.testing.assert_allclose(state[ident.ESTIMATE, :, 1:], TRUE_DRAG.mean(), rtol=0.01)
    np.testing.assert_array_equal(state[ident.LEARNT], [[1.0, 0.0, 0.0]] * 3)
    np.testing.assert_array_equal(history[0], 0.5)


def test_it_stays_within_its_range_under_noise_and_outside_it_is_projected():
    """Rate noise of 0.05 (five times the paper's half-width): every estimate stays in the range at every step
    and still ends near the truth; a range that excludes the truth holds the estimate at its bound, flagged."""
    _, history = _run(PARAMS, 4.0, noise=0.05, seed=3)
    low, high = PARAMS.drag_identification_range
    assert np.all(history >= low) and np.all(history <= high)
    np.testing.assert_allclose(history[-1, :, 0], TRUE_DRAG, rtol=0.1)
    capped = PARAMS.replace(drag_identification_range=(0.0, 1.0))
    state, history = _run(capped, 3.0, noise=0.05, seed=3)
    assert np.all(history <= 1.0)
    assert state[ident.ESTIMATE, 2, 0] == 1.0 and state[ident.PROJECTED, 2, 0] == 1.0   # a = 2.1 wanted more
    assert state[ident.PROJECTED, 0, 0] == 0.0   # a = 0.7 within


def test_a_fresh_state_starts_from_the_believed_drag_inside_the_range():
    state = ident.identification_state(PARAMS.replace(drag_model=(0.2, 3.0, 9.0)))
    np.testing.assert_array_equal(state[ident.ESTIMATE], [[0.2, 3.0, 5.0]] * 3)
    assert not ident.identifying(RobotParameters()) and ident.identifying(PARAMS)


@pytest.mark.parametrize("value", [(2.0, 1.0)])
def test_a_range_upside_down_is_refused(value):
    with pytest.raises(ValueError, match="drag_identification_range"):
        RobotParameters(drag_identification_range=value)


def test_the_feedforward_along_the_reference_is_that_of_the_tables_built_with_that_drag():
    """An isotropic estimate a I fed forward from the drag-free tables: the thrust, eta_dot^d and eta_ddot^d of the
    tables built believing a (where the world-frame drag is exact), at instants between their rows."""
    from fpr_control.common.compiled import interpolate_into
    from fpr_control.controllers.passive_controller import FEEDFORWARD_PERIOD_S, AttitudeFeedforward

    params, mission = RobotParameters(), Mission.from_yaml(config_path("mission_short.yaml"))
    model = ReducedModel(params)
    without = AttitudeFeedforward(mission, model, params).tables
    believed = AttitudeFeedforward(mission, model, params.replace(drag_model=(1.2, 1.2, 1.2))).tables
    record, estimate = params.record()[0], np.full((3, 3), 1.2)
    for t in (0.4, 1.2345, 2.9, 4.61):
        thrust, eta_dot, eta_ddot, expected = np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3))
        ident.drag_feedforward_into(without, FEEDFORWARD_PERIOD_S, t, estimate, record, thrust, eta_dot, eta_ddot)
        for table, value, tolerance in ((believed[0], thrust, 1e-9), (believed[1], eta_dot, 2e-4),
                                        (believed[2], eta_ddot, 2e-2)):
            interpolate_into(table, FEEDFORWARD_PERIOD_S, t, expected)
            np.testing.assert_allclose(value, expected, rtol=0, atol=tolerance)
        assert np.abs(eta_dot).max() > 0.01   # the instants move the drones

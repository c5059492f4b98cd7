"""Fault behaviour of the pure control modules: near-singular states, saturation, bad missions (issue: faults)."""
import numpy as np
import pytest

from fpr_control.maths.kinematics import singularity_measure
from fpr_control.controllers.passive_controller import PassiveController
from fpr_control.controllers.thrust_mapping import attitude_for_thrusts
from fpr_control.maths.trajectory import Mission

pytestmark = pytest.mark.faults


@pytest.fixture
def hover_mission():
    return Mission(np.array([0.0] * 6 + [-0.7854] * 3), np.zeros((0, 9)), np.zeros(0))  # a hold: no segment


def test_near_singular_measured_state_gives_bounded_reported_thrusts(params, hover_mission):
    """A disturbance pushes the legs near the plane of the platform, where J^-T explodes."""
    controller = PassiveController(params, hover_mission)
    state = np.concatenate([[0.0] * 6, [-1e-4, -1e-4, -1e-4], [0.0] * 9])
    assert singularity_measure(state[6:9], params) < params.singularity_threshold
    out = controller.update(0.0, state, np.zeros(18))
    norms = np.linalg.norm(out.thrust_world, axis=1)
    assert np.all(np.isfinite(out.thrust_world)) and np.all(norms <= params.max_thrust + 1e-9)
    assert out.saturated.any()
    assert out.singularity_margin < params.singularity_threshold


def test_exactly_singular_state_falls_back_without_nan(params, hover_mission):
    controller = PassiveController(params.replace(feedback_smoothing=0.0), hover_mission)
    out = controller.update(0.0, np.zeros(18), np.zeros(18))  # all legs in the platform plane: det A = 0
    assert np.all(np.isfinite(out.thrust_world)) and np.all(np.isfinite(out.eta))
    assert np.all(out.thrust_world[:, 2] >= params.min_thrust_z - 1e-12)


def test_a_large_tracking_error_saturates_and_reports(params, hover_mission):
    controller = PassiveController(params.replace(max_thrust=30.0), hover_mission)
    state = np.concatenate([[0.0, 0.0, -20.0, 0, 0, 0], [-0.7854] * 3, [0.0] * 9])  # 20 m below the reference
    out = controller.update(0.0, state, np.zeros(18))
    assert out.saturated.all()
    np.testing.assert_allclose(np.linalg.norm(out.thrust_world, axis=1), 30.0)


def test_non_finite_measurements_give_non_finite_setpoints_not_an_internal_error(params, hover_mission):
    # The node refuses such a state before; the controller object itself answers NaN, as numpy did.
    controller = PassiveController(params, hover_mission)
    state = np.concatenate([hover_mission.start, np.zeros(9)])
    state[6] = np.nan   # a leg angle: det A is undefined too
    out = controller.update(0.0, state, np.zeros(18))
    assert np.isnan(out.thrust_world).any() and np.isnan(out.singularity_margin)
    with pytest.raises(ValueError, match="mission time"):
        controller.update(float("nan"), np.concatenate([hover_mission.start, np.zeros(9)]), np.zeros(18))


def test_compiled_kernels_refuse_shapes_they_would_overrun(params, hover_mission):
    with pytest.raises(ValueError, match="last axis has 3 entries"):
        attitude_for_thrusts(np.zeros((3, 2)), params.min_thrust_z, params.max_thrust, 0.0)
    wide = np.zeros((3, 12))
    with pytest.raises(ValueError, match=r"\(order \+ 1, 9\)"):
        hover_mission.reference_into(1.0, wide[:, :3])
    assert not wide.any()
    with pytest.raises(ValueError, match="order"):
        hover_mission.evaluate(1.0, order=-1)

"""Fault behaviour of the pure control modules: near-singular states, saturation, bad missions (issue: faults)."""
import numpy as np
import pytest

from fpr_control.kinematics import singularity_measure
from fpr_control.passive_controller import PassiveController
from fpr_control.trajectory import Mission

pytestmark = pytest.mark.faults


@pytest.fixture
def hover_mission():
    return Mission.from_dict({"start": [0.0] * 6 + [-0.7854] * 3, "segments": []})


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

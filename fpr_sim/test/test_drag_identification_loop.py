"""The online drag identification in the closed loop: it learns the plant's drag, stays bounded, does nothing off.

Only these tests read the plant's true drag (`disturbance.drag` of the plant override); the controllers are built
from the shared parameters, which hold none of it (fpr_control.controllers.drag_identification).
"""
import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.drag_identification import identification_state
from fpr_control.maths.trajectory import Mission
from fpr_sim.loop import report
from fpr_sim.loop.closed_loop import ClosedLoop

LEARNING = RobotParameters(drag_identification_memory=1.0)
TRUE_DRAG = [0.6, 0.6, 1.6]   # the world's A (kg/s), drone frame, the same for every drone; the controller: 0


@pytest.fixture(scope="module")
def quick_mission():
    """A climb, a dash along x and one along y and back, fast enough to excite every drone axis."""
    start = Mission.from_yaml(config_path("mission_short.yaml")).start
    names = ("x", "y", "z")
    waypoints = [{"z": 1.0}, {"x": 3.0}, {"y": 3.0}, {"x": 0.0, "y": 0.0, "z": 0.0}]
    segments = [{"to": point, "duration": duration} for point, duration in zip(waypoints, (1.2, 1.6, 1.6, 2.4))]
    segments.append({"to": {}, "duration": 0.5})
    return Mission.from_dict({"start": dict(zip(names + ("phi_p", "theta_p", "psi_p", "q1", "q2", "q3"), start)),
                              "segments": segments})


def _learnt(loop, steps):
    """The identified drag after `steps` control periods, and its extremes over them."""
    low, high = np.full((3, 3), np.inf), np.full((3, 3), -np.inf)
    record = report.RunRecord.allocate(steps)
    for _ in range(steps):
        loop.step(record, loop.step_index)
        estimate = loop.passive.setpoints.drag_estimate
        low, high = np.minimum(low, estimate), np.maximum(high, estimate)
    return loop.passive.setpoints.drag_estimate.copy(), low, high, record


def test_in_closed_loop_it_learns_the_plants_drag(quick_mission):
    """No noise, the world's anisotropic drag constant: by the mission's end (7.3 s) every drone's three
    coefficients are within 5 % of the world's, and tracking is within the paper's bounds."""
    loop = ClosedLoop(LEARNING, quick_mission, seed=0, noise=False, plant_overrides={"disturbance.drag": TRUE_DRAG})
    estimate, _, _, record = _learnt(loop, int(round(quick_mission.duration / LEARNING.dt)))
    np.testing.assert_allclose(estimate, [TRUE_DRAG] * 3, rtol=0.05)
    errors = np.abs(record.errors()).mean(axis=0)
    assert errors[:9].max() < report.PASSIVE_BOUND and errors[9:].max() < report.ATTITUDE_BOUND


def test_with_noise_and_outliers_it_stays_within_its_range(quick_mission):
    """The paper's noise with outlier frames (2 cm on every coordinate, 1 %) and a range of [0.2, 1.2]: every
    estimate within the range at every step, the z axes (truth 1.6) held at its top and reported so."""
    params = LEARNING.replace(drag_identification_range=(0.2, 1.2))
    world = {"disturbance.drag": TRUE_DRAG, "sensing.outlier_probability": 0.01, "sensing.outlier_size": 0.02}
    loop = ClosedLoop(params, quick_mission, seed=4, plant_overrides=world)
    estimate, low, high, _ = _learnt(loop, int(round(quick_mission.duration / params.dt)))
    assert low.min() >= 0.2 and high.max() <= 1.2
    np.testing.assert_array_equal(estimate[:, 2], 1.2)
    np.testing.assert_array_equal(loop.passive.setpoints.drag_at_bound[:, 2], 1.0)
    np.testing.assert_allclose(estimate[:, :2], 0.6, rtol=0.25)


def test_off_it_changes_nothing_bit_for_bit():
    """Memory 0 (the default): the other identification keys changed, the paper mission's first 3 s are those of
    the shipped controller, bit for bit, and the state stays the fresh one."""
    mission = Mission.from_yaml(config_path("mission_paper.yaml"))
    shipped = RobotParameters.from_yaml(config_path("params.yaml"))
    other = shipped.replace(drag_identification_filter=0.5, drag_identification_excitation=2.0,
                            drag_identification_range=(0.5, 0.7))
    runs = [ClosedLoop(params, mission, seed=0) for params in (shipped, other)]
    records = [loop.run(3.0)[0] for loop in runs]
    for name in ("coordinates", "attitude_setpoint", "thrust", "torque"):
        np.testing.assert_array_equal(getattr(records[0], name), getattr(records[1], name), err_msg=name)
    np.testing.assert_array_equal(runs[1].passive.kernel_record().identification, identification_state(other))


def test_the_identification_reads_no_true_world_quantity(quick_mission):
    """Two worlds of different drag: the controllers are built alike from the shared parameters (their records and
    the identification's fresh state equal), and only what they measure tells the worlds apart."""
    loops = [ClosedLoop(LEARNING, quick_mission, seed=2, plant_overrides={"disturbance.drag": drag})
             for drag in ([0.5] * 3, [1.5] * 3)]
    for loop in loops:
        assert loop.passive.params is LEARNING
        np.testing.assert_array_equal(loop.passive.kernel_record().parameters, LEARNING.record())
        np.testing.assert_array_equal(loop.passive.kernel_record().identification, identification_state(LEARNING))
    estimates = [_learnt(loop, 3000)[0] for loop in loops]
    assert np.all(estimates[1] > estimates[0] + 0.5)

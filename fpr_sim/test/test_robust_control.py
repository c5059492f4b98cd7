"""Robust control in closed loop with the plant: what the observers learn of a world that differs from the model."""
import json

import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.passive_controller import PassiveController
from fpr_control.maths.trajectory import Mission
from fpr_sim.loop.closed_loop import ClosedLoop
from fpr_sim.loop.paper_sim import main as paper_sim
from fpr_sim.batch.robustness import configuration_changes, expand, plant_cases
from fpr_sim.batch.sweep import run_case

HOLD = Mission(np.array([0.0] * 6 + [-0.7854] * 3), np.zeros((0, 9)), np.zeros(0))   # hold the start


@pytest.fixture
def params() -> RobotParameters:
    return RobotParameters()


def _hold(params, plant_overrides=None, seconds=2.0):
    loop = ClosedLoop(params, HOLD, noise=False, drag=False, plant_overrides=plant_overrides)
    loop.run(seconds)
    return loop


def test_the_observer_recovers_the_weight_the_model_misses_and_removes_the_sag(params):
    """A platform 0.5 kg heavier than the model: the generalised force M d -> -0.5 g on z only, and no sag."""
    loop = _hold(params, {"platform.mass": 1.5}, seconds=6.0)
    terms = loop.passive.model.dynamics(HOLD.start, np.zeros(9))
    force = terms.mass_matrix @ loop.passive.setpoints.disturbance
    np.testing.assert_allclose(force, [0, 0, -0.5 * params.gravity, 0, 0, 0, 0, 0, 0], atol=2e-3 * params.gravity)
    with_observer = abs(loop.passive.setpoints.tracking_error[2])
    without = abs(_hold(params.replace(observer_gain=0.0), {"platform.mass": 1.5}, 6.0)
                  .passive.setpoints.tracking_error[2])
    # The PD alone sags by 0.5 g / (Kp M_zz) for good (0.23 m); with the observer the sag of the transient
    # decays at the PD's own rate, (1 + 2t) e^(-2t) ~ 7e-5 after 6 s.
    assert without > 0.1 and with_observer < 1e-2 * without


def test_with_a_perfect_model_the_estimates_stay_at_zero(params):
    loop = _hold(params)
    assert np.abs(loop.passive.setpoints.disturbance).max() < 1e-9
    assert np.abs(loop.attitude.disturbance).max() < 1e-9


def test_along_a_mission_a_perfect_model_shows_no_phantom_disturbance(params):
    """Moving, noise-free, exact model: the estimate stays far below what a real error gives (0.5 m/s^2 at 10 %)."""
    loop = ClosedLoop(params, Mission.from_yaml(config_path("mission_short.yaml")), noise=False, drag=False)
    worst = 0.0
    for _ in range(30):
        loop.run(0.2)
        worst = max(worst, np.abs(loop.passive.setpoints.disturbance).max())
    assert worst < 5e-3, worst


def test_reset_clears_both_observers(params):
    loop = _hold(params, {"platform.mass": 1.5, "drone.joint_offset": [0.01, 0.0, 0.0]}, seconds=0.5)
    assert np.abs(loop.passive.setpoints.disturbance).max() > 0.1 and np.abs(loop.attitude.disturbance).max() > 0.1
    loop.passive.reset()
    loop.attitude.reset()
    assert not loop.passive.setpoints.disturbance.any() and not loop.attitude.observer.any()
    assert not loop.attitude.started


def test_a_clamped_estimate_is_reported(params):
    loop = _hold(params.replace(observer_limit=0.5), {"platform.mass": 1.5}, seconds=1.0)
    assert loop.passive.setpoints.disturbance_clamped
    assert np.isclose(np.abs(loop.passive.setpoints.disturbance).max(), 0.5)
    assert not _hold(params, {"platform.mass": 1.5}, seconds=1.0).passive.setpoints.disturbance_clamped


def test_a_plant_override_changes_the_plant_only(params):
    overrides = {"drone.mass": 1.65, "drone.joint_offset": [0.0, 0.0, 0.01], "disturbance.drag": [2.0, 2.0, 2.0]}
    loop = ClosedLoop(params, HOLD, plant_overrides=overrides)
    assert loop.passive.params == params and loop.attitude.params == params
    assert loop.plant.params.drone_mass == 1.65 and loop.plant.params.joint_offset == (0.0, 0.0, 0.01)
    assert loop.plant_params == params.replace(drone_mass=1.65, joint_offset=(0.0, 0.0, 0.01), drag=(2.0, 2.0, 2.0))
    assert np.allclose(loop.passive.model.dynamics(HOLD.start, np.zeros(9)).mass_matrix,
                       PassiveController(params, HOLD).model.dynamics(HOLD.start, np.zeros(9)).mass_matrix)


def test_the_robustness_rows_of_a_zero_override_are_fpr_paper_sims_numbers(params, tmp_path):
    mission = str(config_path("mission_short.yaml"))
    case, = expand({"default": configuration_changes("default")}, {"nominal": plant_cases(params)["nominal"]},
                   [mission], [2], str(config_path("params.yaml")), duration=0.4)
    row = run_case(case)
    assert paper_sim(["--mission", mission, "--seed", "2", "--duration", "0.4", "--no-plots",
                      "--out", str(tmp_path)]) == 0
    means = json.loads((tmp_path / "summary.json").read_text())["mean_abs_error"]
    assert row["status"] == "finished"
    for name, value in means.items():
        assert row[f"mean.{name}"] == value, name


def test_a_divergence_is_a_row_not_a_crash(params):
    """The paper's controller on a drone whose joint is 5 cm from its centre of mass leaves its joint limits."""
    case, = expand({"paper": configuration_changes("paper")}, {"offset": {"drone.joint_offset": [0.05, 0.0, 0.0]}},
                   [str(config_path("mission_short.yaml"))], [0], str(config_path("params.yaml")), duration=3.0)
    row = run_case(case)
    assert row["status"] == "diverged" and row["reason"].startswith("at t = ")


def test_fpr_paper_sim_records_both_parameter_sets(tmp_path):
    override = tmp_path / "world.yaml"
    override.write_text("drone:\n  mass: 1.65\ndisturbance:\n  drag: [2.0, 2.0, 2.0]\n")
    assert paper_sim(["--mission", str(config_path("mission_short.yaml")), "--duration", "0.2", "--no-plots",
                      "--plant-params", str(override), "--out", str(tmp_path / "out")]) == 0
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["plant_overrides"] == {"drone.mass": 1.65, "disturbance.drag": [2.0, 2.0, 2.0]}
    assert summary["plant_parameters"]["drone.mass"] == 1.65 and summary["controller_parameters"]["drone.mass"] == 1.5
    assert summary["controller_parameters"]["control.drag_model"] == [0.0, 0.0, 0.0]


def test_fpr_paper_sim_refuses_a_controller_key_in_a_plant_override(tmp_path, capsys):
    override = tmp_path / "world.yaml"
    override.write_text("control:\n  kp: 9.0\n")
    assert paper_sim(["--plant-params", str(override), "--out", str(tmp_path / "out")]) == 2
    assert "control.kp (controller parameters" in capsys.readouterr().err

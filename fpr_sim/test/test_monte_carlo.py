"""fpr-robustness --monte-carlo: the tolerance format, the draw by seed, the success rule, and a study on Ray."""
import json
import math
import shlex

import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_sim.batch import monte_carlo, sweep_table
from fpr_sim.batch.monte_carlo_study import TOLERANCE, load_tolerance, study_cases
from fpr_sim.batch.robustness import main
from fpr_sim.loop import paper_sim, report
from test_robustness import embedded_ray  # noqa: F401 - its fixture: one embedded Ray of one CPU per module

BASE = RobotParameters().to_flat()
SHIPPED = config_path(TOLERANCE, "fpr_sim")


@pytest.fixture(scope="module")
def shipped():
    return load_tolerance(SHIPPED)


@pytest.fixture(scope="module")
def many_draws(shipped):
    return [monte_carlo.draw_plant(shipped, BASE, 11, index)[0] for index in range(3000)]


def test_a_run_draws_from_its_seed_and_index_only(shipped):
    assert monte_carlo.draw_plant(shipped, BASE, 5, 3) == monte_carlo.draw_plant(shipped, BASE, 5, 3)
    assert monte_carlo.draw_plant(shipped, BASE, 5, 3) != monte_carlo.draw_plant(shipped, BASE, 5, 4)
    assert monte_carlo.draw_plant(shipped, BASE, 5, 3) != monte_carlo.draw_plant(shipped, BASE, 6, 3)
    for total in (4, 40):   # the run's child of a study of any length: SeedSequence(5).spawn(total)[3]
        plant, noise = np.random.SeedSequence(5).spawn(total)[3].spawn(2)
        rng, noise_seed = monte_carlo.run_streams(5, 3)
        assert noise_seed == int(noise.generate_state(1)[0])
        assert rng.random() == np.random.default_rng(plant).random()


def test_a_study_of_more_runs_starts_with_the_same_cases():
    arguments = ({"default": {}}, load_tolerance(SHIPPED))
    files = (str(config_path("params.yaml")), str(config_path("mission_short.yaml")), 1.0)
    short, long = study_cases(*arguments, 3, 9, *files), study_cases(*arguments, 7, 9, *files)
    assert [(c["plant"], c["seed"], c["hash"]) for c in short] == [(c["plant"], c["seed"], c["hash"]) for c in long[:3]]
    assert len({c["seed"] for c in long}) == 7


def _uniform_checks(values, low, high):
    """Every value within [low, high], the extremes near the bounds, the mean near the centre (5 sigma)."""
    values = np.asarray(values)
    width = high - low
    assert np.all(values >= low) and np.all(values <= high)
    assert values.min() < low + 0.01 * width and values.max() > high - 0.01 * width
    assert abs(values.mean() - (low + high) / 2) < 5 * width / math.sqrt(12 * values.size)


@pytest.mark.parametrize("key, relative, plus_minus", [
    ("drone.mass_scale", 0.10, None), ("platform.mass", 0.10, None), ("leg.mass", 0.10, None),
    ("platform.inertia", 0.30, None), ("leg.inertia", 0.30, None), ("drone.inertia_scale", 0.30, None),
    ("actuator.thrust_gain", 0.05, None), ("geometry.platform_radius", None, 0.005),
    ("geometry.leg_length", None, 0.005)])
def test_each_relative_or_absolute_tolerance_is_covered_uniformly(many_draws, key, relative, plus_minus):
    centre = np.atleast_1d(BASE[key])
    values = np.array([np.atleast_1d(draw[key]) for draw in many_draws])
    for component in range(centre.size):
        half = centre[component] * relative if relative is not None else plus_minus
        _uniform_checks(values[:, component], centre[component] - half, centre[component] + half)


def test_ranges_norms_and_fixed_values_are_those_of_the_shipped_file(many_draws):
    for key, (low, high) in {"actuator.time_constant": (0.02, 0.04), "sensing.latency_s": (0.0, 0.01),
                             "sensing.drone_latency_s": (0.0, 0.01)}.items():
        values = np.array([draw[key] for draw in many_draws]).reshape(len(many_draws), -1)
        for column in values.T:
            _uniform_checks(column, low, high)
    per_drone = np.array([draw["drone.joint_offset_per_drone"] for draw in many_draws]).reshape(-1, 3, 3)
    offsets = np.linalg.norm(per_drone, axis=2)   # one vector per drone, each its own norm and direction
    for drone in range(3):
        _uniform_checks(offsets[:, drone], 0.0, 0.01)
    assert abs(np.corrcoef(offsets[:, 0], offsets[:, 1])[0, 1]) < 5 / math.sqrt(len(many_draws))   # independent
    directions = per_drone / offsets[..., None]
    assert np.all(np.abs(directions.mean(axis=0)) < 5 / math.sqrt(3 * len(many_draws)))   # no preferred direction
    winds = np.array([draw["wind.velocity"] for draw in many_draws])
    assert np.allclose(np.linalg.norm(winds, axis=1), 2.0) and np.all(winds[:, 2] == 0.0)
    assert winds[:, 0].min() < -1.99 and winds[:, 1].max() > 1.99
    assert all(draw["sensing.rate_hz"] == 120.0 and draw["wind.turbulence_intensity"] == [0.39, 0.39, 0.2]
               for draw in many_draws)


def test_a_norm_of_one_block_draws_as_before_and_blocks_draw_apart():
    """block = the key's length is the norm of before (the same draws); block 3 of 9 gives each drone its own."""
    whole = {"drone.joint_offset": {"norm": [0.0, 0.01]}}
    explicit = {"drone.joint_offset": {"norm": [0.0, 0.01], "block": 3}}
    assert (monte_carlo.draw_plant(monte_carlo.parse_tolerance(whole, "test"), BASE, 2, 1)
            == monte_carlo.draw_plant(monte_carlo.parse_tolerance(explicit, "test"), BASE, 2, 1))
    horizontal = monte_carlo.parse_tolerance({"drone.joint_offset_per_drone": {"norm": 0.02, "block": 3,
                                                                                "axes": [0, 1]}}, "test")
    offsets = np.reshape(monte_carlo.draw_plant(horizontal, BASE, 2, 1)[0]["drone.joint_offset_per_drone"], (3, 3))
    np.testing.assert_allclose(np.linalg.norm(offsets, axis=1), 0.02)
    assert np.all(offsets[:, 2] == 0.0) and len({tuple(row) for row in offsets.round(12)}) == 3


def test_a_choice_draws_each_value_and_a_per_component_range_its_own():
    tolerance = monte_carlo.parse_tolerance({"sensing.rate_hz": {"choice": [100, 120, 240]},
                                             "wind.velocity": {"uniform": [[0, 1], [2, 3], [-1, -1]]}}, "test")
    draws = [monte_carlo.draw_plant(tolerance, BASE, 0, index)[0] for index in range(600)]
    assert {draw["sensing.rate_hz"] for draw in draws} == {100.0, 120.0, 240.0}
    winds = np.array([draw["wind.velocity"] for draw in draws])
    _uniform_checks(winds[:, 0], 0.0, 1.0)
    _uniform_checks(winds[:, 1], 2.0, 3.0)
    assert np.all(winds[:, 2] == -1.0)


@pytest.mark.parametrize("section, words", [
    ({"drone.mas": {"relative": 0.1}}, "did you mean 'drone.mass'"),
    ({"control.kp": {"relative": 0.1}}, "control.kp"),                         # a gain: the controller's
    ({"control.drag_model": {"uniform": [0, 1]}}, "cannot be overridden for the plant"),   # a controller's belief
    ({"drone.max_thrust": {"relative": 0.1}}, "cannot be overridden for the plant"),
    ({"drone.mass": {"gaussian": 0.1}}, "expected one of"),
    ({"drone.mass": {"relative": 1.5}}, "relative takes a number >= 0 and < 1"),
    ({"drone.mass": {"norm": 0.1}}, "norm is for vectors"),
    ({"wind.velocity": {"norm": 1.0, "axes": [3]}}, "axes takes distinct component indices"),
    ({"drone.joint_offset_per_drone": {"norm": 0.01, "block": 4}}, "block takes a whole divisor"),
    ({"drone.joint_offset_per_drone": {"norm": 0.01, "block": 3, "axes": [3]}}, "axes takes distinct component"),
    ({"drone.mass_scale": {"relative": 0.1, "block": 3}}, "expected one of"),
    ({"wind.velocity": {"uniform": [2.0, 1.0]}}, "low <= high"),
    ({"wind.velocity": [1.0, 2.0]}, "expected 3 numbers"),
    ({"sensing.rate_hz": {"choice": []}}, "non-empty list")])
def test_a_malformed_or_controller_side_tolerance_is_refused(section, words):
    with pytest.raises(monte_carlo.ToleranceError) as caught:
        monte_carlo.parse_tolerance(section, "test")
    assert words in str(caught.value)


def _row(status="finished", passive=0.5, attitude=0.5, saturated=False):
    """A hand-made sweep row whose worst means are `passive` and `attitude` times the paper's bounds."""
    names = report.COORDINATE_NAMES
    means = {f"mean.{n}": (passive * report.PASSIVE_BOUND if i < 9 else attitude * report.ATTITUDE_BOUND) / (1 + i % 3)
             for i, n in enumerate(names)}
    row = {"status": status, "reason": "" if status == "finished" else "at t = 2.500 s: non-finite state",
           "saturated": saturated, "worst_passive_mean": passive * report.PASSIVE_BOUND,
           "worst_attitude_mean": attitude * report.ATTITUDE_BOUND}
    return {**row, **(means if status == "finished" else {})}


@pytest.mark.parametrize("successes, runs", [(0, 10), (7, 10), (95, 100), (150, 150), (990, 1000)])
def test_the_success_rates_lower_bound_is_clopper_pearsons(successes, runs):
    """At the bound, `successes` or more of `runs` have probability 5 % (the binomial tail summed here with exact
    integers); all successes: the closed form 0.05^(1/n); none: 0."""
    bound = monte_carlo.success_lower_bound(successes, runs)
    if successes == 0:
        assert bound == 0.0
        return
    if successes == runs:
        assert bound == pytest.approx(0.05 ** (1.0 / runs), rel=1e-12)
    tail = sum(math.comb(runs, k) * bound ** k * (1.0 - bound) ** (runs - k) for k in range(successes, runs + 1))
    assert tail == pytest.approx(0.05, rel=1e-6) and bound < successes / runs


def test_the_success_rule_is_finished_and_within_the_reports_bounds():
    assert monte_carlo.succeeded(_row(passive=0.99, attitude=0.99))
    assert not monte_carlo.succeeded(_row(passive=1.0))      # report.within_paper_bounds: strictly below
    assert not monte_carlo.succeeded(_row(attitude=1.2))
    assert not monte_carlo.succeeded(_row(status="diverged"))
    rows = [_row(passive=0.2, attitude=0.4), _row(passive=0.3, attitude=2.0), _row(status="diverged"),
            _row(passive=0.1, attitude=0.1, saturated=True)]
    stats = monte_carlo.statistics(rows)
    assert (stats["runs"], stats["successes"], stats["not_finished"], stats["saturated"]) == (4, 2, 1, 1)
    assert stats["success_rate"] == 0.5
    lower = monte_carlo.success_lower_bound(2, 4)   # 2 of 4; the upper bound is 1 - that of the 2 failures
    assert stats["success_lower_bound"] == lower < 0.5 < stats["success_upper_bound"] == pytest.approx(1.0 - lower)
    assert stats["percentiles"]["passive"]["P50"] == pytest.approx(0.2)   # samples 0.1, 0.2, 0.3, inf
    assert stats["percentiles"]["drone_angles"]["P50"] == pytest.approx(0.4)
    assert stats["percentiles"]["worst"]["P95"] == math.inf
    worst = monte_carlo.worst_rows(rows, 3)
    assert [w["status"] for w in worst] == ["diverged", "finished", "finished"]
    assert worst[1]["worst_attitude_mean"] == 2.0 * report.ATTITUDE_BOUND


@pytest.mark.slow
def test_a_small_study_writes_its_files_and_its_worst_case_replays_bit_for_bit(embedded_ray, tmp_path):  # noqa: F811
    tolerance = tmp_path / "tolerance.yaml"
    tolerance.write_text("tolerance:\n  drone.mass: {relative: 0.1}\n  drone.joint_offset: {norm: [0, 0.01]}\n"
                         "  sensing.latency_s: {uniform: [0, 0.004]}\n")
    out = tmp_path / "mc"
    assert main(["--monte-carlo", "4", "--tolerance", str(tolerance), "--seed", "3", "--configurations", "default",
                 "--mission", str(config_path("mission_short.yaml")), "--duration", "1.0", "--workers", "1",
                 "--out", str(out)]) == 0
    for name in ("certificate.md", "summary.json", "runs.csv", "runs.parquet", "worst_ratios.png"):
        assert (out / name).is_file(), name
    rows = {row["plant_label"]: row for row in sweep_table.read_table(out / "runs.parquet")}
    assert sorted(rows) == [f"run {i}" for i in range(4)]
    summary = json.loads((out / "summary.json").read_text())
    certificate = summary["certificates"]["default"]
    assert certificate["runs"] == 4 and len(certificate["worst_cases"]) == 4
    assert certificate["success_rate"] == sum(map(monte_carlo.succeeded, rows.values())) / 4
    assert summary["runs_per_hour"] > 0
    worst = certificate["worst_cases"][0]
    row = rows[worst["run"]]
    assert row["status"] == "finished"
    replay = tmp_path / "replay"
    assert paper_sim.main(shlex.split(worst["replay"])[1:] + ["--out", str(replay), "--no-plots"]) == 0
    replayed = json.loads((replay / "summary.json").read_text())["mean_abs_error"]
    assert replayed == {name: row[f"mean.{name}"] for name in report.COORDINATE_NAMES}   # exactly, not approx

"""fpr-tune: the search space and the trial's cases without Ray, then a real two-trial search on an embedded Ray."""
import json
import math

import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_sim.batch import sweep, sweep_table, tune
from fpr_sim.batch.tune import main as tune_main
from warm_check import assert_workers_were_warm

TUNE = """tune:
  missions: [mission_short.yaml]
  seeds: [0, 1]
  duration: 0.4
  plant: {set: {drone.mass: 1.6}}
  trials: 3
  search_seed: 4
  space:
    control.kp: {loguniform: [2.0, 8.0]}
    control.smc_eps: {choice: [0.5, 2.0]}
"""


@pytest.mark.parametrize("space, words", [
    ("{control.kp: {normal: [1, 2]}}", "expected one of uniform, loguniform, choice"),
    ("{control.kp: {loguniform: [0, 2]}}", "low > 0"),
    ("{control.kp: {uniform: [3, 2]}}", "low < high"),
    ("{disturbance.noise_amplitude: {uniform: [0, 1]}}", "not a scalar controller parameter"),
    ("{control.drag_model: {uniform: [0, 1]}}", "not a scalar controller parameter"),
    ("{control.kp: {uniform: [1, 1.0e+6]}}", "1000000.0 is outside the accepted range"),
])
def test_a_bad_search_space_gets_one_line_and_exit_2(tmp_path, capsys, space, words):
    path = tmp_path / "bad.yaml"
    path.write_text(f"tune:\n  missions: [mission_short.yaml]\n  space: {space}\n")
    assert tune_main([str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and words in err


def test_a_trial_runs_every_base_case_with_its_gains(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text(TUNE)
    base_cases, space, trials, search_seed = tune.load_tune(path)
    assert (len(base_cases), trials, search_seed) == (2, 3, 4)
    assert space == {"control.kp": ("loguniform", [2.0, 8.0]), "control.smc_eps": ("choice", [0.5, 2.0])}
    cases = tune.trial_cases(base_cases, {"control.kp": 5, "control.smc_eps": 2.0}, "t1")
    assert [c["controller"] for c in cases] == [{"control.kp": 5.0, "control.smc_eps": 2.0}] * 2
    assert [c["plant"] for c in cases] == [{"drone.mass": 1.6}] * 2 and [c["seed"] for c in cases] == [0, 1]
    assert len({c["hash"] for c in cases + base_cases}) == 4


def test_the_parameter_file_of_a_flat_set_reads_back(tmp_path):
    flat = RobotParameters(kp=7.5).to_flat()
    path = tune.write_parameter_file(flat, tmp_path / "p.yaml", "a test")
    assert RobotParameters.from_yaml(path) == RobotParameters(kp=7.5)
    assert path.read_text().startswith("# a test\n/**:\n  ros__parameters:\n")


@pytest.mark.slow
def test_a_small_search_writes_the_best_parameters_it_measured(tmp_path):
    path = tmp_path / "t.yaml"
    path.write_text(TUNE)
    out = tmp_path / "out"
    assert tune_main([str(path), "--out", str(out), "--workers", "2"]) == 0
    trials = sweep_table.read_table(out / "trials.parquet")
    assert len(trials) == 3 and (out / "trials.csv").exists() and (out / "tuning.png").stat().st_size > 10_000
    base = RobotParameters.from_yaml(config_path("params.yaml"))
    assert (trials[0]["control.kp"], trials[0]["control.smc_eps"]) == (base.kp, base.smc_eps)  # trial 0: the base
    assert [t["cases"] for t in trials] == [2, 2, 2] and [t["failed"] for t in trials] == [0, 0, 0]
    best = min(trials, key=lambda t: t["objective"])
    tuned = RobotParameters.from_yaml(out / "best_params.yaml")
    assert tuned == base.replace(kp=best["control.kp"], smc_eps=best["control.smc_eps"])
    # the reported objective is the worst case of the trial's cases, run again here in process
    base_cases, *_ = tune.load_tune(path)
    rows = [sweep.run_case(c) for c in tune.trial_cases(base_cases, {"control.kp": tuned.kp,
                                                                       "control.smc_eps": tuned.smc_eps}, "again")]
    assert sweep.worst_case(rows) == best["objective"] and math.isfinite(best["objective"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["best"]["objective"] == best["objective"] and summary["trials"] == 3
    assert_workers_were_warm(trials, summary["driver_code_version"])   # last: it may xfail in a tree being edited

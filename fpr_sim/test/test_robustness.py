"""fpr-robustness on Ray: sweep rows, plant cases from its --params file, saturation from the controller's flags."""
import json

import pytest
import yaml

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_sim.batch import sweep, sweep_table
from fpr_sim.batch.sweep_runner import connect
from fpr_sim.batch.robustness import expand, main, plant_cases


@pytest.fixture(scope="module")
def embedded_ray():
    """One embedded Ray of one CPU for the module; fpr-robustness reuses it and leaves it running."""
    import ray

    started, _ = connect(None, 1)
    yield
    if started:
        ray.shutdown()


def parameter_file(folder, name, **changes):
    """params.yaml as shipped with `changes` (dotted names) replaced."""
    document = yaml.safe_load(config_path("params.yaml").read_text())
    for key, value in changes.items():
        *groups, leaf = key.split(".")
        node = document["/**"]["ros__parameters"]
        for group in groups:
            node = node[group]
        node[leaf] = value
    path = folder / name
    path.write_text(yaml.safe_dump(document))
    return path


def run(out, *arguments):
    assert main(["--configurations", "default", "--mission", str(config_path("mission_short.yaml")), "--seeds", "0",
                 "--workers", "1", "--out", str(out), *arguments]) == 0
    runs = {(row["plant_label"], row["seed"]): row for row in sweep_table.read_table(out / "runs.parquet")}
    table = {row["plant_case"]: row for row in sweep_table.read_table(out / "table.parquet")}
    return runs, table, json.loads((out / "summary.json").read_text())


def test_the_plant_cases_are_changes_of_the_params_file_it_runs(embedded_ray, tmp_path):
    heavy = parameter_file(tmp_path, "heavy.yaml", **{"drone.mass": 1.8, "platform.mass": 1.2})
    runs, table, summary = run(tmp_path / "out", "--params", str(heavy), "--duration", "0.2",
                               "--plant-cases", "nominal", "drone mass +10 %", "mass errors together")
    for name, expected in (("drone mass +10 %", {"drone.mass": 1.98}),
                           ("mass errors together", {"drone.mass": 1.98, "platform.mass": 1.08})):
        row = runs[(name, 0)]
        assert row["status"] == "finished" and table[name]["runs"] == 1
        for key, value in expected.items():
            assert summary["plant_cases"][name][key] == pytest.approx(value)
            assert row[f"plant.{key}"] == pytest.approx(value)   # what the run's plant took
    assert plant_cases(RobotParameters.from_yaml(heavy))["drone mass +10 %"]["drone.mass"] == pytest.approx(1.98)
    assert summary["params_file"] == str(heavy)


def test_a_case_built_to_saturate_shows_its_share_of_saturated_steps(embedded_ray, tmp_path):
    """Thrust capped at 25 N a drone: most steps of the short mission's first second saturate a demand."""
    weak = parameter_file(tmp_path, "weak.yaml", **{"drone.max_thrust": 25.0})
    runs, table, _ = run(tmp_path / "weak", "--params", str(weak), "--duration", "1.0", "--plant-cases", "nominal")
    row = runs[("nominal", 0)]
    assert row["status"] == "finished" and 0.0 < row["saturated_share"] < 1.0 and row["saturated"]
    assert row["objective"] == float("inf")   # the sweep's objective refuses a saturated run
    assert table["nominal"]["saturated_share"] == row["saturated_share"]
    assert f"| {row['saturated_share']:.1%} |" in (tmp_path / "weak" / "table.md").read_text()

    nominal, = expand({"default": {}}, {"nominal": {}}, [str(config_path("mission_short.yaml"))], [0],
                      str(config_path("params.yaml")), duration=1.0)
    shipped = sweep.run_case(nominal)
    assert shipped["status"] == "finished" and shipped["saturated_share"] == 0.0 and not shipped["saturated"]

"""The real multi-process stack in lockstep on the short mission, through `fpr-demo`: the tracking errors from
ground truth meet the controller issue's bounds (half the paper's), and the report is complete."""
import json
import subprocess
import sys

import pytest

from fpr_control.common.config_files import config_path
from fpr_sim.loop import report

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def test_lockstep_stack_tracks_the_short_mission_within_half_the_papers_bounds(tmp_path):
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "fpr_bringup.demo",
            "--mission",
            str(config_path("mission_short.yaml")),
            "--out",
            str(tmp_path),
            "--no-plots",
            "--lean-recording",
        ],
        capture_output=True,
        text=True,
        timeout=900,
    )
    assert result.returncode == 0, (result.stdout[-3000:], result.stderr[-3000:])
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert abs(summary["duration_s"] - 6.0) < 0.01  # the whole mission, every step recorded
    means = summary["mean_abs_error"]
    for index, name in enumerate(report.COORDINATE_NAMES):
        bound = (report.PASSIVE_BOUND if index < 9 else report.ATTITUDE_BOUND) / 2
        assert means[name] < bound, (name, means[name], bound)
    assert "Table II" in result.stdout
    assert (tmp_path / "recording" / "metadata.yaml").is_file()
    # The same run in one process (fpr-paper-sim, same mission and seed): the same error table, every mean and
    # max absolute error of the 18 coordinates over the whole mission within a relative 1e-9.
    from fpr_sim.loop.paper_sim import main as paper_sim

    assert paper_sim(["--mission", str(config_path("mission_short.yaml")), "--out", str(tmp_path / "in_process"),
                      "--no-plots"]) == 0
    in_process = json.loads((tmp_path / "in_process" / "summary.json").read_text())
    for key in ("mean_abs_error", "max_abs_error"):
        for name, value in in_process[key].items():
            assert summary[key][name] == pytest.approx(value, rel=1e-9, abs=1e-12), (key, name)

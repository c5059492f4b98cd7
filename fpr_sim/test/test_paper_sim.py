"""The section V scenario in process, mostly on the shipped short mission: the paper's bounds (and half of them), an
exact model, the CLI."""
import json

import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.trajectory import Mission
from fpr_sim.loop import report
from fpr_sim.loop.closed_loop import ClosedLoop
from fpr_sim.loop.paper_sim import main


@pytest.fixture(scope="module")
def short_mission():
    return Mission.from_yaml(config_path("mission_short.yaml"))


def mean_errors(params, mission, **options):
    record, _ = ClosedLoop(params, mission, seed=0, **options).run()
    return np.abs(record.errors()).mean(axis=0)


def test_noise_and_drag_stay_below_half_the_papers_bounds(short_mission):
    errors = mean_errors(RobotParameters(), short_mission)
    assert errors[:9].max() < report.PASSIVE_BOUND / 2, errors[:9]
    assert errors[9:].max() < report.ATTITUDE_BOUND / 2, errors[9:]


def test_the_papers_own_controller_holds_its_bounds_on_passive_coordinates_on_the_papers_mission():
    """No feedback smoothing, no observers, no drag model: the controller of section IV as published, on the
    44 s mission of section V (about 3 s a run). Its worst passive mean error is 5.4e-3 (q1), within the paper's
    bound; on the brisker short mission it is 8.5e-3, beyond it. The drone angles are not within their bound."""
    mission = Mission.from_yaml(config_path("mission_paper.yaml"))
    paper = RobotParameters.from_yaml(config_path("params.yaml"), config_path("paper_controller.yaml"))
    errors = mean_errors(paper, mission)
    assert errors[:9].max() < report.PASSIVE_BOUND, errors[:9]
    assert errors[:9].max() > 2 * mean_errors(RobotParameters(), mission)[:9].max()


def test_exact_model_tracks_below_1e4_without_noise_and_drag(short_mission):
    errors = mean_errors(RobotParameters(), short_mission, noise=False, drag=False)
    assert errors.max() < 1e-4, errors


def test_cli_writes_summary_and_plots(tmp_path, capsys):
    assert main(["--duration", "0.3", "--seed", "3", "--out", str(tmp_path),
                 "--mission", str(config_path("mission_short.yaml"))]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary) == {"mean_abs_error", "max_abs_error", "duration_s", "seed", "real_time_factor",
                            "controller_parameters", "plant_overrides", "plant_parameters"}
    assert summary["plant_overrides"] == {} and summary["plant_parameters"] == summary["controller_parameters"]
    assert list(summary["mean_abs_error"]) == list(report.COORDINATE_NAMES)
    assert summary["seed"] == 3 and abs(summary["duration_s"] - 0.3) < 1e-9
    for name in ("fig6_passive_coordinates.png", "fig7_drone1_attitude.png", "fig8_drone2_inputs.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    assert "Table II" in capsys.readouterr().out


def test_cli_lays_the_paper_controller_file_over_params_yaml(tmp_path):
    """The README's command for the paper's controller: a whole file, then the partial one replacing its keys."""
    files = [str(config_path("params.yaml")), str(config_path("paper_controller.yaml"))]
    assert main(["--duration", "0.05", "--no-plots", "--out", str(tmp_path), "--mission",
                 str(config_path("mission_short.yaml")), "--params", files[0], "--params", files[1]]) == 0
    controller = json.loads((tmp_path / "summary.json").read_text())["controller_parameters"]
    assert RobotParameters.from_flat(controller) == RobotParameters.from_yaml(*files)
    assert controller["control.observer_gain"] == 0.0 and controller["control.feedback_smoothing_s"] == 0.0


def test_the_plots_come_as_png_and_pdf_with_the_error_panels_and_symbol_labels(tmp_path):
    steps = 400
    record = report.RunRecord.allocate(steps)
    record.time[:] = np.arange(steps) * 1e-3
    record.reference[:, 6:9] = -0.8
    record.coordinates[:, 6:9] = -0.8 + 2e-3   # q_i tracked 2 mrad off
    paths = report.plot(record, tmp_path)
    names = {path.name for path in paths}
    for figure in ("fig6_passive_coordinates", "fig7_drone1_attitude", "fig8_drone2_inputs", "tracking_errors"):
        assert {f"{figure}.png", f"{figure}.pdf"} <= names
        assert (tmp_path / f"{figure}.pdf").read_bytes().startswith(b"%PDF")
    assert len(paths) == 8 and all(path.exists() for path in paths)
    assert report.SYMBOLS[3] == r"$\phi_p$" and report.SYMBOLS[6] == "$q_1$" and len(report.SYMBOLS) == 18


def test_the_torque_filter_recovers_a_slow_signal_under_chattering():
    t = np.arange(0.0, 2.0, 1e-3)
    slow = np.sin(2 * np.pi * 0.5 * t)
    chattering = 0.5 * np.where(np.arange(len(t)) % 2 == 0, 1.0, -1.0)   # a 500 Hz square wave
    filtered = report.moving_average(slow + chattering, 50)
    assert np.abs(filtered - slow)[50:-50].max() < 0.02          # inside: the signal, the band averaged out
    assert np.allclose(report.moving_average(np.full(10, 3.0), 4), 3.0)   # the ends are not pulled to zero
    with pytest.raises(ValueError, match="width"):
        report.moving_average(slow, 0)


def test_cli_refuses_a_bad_mission(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("mission:\n  start: [0, 0, 0, 0, 0, 0, -0.8, -0.8, -0.8]\n"
                   "  segments:\n    - {to: {q1: 0.2, q2: 0.2, q3: 0.2}, duration: 2}\n")
    assert main(["--mission", str(bad), "--out", str(tmp_path)]) == 2
    assert "det A" in capsys.readouterr().err


def test_a_drawn_line_keeps_every_run_of_samples_extremes_and_ends():
    rng = np.random.default_rng(4)
    t = np.arange(44000) * 1e-3
    y = np.sin(t) + 0.01 * rng.standard_normal(t.size)
    y[12345] = 5.0  # a one-sample spike
    thin_t, thin_y = report.envelope(t, y, vertices=4000)
    assert thin_t.size <= 4002 and np.all(np.diff(thin_t) > 0)
    kept = np.searchsorted(t, thin_t)
    assert np.array_equal(t[kept], thin_t) and np.array_equal(y[kept], thin_y)  # samples of the line, not made up
    assert (thin_t[0], thin_t[-1]) == (t[0], t[-1]) and thin_y.max() == 5.0 and thin_y.min() == y.min()
    run = -(-t.size // 2000)
    for start in range(0, t.size, run):  # each run's extent (what a pixel column shows) is the same
        inside = (kept >= start) & (kept < start + run)
        assert thin_y[inside].max() == y[start:start + run].max()
        assert thin_y[inside].min() == y[start:start + run].min()
    short_t, short_y = report.envelope(t[:3000], y[:3000], vertices=4000)
    assert np.array_equal(short_t, t[:3000])  # short enough: drawn as it is
    assert np.array_equal(short_y, y[:3000])

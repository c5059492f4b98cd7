"""fpr-demo speaks fpr-launch's vocabulary: --no-noise, --no-drag, --use-sim-time, --log-level, --layout reach the
stack and summary.json; its progress line says how long the rest takes."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.ros

SHARED = ("--no-noise", "--no-drag", "--use-sim-time", "--log-level", "--layout")


def actions(parser) -> dict:
    return {option: action for action in parser._actions for option in action.option_strings}


def test_the_four_options_are_defined_as_fpr_launch_defines_them():
    from fpr_bringup import demo, launch_stack

    ours, theirs = actions(demo.build_parser()), actions(launch_stack.build_parser())
    for option in SHARED:
        mine, reference = ours[option], theirs[option]
        assert (type(mine), mine.dest, mine.default, mine.help, mine.nargs, mine.choices) == \
            (type(reference), reference.dest, reference.default, reference.help, reference.nargs,
             reference.choices), option


def test_help_documents_them(capsys):
    from fpr_bringup.demo import build_parser

    with pytest.raises(SystemExit) as stopped:
        build_parser().parse_args(["--help"])
    assert stopped.value.code == 0
    text = capsys.readouterr().out
    for option in SHARED:
        assert option in text, option
    assert "perfect measurements" in text and "ROS log level of every node" in text


def options_for(argv: list[str], tmp_path: Path):
    from fpr_bringup.demo import build_parser, stack_options
    from fpr_bringup.launch_stack import px4_options

    args = build_parser().parse_args(argv + ["--out", str(tmp_path)])
    limit = args.duration if args.duration is not None else 44.0  # as fpr-demo's main: the paper mission's end
    return stack_options(args, tmp_path / "recording", px4_options(args), limit)


def test_they_reach_the_stack_options_and_its_nodes(tmp_path):
    from fpr_bringup.demo import run_options

    options = options_for(["--no-noise", "--no-drag", "--use-sim-time", "--log-level", "warn", "--seed", "3",
                           "--layout", "separate"], tmp_path)
    assert (options.noise, options.drag, options.use_sim_time, options.log_level) == (False, False, True, "warn")
    assert (options.lockstep, options.monitored, options.seed, options.layout) == (True, True, 3, "separate")
    assert options.record == str(tmp_path / "recording")
    assert run_options(options) == {"noise": False, "drag": False, "use_sim_time": True, "log_level": "warn",
                                    "layout": "separate", "lockstep": True}
    nodes = {node.label: node for node in options.nodes()}
    assert nodes["simulator"].parameter_dict["disturbance.noise_amplitude"] == 0.0
    assert nodes["simulator"].parameter_dict["disturbance.drag"] == [0.0, 0.0, 0.0]
    assert nodes["recorder"].parameter_dict["use_sim_time"] is True
    assert nodes["passive_controller"].parameter_dict["use_sim_time"] is True
    assert all(node.ros_arguments == ("--log-level", "warn") for node in nodes.values())


def test_without_them_the_demo_runs_the_paper_scenario(tmp_path):
    from fpr_bringup.demo import run_options

    options = options_for([], tmp_path)
    assert run_options(options) == {"noise": True, "drag": True, "use_sim_time": False, "log_level": "",
                                    "layout": "composed", "lockstep": True}
    assert not options_for(["--free-running"], tmp_path).lockstep
    nodes = {node.label: node for node in options.nodes()}
    assert "disturbance.noise_amplitude" not in nodes["simulator"].parameter_dict   # the parameter file's noise
    assert "use_sim_time" not in nodes["recorder"].parameter_dict
    assert all(node.ros_arguments == () for node in nodes.values())
    assert options_for(["--no-record"], tmp_path).record == ""


def test_a_log_level_needs_its_value(capsys):
    from fpr_bringup.demo import build_parser

    with pytest.raises(SystemExit) as stopped:
        build_parser().parse_args(["--log-level"])
    assert stopped.value.code == 2 and "--log-level" in capsys.readouterr().err


@pytest.mark.parametrize("sim, limit, rtf, text", [
    (10.0, 44.0, 0.5, "about 1 min 08 s left"),     # 34 s of simulation at half real time
    (40.0, 44.0, 2.0, "about 2 s left"),
    (44.0, 44.0, 1.0, "about 0 s left"),
    (None, 44.0, 0.5, "time left unknown"),
    (1.0, 44.0, 0.0, "time left unknown"),
])
def test_the_progress_line_gives_the_time_left_at_the_current_real_time_factor(sim, limit, rtf, text):
    from fpr_bringup.demo import time_left

    assert time_left(sim, limit, rtf) == text


def test_the_recording_holds_every_step_in_the_logs_and_the_critical_path_only_when_asked(tmp_path):
    from fpr_bringup.recorder_node import CRITICAL_PATH_TOPICS, DEFAULT_TOPICS

    default = options_for(["--layout", "separate"], tmp_path)
    assert set(default.record_topics) == set(DEFAULT_TOPICS) - CRITICAL_PATH_TOPICS
    assert {"/fpr/plant_log", "/fpr/reference_log", "/fpr/state_truth"} <= set(default.record_topics)
    nodes = {node.label: node.parameter_dict for node in default.nodes()}
    assert nodes["simulator"]["max_steps"] == 44000  # held at the mission's end (44 s at 1 kHz)
    assert nodes["simulator"]["plant_log_steps"] == 10 and nodes["passive_controller"]["reference_log_steps"] == 10
    assert "truth_every_steps" not in nodes["simulator"]  # the per-step truth stays at its telemetry rate
    assert options_for(["--record-critical-path"], tmp_path).record_topics == ()  # the recorder's whole list
    lean = options_for(["--lean-recording", "--duration", "2.5"], tmp_path)
    assert not set(lean.record_topics) & CRITICAL_PATH_TOPICS and "/fpr/plant_log" in lean.record_topics
    assert {node.label: node for node in lean.nodes()}["simulator"].parameter_dict["max_steps"] == 2500
    with pytest.raises(SystemExit) as refused:
        options_for(["--lean-recording", "--record-critical-path"], tmp_path)
    assert refused.value.code == 2


def test_the_report_compares_the_recorded_estimate_with_the_truth_at_the_steps_both_hold_in_contact():
    """Matched by stamp (step k at k / rate), only where the true force is not zero: RMSE by hand."""
    from types import SimpleNamespace as Message

    from fpr_bringup.demo import recorded_estimate_error
    from fpr_control.interface.ros_interface import CONTACT_ESTIMATE_TOPIC, CONTACT_WRENCH_TOPIC

    def wrench(step: int, force) -> tuple:
        stamp = Message(sec=step // 1000, nanosec=(step % 1000) * 1_000_000)
        vector = Message(x=force[0], y=force[1], z=force[2])
        torque = Message(x=9.0, y=9.0, z=9.0)   # not compared: the report says the force's error
        return 0, Message(header=Message(stamp=stamp), wrench=Message(force=vector, torque=torque))

    truth = [wrench(0, (0, 0, 0)), wrench(1010, (3, 0, 0)), wrench(1020, (4, 0, 0)), wrench(1030, (5, 0, 0))]
    estimate = [wrench(0, (7, 7, 7)), wrench(1010, (2, 0, 0)), wrench(1020, (4, 3, 0)), wrench(1040, (8, 0, 0))]
    error = recorded_estimate_error({CONTACT_WRENCH_TOPIC: truth, CONTACT_ESTIMATE_TOPIC: estimate}, 1000.0)
    # steps 1010 (error 1 N) and 1020 (error 3 N); step 0 has no contact, 1030 and 1040 no partner
    assert error == {"estimate_force_rmse": pytest.approx(np.sqrt((1.0 + 9.0) / 2)), "estimate_compared_steps": 2}
    assert recorded_estimate_error({CONTACT_WRENCH_TOPIC: truth}, 1000.0) == {}   # no tool: no estimate, no entry

"""The PX4-in-the-loop stack without ROS: its description, the PX4 instances' commands, fpr-launch --px4, the launch
file's backend:=px4_sitl, and the take-off against a bridge that refuses."""
from __future__ import annotations

import io
import math
import subprocess
import sys
import threading
import time
import types
from pathlib import Path

import numpy as np
import pytest
import yaml

from fpr_bringup.launch_stack import Stack, build_parser, options_from_args, take_off_px4
from fpr_bringup.stack import StackOptions, describe, px4_processes, px4_sitl_setup
from fpr_control.common.config_files import config_path

from test_launch_stack import _fake_launch_modules, _launched_nodes

SHIPPED = config_path("px4_sitl.yaml", "fpr_sim")
ARM = 0.25 / math.sqrt(2.0)  # px4_sitl.yaml's quad-X: arm 0.25 m


def px4_build(tmp_path):
    """A stand-in PX4 SITL build tree: bin/px4 (prints its arguments, folder and PX4_* environment) and etc/."""
    (tmp_path / "build" / "etc" / "init.d-posix").mkdir(parents=True)
    (tmp_path / "build" / "etc" / "init.d-posix" / "rcS").write_text("#!/bin/sh\n")
    (tmp_path / "build" / "bin").mkdir()
    binary = tmp_path / "build" / "bin" / "px4"
    binary.write_text("#!/bin/sh\necho \"args $*\"\necho \"cwd $(pwd)\"\nenv | grep '^PX4_' | sort\n"
                      "trap 'exit 0' INT\nwhile true; do sleep 0.05; done\n")
    binary.chmod(0o755)
    return binary


def sitl_file(tmp_path, base_port: int):
    path = tmp_path / f"px4_sitl_{base_port}.yaml"
    path.write_text(SHIPPED.read_text().replace("base_port: 4560", f"base_port: {base_port}"))
    return path


# ---------------------------------------------------------------------- description
def test_px4_backend_swaps_the_simulator_and_adds_the_bridge_configured_for_the_instances(tmp_path):
    options = StackOptions(backend="px4_sitl", px4_sitl_file=str(sitl_file(tmp_path, 4563)), noise=False,
                           layout="separate")
    nodes = {node.label: node for node in options.nodes("/tmp/p.yaml")}
    assert list(nodes) == ["simulator", "passive_controller", "drone1/attitude_controller",
                           "drone2/attitude_controller", "drone3/attitude_controller", "mavlink_bridge"]
    assert (nodes["simulator"].package, nodes["simulator"].executable) == ("fpr_sim", "px4_simulator")
    assert nodes["simulator"].parameter_dict["px4_sitl_file"] == str(tmp_path / "px4_sitl_4563.yaml")
    bridge = nodes["mavlink_bridge"]
    assert (bridge.package, bridge.executable) == ("fpr_bringup", "mavlink_bridge")
    assert [p.rsplit("/", 1)[-1] for p in bridge.params_files] == ["mavlink_bridge.yaml"]  # not the robot's file
    parameters = bridge.parameter_dict
    assert not any(key.startswith("disturbance.") for key in parameters)  # --no-noise is the robot's, not the bridge's
    # base_port 4563: PX4 instances 3, 4, 5, i.e. UDP 14543.. and system ids 4.. (PX4: MAV_SYS_ID = instance + 1)
    for drone, (port, system) in enumerate([(14543, 4), (14544, 5), (14545, 6)], start=1):
        assert parameters[f"vehicle{drone}.connection"] == f"udpin:127.0.0.1:{port}"
        assert parameters[f"vehicle{drone}.system_id"] == system
        assert parameters[f"vehicle{drone}.thrust_model.model"] == "max_thrust"
        assert parameters[f"vehicle{drone}.thrust_model.max_thrust_N"] == pytest.approx(60.0)  # 4 rotors x 15 N
    for drone in (1, 2, 3):
        assert nodes[f"drone{drone}/attitude_controller"].parameter_dict["control.attitude_observer_gain"] == 0.0
    assert "disturbance.noise_amplitude" in nodes["passive_controller"].parameter_dict
    # One clock (docs/px4.md): the bridge on PX4's lockstep clock, with the shipped limits (none widened here).
    from fpr_control.interface.ros_interface import PX4_CLOCK_TOPIC

    assert parameters["use_sim_time"] is True
    assert not {"link_timeout_s", "arm_max_heartbeat_age_s", "command_stale_ms"} & set(parameters)
    assert bridge.ros_arguments[:2] == ("-r", f"/clock:={PX4_CLOCK_TOPIC}")
    others = [node for label, node in nodes.items() if label != "mavlink_bridge"]
    assert all("/clock" not in " ".join(node.ros_arguments) for node in others)


def test_the_simulator_backend_is_unchanged_and_a_bad_backend_or_port_is_refused(tmp_path):
    assert StackOptions().nodes("/tmp/p.yaml") == StackOptions(backend="simulator").nodes("/tmp/p.yaml")
    assert all(node.executable != "mavlink_bridge" for node in StackOptions().nodes("/tmp/p.yaml"))
    assert StackOptions().processes() == []
    with pytest.raises(ValueError, match="backend 'gazebo'"):
        StackOptions(backend="gazebo").nodes("/tmp/p.yaml")
    with pytest.raises(ValueError, match="link.base_port 4559 must be 4560"):
        px4_sitl_setup(sitl_file(tmp_path, 4559))


def test_px4_instances_start_from_the_users_binary_with_the_external_simulator_airframe_and_the_rotor_geometry(
    tmp_path,
):
    binary = px4_build(tmp_path)
    specs = px4_processes(binary, tmp_path / "run", px4_sitl_setup(sitl_file(tmp_path, 4561)))
    assert [spec.label for spec in specs] == ["px4_1", "px4_2", "px4_3"]
    for instance, spec in zip((1, 2, 3), specs):
        folder = str(tmp_path / "run" / f"px4-{instance}")
        assert spec.argv == (str(binary), "-d", "-i", str(instance), "-w", folder, str(tmp_path / "build" / "etc"))
        assert spec.cwd == folder
        env = dict(spec.env)
        assert env["PX4_SYS_AUTOSTART"] == "10016" and env["PX4_SIM_MODEL"] == "none_iris"
        assert env["PX4_PARAM_COM_RC_IN_MODE"] == "4"
        assert (env["PX4_PARAM_MC_ROLL_P"], env["PX4_PARAM_MC_PITCH_P"]) == ("12.0", "12.0")  # px4_parameters
        assert float(env["PX4_PARAM_THR_MDL_FAC"]) == 0.0
        signs = {0: (1, 1, 1), 1: (-1, -1, 1), 2: (1, -1, -1), 3: (-1, 1, -1)}  # front-right, rear-left, ...
        for rotor, (x, y, km) in signs.items():
            assert float(env[f"PX4_PARAM_CA_ROTOR{rotor}_PX"]) == pytest.approx(x * ARM)
            assert float(env[f"PX4_PARAM_CA_ROTOR{rotor}_PY"]) == pytest.approx(y * ARM)
            assert float(env[f"PX4_PARAM_CA_ROTOR{rotor}_KM"]) == pytest.approx(km * 0.05)


def test_a_px4_binary_that_is_missing_or_not_a_sitl_build_is_refused_naming_the_path(tmp_path):
    setup = px4_sitl_setup()
    with pytest.raises(FileNotFoundError, match="PX4 binary not found or not executable: .*nothing"):
        px4_processes(tmp_path / "nothing", tmp_path, setup)
    lone = tmp_path / "lone" / "bin" / "px4"
    lone.parent.mkdir(parents=True)
    lone.write_text("#!/bin/sh\n")
    lone.chmod(0o755)
    with pytest.raises(FileNotFoundError, match=r"etc/init.d-posix/rcS not found: --px4-bin must be"):
        px4_processes(lone, tmp_path, setup)


# ---------------------------------------------------------------------- fpr-launch and the launch file
@pytest.mark.parametrize("argv, message", [
    (["--px4-bin", "/bin/sh"], "--px4-bin needs --px4"),
    (["--px4-arm"], "--px4-arm needs --px4"),
    (["--px4", "--px4-run-dir", "/tmp/x"], "--px4-run-dir needs --px4-bin"),
])
def test_fpr_launch_refuses_px4_options_without_what_they_need(argv, message):
    result = subprocess.run([sys.executable, "-m", "fpr_bringup.launch_stack", *argv, "--list"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and message in result.stderr, (result.returncode, result.stderr)


def test_fpr_launch_px4_lists_the_nodes_and_the_three_instances(tmp_path):
    binary = px4_build(tmp_path)
    result = subprocess.run([sys.executable, "-m", "fpr_bringup.launch_stack", "--px4", "--px4-bin", str(binary),
                             "--px4-run-dir", str(tmp_path / "run"), "--list"], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert (
        "simulator: fpr_sim/px4_simulator" in result.stdout
        and "mavlink_bridge: fpr_bringup/mavlink_bridge" in result.stdout
    )
    for instance in (0, 1, 2):
        assert f"px4_{instance}: {binary} -d -i {instance} -w {tmp_path / 'run'}/px4-{instance}" in result.stdout
    assert not (tmp_path / "run").exists()  # --list starts nothing and makes no folder


def test_launch_file_backend_px4_sitl_starts_what_fpr_launch_px4_starts(monkeypatch, tmp_path):
    binary = px4_build(tmp_path)

    class ExecuteProcess:
        def __init__(self, **kwargs):
            self.kwargs = kwargs

    fakes = _fake_launch_modules()
    fakes["launch.actions"].ExecuteProcess = ExecuteProcess
    monkeypatch.setattr("test_launch_stack._fake_launch_modules", lambda: fakes)
    run = tmp_path / "run"
    launched = _launched_nodes(monkeypatch, {"backend": "px4_sitl", "px4_bin": str(binary), "px4_run_dir": str(run),
                                             "noise": "false"})
    options = options_from_args(build_parser().parse_args(["--px4", "--px4-bin", str(binary), "--px4-run-dir",
                                                          str(run), "--no-noise"]))
    nodes = [item for item in launched if "package" in item]
    processes = [item for item in launched if "cmd" in item]
    expected = options.nodes()
    assert [(n["package"], n["executable"], n["name"], n["parameters"]) for n in nodes] == \
        [(s.package, s.executable, None if s.members else s.name, [*s.params_files, s.parameter_dict])
         for s in expected]
    assert [(p["cmd"], p["cwd"], p["additional_env"], p["name"]) for p in processes] == \
        [(list(s.argv), s.cwd, dict(s.env), s.label) for s in options.processes()]


def test_stack_runs_a_px4_instance_in_its_folder_with_its_environment_and_stops_it(tmp_path):
    binary = px4_build(tmp_path)
    spec = px4_processes(binary, tmp_path / "run", px4_sitl_setup())[0]
    output = io.StringIO()
    with Stack([spec], output=output, announce=io.StringIO(), monitor=False) as stack:
        deadline = time.monotonic() + 20
        while "PX4_SYS_AUTOSTART" not in output.getvalue() and time.monotonic() < deadline:
            time.sleep(0.05)
        assert stack.wait(timeout=0.2) == "timeout"
    lines = output.getvalue().splitlines()
    assert f"[px4_0] cwd {tmp_path / 'run' / 'px4-0'}" in lines
    assert "[px4_0] PX4_SYS_AUTOSTART=10016" in lines and "[px4_0] PX4_PARAM_COM_RC_IN_MODE=4" in lines
    assert stack.shutdown_report == {"px4_0": 0}
    assert "px4_0: " in describe([spec]) and "env PX4_SIM_MODEL=none_iris" in describe([spec])


# ---------------------------------------------------------------------- take-off against a bridge that refuses
class FakeMonitor:
    """The Monitor's PX4 side: scripted attitude disagreements and /fpr/vehicle_command answers."""

    def __init__(self, disagreements, answers):
        self.disagreements = list(disagreements)
        self.answers = {command: list(replies) for command, replies in answers.items()}
        self.calls: list[str] = []

    def px4_attitude_disagreement(self):
        return self.disagreements.pop(0) if len(self.disagreements) > 1 else self.disagreements[0]

    def vehicle_command(self, command, timeout):
        self.calls.append(command)
        replies = self.answers[command]
        return replies.pop(0) if len(replies) > 1 else replies[0]


def test_take_off_waits_for_the_estimates_then_offboard_then_arm_retrying_refusals():
    monitor = FakeMonitor([None, 1.57, 0.02, 1.0, 0.03, 0.02], {
        "offboard_start": [(False, "offboard_start: drone 2: refused (setpoints streamed 0.4 s)"), (True, "ok")],
        "arm": [(False, "arm: drone 1: denied"), (False, "arm: drone 1: denied"), (True, "armed")]})
    said: list[str] = []
    assert take_off_px4(monitor, timeout=30.0, say=said.append, retry_s=0.01) == ""
    assert monitor.calls == ["offboard_start", "offboard_start", "arm", "arm", "arm"]
    assert said[0].startswith("PX4's attitude estimates agree") and said[1:] == ["ok", "armed"]
    assert monitor.disagreements == [0.02]  # two agreeing checks in a row were needed (1.0 broke the first pair)


def test_take_off_gives_up_with_the_reason_when_px4_keeps_refusing_or_the_estimate_disagrees():
    refusing = FakeMonitor([0.0], {"offboard_start": [(True, "ok")], "arm": [(False, "arm: drone 3: denied")]})
    failure = take_off_px4(refusing, timeout=0.2, say=lambda _text: None, retry_s=0.02)
    assert failure.startswith("PX4 did not accept arm within 0.2 s") and "drone 3: denied" in failure
    lost = FakeMonitor([1.2], {})
    failure = take_off_px4(lost, timeout=0.1, say=lambda _text: None, retry_s=0.02)
    assert "did not agree with the simulator" in failure and "1.200 rad" in failure and lost.calls == []
    silent = FakeMonitor([None], {})
    assert "no telemetry" in take_off_px4(silent, timeout=0.1, say=lambda _text: None, retry_s=0.02)
    stop = threading.Event()
    stop.set()
    assert "did not agree" in take_off_px4(FakeMonitor([0.5], {}), timeout=60.0, say=lambda _t: None, stop=stop)


def test_the_monitor_measures_the_attitude_disagreement_wrapped():
    from fpr_bringup.stack_monitor import Monitor

    monitor = Monitor(watch_px4=True)
    assert monitor.px4_attitude_disagreement() is None
    for index in (1, 2, 3):
        monitor.simulated_eta[index] = np.array([0.0, 0.1, math.pi - 0.01])
        monitor.px4_eta[index] = np.array([0.0, 0.1, -math.pi + 0.02])  # 0.03 rad apart across +-pi
    assert monitor.px4_attitude_disagreement() == pytest.approx(0.03)
    monitor.px4_eta[2] = np.array([0.2, 0.1, math.pi - 0.01])
    assert monitor.px4_attitude_disagreement() == pytest.approx(0.2)


def test_real_time_factors_start_after_the_held_first_step(monkeypatch):
    from fpr_bringup.demo import recorded_real_time_factor
    from fpr_bringup.stack_monitor import Monitor

    # step 0 held (published again) for 100 ms of wall clock while PX4 boots, then 1 ms steps 1 ms apart
    steps = [0] * 5 + [1, 2, 3, 4]
    received_ns = [k * 25_000_000 for k in range(5)] + [100_000_000 + k * 1_000_000 for k in range(1, 5)]
    messages = {"/fpr/state_truth": [(0, types.SimpleNamespace(step=step)) for step in steps]}
    assert recorded_real_time_factor(messages, received_ns, 1e-3) == pytest.approx(1.0)
    assert np.isnan(recorded_real_time_factor({"/fpr/state_truth": messages["/fpr/state_truth"][:5]},
                                              received_ns[:5], 1e-3))  # never left the first step

    monitor = Monitor()
    clock = iter([0.0, 5.0, 10.0, 10.5, 11.0])
    monkeypatch.setattr("fpr_bringup.stack_monitor.time", types.SimpleNamespace(monotonic=lambda: next(clock)))
    for step in (0, 0, 0, 10, 20):  # a status every 10 steps of 1 ms; the first three while held
        monitor._on_status(types.SimpleNamespace(
            header=types.SimpleNamespace(stamp=types.SimpleNamespace(sec=0, nanosec=step * 1_000_000)),
            step=step, mission_state="running", mission_time=step * 1e-3))
    assert monitor.real_time_factor() == pytest.approx(0.02 / 1.0)


def test_the_vehicles_backend_has_no_simulator_and_never_starts_a_mission_by_itself(tmp_path):
    nodes = {node.label: node for node in StackOptions(backend="px4", layout="separate").nodes("/tmp/p.yaml")}
    assert list(nodes) == ["state_estimator", "passive_controller", "drone1/attitude_controller",
                           "drone2/attitude_controller", "drone3/attitude_controller", "mavlink_bridge"]
    assert (nodes["state_estimator"].package, nodes["state_estimator"].executable) == ("fpr_control",
                                                                                      "state_estimator")
    assert nodes["passive_controller"].parameter_dict["mission_file"] == "none"   # waits for a RunMission goal
    assert [p.rsplit("/", 1)[-1] for p in nodes["mavlink_bridge"].params_files] == ["mavlink_bridge.yaml"]
    assert nodes["mavlink_bridge"].parameter_dict == {}   # the vehicles are the file's, not PX4 SITL's
    mission = tmp_path / "m.yaml"
    mission.write_text("mission: {}\n")
    given = {n.label: n for n in StackOptions(backend="px4", mission=str(mission),
                                              layout="separate").nodes("/tmp/p.yaml")}
    assert given["passive_controller"].parameter_dict["mission_file"] == str(mission)
    composed = StackOptions(backend="px4").nodes("/tmp/p.yaml")  # the default layout: the controllers in one process
    assert [n.label for n in composed] == ["state_estimator", "controllers", "mavlink_bridge"]
    sections = yaml.safe_load(Path(composed[1].params_files[-1]).read_text())
    assert sections["/passive_controller"]["ros__parameters"]["mission_file"] == "none"
    with pytest.raises(ValueError, match="wall clock"):
        StackOptions(backend="px4", use_sim_time=True).nodes("/tmp/p.yaml")
    with pytest.raises(ValueError, match="layout 'single'"):
        StackOptions(backend="px4", layout="single").nodes("/tmp/p.yaml")


def test_fpr_launch_vehicles_selects_the_vehicles_backend_and_refuses_sitl_options():
    options = options_from_args(build_parser().parse_args(["--vehicles", "--bridge-params", str(Path(__file__))]))
    assert (options.backend, options.bridge_params) == ("px4", str(Path(__file__)))
    with pytest.raises(ValueError, match="--bridge-params only"):
        options_from_args(build_parser().parse_args(["--vehicles", "--px4"]))

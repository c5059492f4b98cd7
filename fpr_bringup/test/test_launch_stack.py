"""The stack description, the `fpr-launch` script (real multi-process stack) and the ros2 launch file built from it.

Every test that starts processes bounds its waits and kills whatever it started (launcher and
recorded child pids) in a finally block; child pids are checked gone with os.kill(pid, 0).
"""
from __future__ import annotations

import importlib.util
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
import types
import warnings
from pathlib import Path

import pytest
import yaml

from fpr_bringup.stack import ATTITUDE_GROUP, NodeSpec, StackOptions, describe, format_parameter, stack_description

PACKAGE_DIR = Path(__file__).resolve().parents[1]
LAUNCH_FILE = PACKAGE_DIR / "launch" / "fpr.launch.py"
SHORT_MISSION = PACKAGE_DIR.parent / "fpr_control" / "config" / "mission_short.yaml"
LABELS = ["simulator", "passive_controller", "drone1/attitude_controller", "drone2/attitude_controller",
          "drone3/attitude_controller"]
PROCESS_LABELS = ["simulator", "controllers"]  # the default (composed) layout
START_TIMEOUT = 90.0  # wall seconds for every node to be up and the lockstep loop running (loaded 2-core machine)
STOP_TIMEOUT = 30.0  # wall seconds for fpr-launch to stop everything


# ---------------------------------------------------------------------- description (no processes)
def test_description_lists_the_stack():
    nodes = stack_description("/tmp/p.yaml", layout="separate")
    assert [n.label for n in nodes] == LABELS
    assert [(n.package, n.executable) for n in nodes] == [
        ("fpr_sim", "simulator"), ("fpr_control", "passive_controller")] + [("fpr_control", "attitude_controller")] * 3
    assert [n.namespace for n in nodes] == ["", "", "/drone1", "/drone2", "/drone3"]
    for node in nodes:
        assert node.params_files == ("/tmp/p.yaml",)
    for index, node in enumerate(nodes[2:], start=1):
        assert node.parameter_dict == {"drone_index": index}
        args = node.ros_args()
        assert args[:1] == ["--ros-args"]
        assert f"__ns:=/drone{index}" in args and "__node:=attitude_controller" in args
        assert args[args.index("--params-file") + 1] == "/tmp/p.yaml"
        assert f"drone_index:={index}" in args


def test_composed_layout_runs_the_four_controllers_in_one_process_each_in_its_own_section():
    shared = [0.0, 0.0, 0.0]  # one list object for every node: the file must not use a YAML alias (rcl refuses them)
    nodes = stack_description("/tmp/p.yaml", {ATTITUDE_GROUP: {"a": 2, "drag": shared},
                                              "drone2/attitude_controller": {"b": 4},
                                              "passive_controller": {"mission_file": "/m.yaml"}}, layout="composed")
    assert [n.label for n in nodes] == ["simulator", "controllers"]
    composed = nodes[1]
    assert (composed.package, composed.executable) == ("fpr_control", "controllers")
    assert composed.members == tuple(LABELS[1:])
    assert composed.params_files[0] == "/tmp/p.yaml" and composed.parameters == ()
    text = Path(composed.params_files[1]).read_text()
    assert "&" not in text and "*" not in text
    assert yaml.safe_load(text) == {
        "/passive_controller": {"ros__parameters": {"mission_file": "/m.yaml"}},
        **{f"/drone{i}/attitude_controller": {"ros__parameters": {
            "drone_index": i, "a": 2, "drag": shared, **({"b": 4} if i == 2 else {})}} for i in (1, 2, 3)}}
    assert not any(arg.startswith("__node:=") for arg in composed.ros_args())  # the nodes keep their names


def test_single_layout_runs_simulator_and_controllers_in_one_process_and_needs_the_simulator_backend():
    nodes = stack_description("/tmp/p.yaml", {"simulator": {"seed": 3}}, record="/tmp/r", layout="single")
    assert [n.label for n in nodes] == ["fpr_stack", "recorder"]
    assert nodes[0].members == tuple(LABELS)
    sections = yaml.safe_load(Path(nodes[0].params_files[1]).read_text())
    assert sections["/simulator"] == {"ros__parameters": {"seed": 3}}
    assert sections["/drone3/attitude_controller"] == {"ros__parameters": {"drone_index": 3}}
    with pytest.raises(ValueError, match="layout 'single'"):
        stack_description("/tmp/p.yaml", backend="px4_sitl", layout="single")
    with pytest.raises(ValueError, match="expected one of separate, composed, single"):
        stack_description("/tmp/p.yaml", layout="threads")


def test_view_adds_the_viewer_node_with_the_plants_override():
    plain = [n.label for n in StackOptions().nodes("/tmp/p.yaml")]
    nodes = {n.label: n for n in StackOptions(view=True, plant_params="/tmp/world.yaml").nodes("/tmp/p.yaml")}
    assert list(nodes) == plain + ["viewer"]
    assert (nodes["viewer"].package, nodes["viewer"].executable) == ("fpr_sim", "viewer")
    assert nodes["viewer"].parameter_dict == {"plant_params_file": "/tmp/world.yaml"}


def test_default_params_file_is_the_shipped_one():
    nodes = stack_description()
    path = Path(nodes[0].params_files[0])
    assert path.name == "params.yaml" and path.is_file()
    assert "/**" in yaml.safe_load(path.read_text())


def test_options_reach_the_right_nodes(tmp_path):
    mission = tmp_path / "m.yaml"
    mission.write_text("mission: {}\n")
    options = StackOptions(mission=str(mission), seed=7, noise=False, drag=False, lockstep=False, max_steps=200,
                           record=str(tmp_path / "rec"), use_sim_time=True, log_level="warn", monitored=True,
                           layout="separate")
    nodes = {n.label: n for n in options.nodes("/tmp/p.yaml")}
    assert list(nodes) == LABELS + ["recorder"]
    off = {"disturbance.noise_amplitude": 0.0, "disturbance.rate_noise_amplitude": 0.0,
           "disturbance.drag": [0.0, 0.0, 0.0]}  # shared parameters: every node sees them
    assert nodes["simulator"].parameter_dict == {**off, "lockstep": False, "seed": 7, "max_steps": 200,
                                                 "min_truth_subscribers": 1, "plant_log_steps": 10,
                                                 "min_status_subscribers": 1, "mission_file": str(mission)}
    # free-running: the controllers keep only the newest state
    assert nodes["passive_controller"].parameter_dict == {**off, "mission_file": str(mission), "use_sim_time": True,
                                                          "reference_log_steps": 10, "lockstep": False}
    assert nodes["drone3/attitude_controller"].parameter_dict == {**off, "drone_index": 3, "use_sim_time": True,
                                                                  "lockstep": False}
    assert nodes["recorder"].parameter_dict["output"] == str(tmp_path / "rec")
    assert all(n.ros_arguments == ("--log-level", "warn") for n in nodes.values())
    assert "use_sim_time" not in nodes["simulator"].parameter_dict  # the clock source runs on the wall clock


def test_a_duration_holds_the_simulator_at_its_first_step_at_or_after_it(tmp_path, monkeypatch):
    from fpr_bringup.stack import default_params_file

    params = yaml.safe_load(Path(default_params_file()).read_text())
    params["/**"]["ros__parameters"]["control"]["rate_hz"] = 300.0
    slow = tmp_path / "slow.yaml"
    slow.write_text(yaml.safe_dump(params))
    def limit(params_file=None, **fields):
        nodes = {node.label: node for node in StackOptions(**fields).nodes(params_file)}
        return nodes["simulator"].parameter_dict["max_steps"]

    assert limit(duration=0.2) == 200 and limit(duration=0.2054) == 206 and limit(duration=44.0) == 44000
    assert limit(duration=0.2, max_steps=150) == 150 and limit(duration=0.2, max_steps=250) == 200  # fewer wins
    assert limit(max_steps=7) == 7 and limit() == 0
    assert (
        StackOptions(duration=0.2, max_steps=150).hold_time() == 0.15 and StackOptions(max_steps=7).hold_time() == 7e-3
    )
    assert StackOptions().hold_time() is None and StackOptions(duration=1.0, backend="px4").hold_time() is None
    assert limit(slow, duration=10.0) == 3000 and limit(slow, duration=0.01) == 3  # at the file's rate
    from fpr_bringup.launch_stack import build_parser, options_from_args
    assert options_from_args(build_parser().parse_args(["--duration", "1.5"])).step_limit() == 1500
    launched = _launched_nodes(monkeypatch, {"duration": "0.5"})  # the launch file's duration:=
    assert launched[0]["name"] == "simulator" and launched[0]["parameters"][1]["max_steps"] == 500


def test_overrides_by_label_group_and_all():
    nodes = {n.label: n for n in stack_description("/p.yaml", {"*": {"a": 1}, ATTITUDE_GROUP: {"a": 2, "b": 3},
                                                              "drone2/attitude_controller": {"b": 4}},
                                                   layout="separate")}
    assert nodes["simulator"].parameter_dict == {"a": 1}
    assert nodes["drone1/attitude_controller"].parameter_dict == {"drone_index": 1, "a": 2, "b": 3}
    assert nodes["drone2/attitude_controller"].parameter_dict == {"drone_index": 2, "a": 2, "b": 4}
    with pytest.raises(ValueError, match="unknown nodes"):
        stack_description("/p.yaml", {"drone4/attitude_controller": {"x": 1}})


@pytest.mark.parametrize("value, text", [(True, "true"), (False, "false"), (3, "3"), (0.5, "0.5"),
                                         ("/tmp/m.yaml", "/tmp/m.yaml"), ("", "''"), ("1.5", "'1.5'"),
                                         ("true", "'true'"), (["/a", "b"], "['/a', 'b']")])
def test_parameter_values_keep_their_type_on_the_command_line(value, text):
    assert format_parameter(value) == text
    assert yaml.safe_load(text) == (list(value) if isinstance(value, list) else value)


def test_describe_names_every_node():
    listing = describe(stack_description("/p.yaml", record="/tmp/r", layout="separate"))
    for label in LABELS + ["recorder"]:
        assert f"{label}:" in listing


# ---------------------------------------------------------------------- the ros2 launch file, with fake launch modules
class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _fake_launch_modules() -> dict[str, types.ModuleType]:
    launch = types.ModuleType("launch")
    actions = types.ModuleType("launch.actions")
    launch_ros = types.ModuleType("launch_ros")
    ros_actions = types.ModuleType("launch_ros.actions")

    class LaunchDescription(_Recorded):
        pass

    class DeclareLaunchArgument(_Recorded):
        pass

    class OpaqueFunction(_Recorded):
        pass

    class Node(_Recorded):
        pass

    launch.LaunchDescription, launch.actions = LaunchDescription, actions
    actions.DeclareLaunchArgument, actions.OpaqueFunction = DeclareLaunchArgument, OpaqueFunction
    launch_ros.actions, ros_actions.Node = ros_actions, Node
    return {"launch": launch, "launch.actions": actions, "launch_ros": launch_ros, "launch_ros.actions": ros_actions}


def _launched_nodes(monkeypatch, arguments: dict[str, str]) -> list[dict]:
    """Run fpr.launch.py's generate_launch_description() with fake launch/launch_ros; the Node kwargs it makes."""
    for name, module in _fake_launch_modules().items():
        monkeypatch.setitem(sys.modules, name, module)
    spec = importlib.util.spec_from_file_location("fpr_launch_file_under_test", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    description = module.generate_launch_description()
    entities = description.args[0]
    declared = {e.args[0]: e.kwargs["default_value"] for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    opaque = [e for e in entities if type(e).__name__ == "OpaqueFunction"]
    assert len(opaque) == 1
    context = types.SimpleNamespace(launch_configurations={**declared, **arguments})
    return [node.kwargs for node in opaque[0].kwargs["function"](context)]


def _as_launch_kwargs(spec: NodeSpec) -> dict:
    # A process of several nodes (composed) keeps its nodes' names: no name for launch_ros to remap.
    return {"package": spec.package, "executable": spec.executable, "name": None if spec.members else spec.name,
            "namespace": spec.namespace or None, "parameters": [*spec.params_files, spec.parameter_dict],
            "ros_arguments": list(spec.ros_arguments)}


def test_launch_file_is_built_from_the_stack_description():
    source = LAUNCH_FILE.read_text()
    assert re.search(r"^from fpr_bringup\.stack import", source, re.MULTILINE)
    assert "def generate_launch_description" in source


NEVER_CREATED = f"/tmp/fpr-never-created-{os.getpid()}"   # --record wants a new folder: one per test run


@pytest.mark.parametrize("cli, arguments", [
    ([], {}),
    (["--mission", str(SHORT_MISSION), "--seed", "3", "--no-noise", "--free-running", "--max-steps", "50",
      "--record", NEVER_CREATED, "--log-level", "warn", "--layout", "separate"],
     {"mission": str(SHORT_MISSION), "seed": "3", "noise": "false", "lockstep": "false", "max_steps": "50",
      "record": NEVER_CREATED, "log_level": "warn", "layout": "separate"}),
    (["--layout", "single"], {"layout": "single"}),
    (["--view", "--plant-params", str(SHORT_MISSION)], {"view": "true", "plant_params": str(SHORT_MISSION)}),
    (["--vehicles"], {"backend": "px4"}),
    (["--scene", "wall", "--layout", "single"], {"scene": "wall", "layout": "single"}),
])
def test_launch_file_and_launch_script_start_the_same_nodes(monkeypatch, cli, arguments):
    from fpr_bringup.launch_stack import build_parser, options_from_args

    launched = _launched_nodes(monkeypatch, arguments)
    expected = options_from_args(build_parser().parse_args(cli)).nodes()
    assert [{k: v for k, v in node.items() if k in _as_launch_kwargs(expected[0])} for node in launched] == \
        [_as_launch_kwargs(spec) for spec in expected]
    assert all(node["output"] == "screen" for node in launched)


# ---------------------------------------------------------------------- Stack machinery with stand-in nodes
STAND_IN = textwrap.dedent("""\
    import signal, sys, time
    mode = sys.argv[-1]  # NodeSpec.command puts --ros-args first; the mode is the last argument
    print(f"stand-in {mode} up", flush=True)
    if mode == "stubborn":
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    elif mode == "polite":
        signal.signal(signal.SIGINT, lambda *a: (print("bye", flush=True), sys.exit(0)))
    elif mode == "crash":
        time.sleep(0.5)
        print("stand-in: refusing to start: boom", file=sys.stderr, flush=True)
        sys.exit(2)
    while True:
        time.sleep(0.05)
    """)


def _make(tmp_path, modes: dict[str, str], **kwargs):
    """A Stack of stand-in nodes (a tiny script per node, its behaviour given by `modes`: name -> mode)."""
    from fpr_bringup.launch_stack import Stack

    script = tmp_path / "stand_in.py"
    script.write_text(STAND_IN)
    wrapper = tmp_path / "stand_in"
    wrapper.write_text(f"#!/bin/sh\nexec {sys.executable} {script} \"$@\"\n")
    wrapper.chmod(0o755)
    specs = [NodeSpec("none", "stand_in", name, ros_arguments=(mode,)) for name, mode in modes.items()]
    return Stack(specs, monitor=False, resolve=lambda spec: str(wrapper), **kwargs)


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


def test_stack_prefixes_output_and_stops_in_order(tmp_path):
    import io

    output = io.StringIO()
    stack = _make(tmp_path, {"a": "polite", "recorder": "polite"}, output=output, announce=io.StringIO())
    with stack:
        deadline = time.monotonic() + 20
        while output.getvalue().count("up") < 2 and time.monotonic() < deadline:
            time.sleep(0.05)
        assert stack.wait(timeout=0.3) == "timeout"
        pids = list(stack.pids.values())
    lines = output.getvalue().splitlines()
    assert "[a] stand-in polite up" in lines and "[recorder] stand-in polite up" in lines
    assert lines.index("[a] bye") < lines.index("[recorder] bye")  # recorder stopped after the others
    assert stack.shutdown_report == {"a": 0, "recorder": 0} and not stack.escalated
    assert all(_gone(pid) for pid in pids)


def test_stack_escalates_to_sigterm_for_a_node_ignoring_sigint(tmp_path):
    import io

    stack = _make(tmp_path, {"stubborn": "stubborn"}, output=io.StringIO(), announce=io.StringIO(),
                  shutdown_timeout=1.0)
    stack.start()
    try:
        time.sleep(1.0)
        started = time.monotonic()
        report = stack.stop()
        assert time.monotonic() - started < 8.0
        assert stack.escalated == ["stubborn"] and report["stubborn"] == -signal.SIGTERM
    finally:
        for pid in stack.pids.values():
            if not _gone(pid):
                os.kill(pid, signal.SIGKILL)


def test_stack_reports_the_node_that_died(tmp_path):
    import io

    stack = _make(tmp_path, {"a": "polite", "b": "crash"}, output=io.StringIO(), announce=io.StringIO())
    with stack:
        assert stack.wait(timeout=20) == "died"
    assert stack.failure == ("b", 2) and stack.returncode == 1
    assert "'b' died with exit code 2" in stack.failure_message()
    assert "refusing to start: boom" in stack.failure_message()
    assert stack.shutdown_report["a"] == 0


# ---------------------------------------------------------------------- fpr-launch with the real nodes
class Launcher:
    """fpr-launch as a subprocess, its output collected line by line, its children's pids parsed from it."""

    def __init__(self, *args: str) -> None:
        from ament_index_python.packages import get_package_prefix

        executable = Path(get_package_prefix("fpr_bringup")) / "lib" / "fpr_bringup" / "fpr-launch"
        self.process = subprocess.Popen([str(executable), *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        stdin=subprocess.DEVNULL, text=True, start_new_session=True)
        self.stdout: list[str] = []
        self.stderr: list[str] = []
        self.children: dict[str, int] = {}
        self._threads = [threading.Thread(target=self._read, args=(self.process.stdout, self.stdout), daemon=True),
                         threading.Thread(target=self._read, args=(self.process.stderr, self.stderr), daemon=True)]
        for thread in self._threads:
            thread.start()

    def _read(self, stream, into: list[str]) -> None:
        for line in stream:
            line = line.rstrip("\n")
            into.append(line)
            match = re.match(r"\[fpr-launch\] started (\S+) \(pid (\d+)\)", line)
            if match:
                self.children[match.group(1)] = int(match.group(2))

    def wait_for(self, predicate, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout:g} s waiting for {what}\n{self.transcript()}")
            if self.process.poll() is not None and not predicate():
                time.sleep(0.5)  # let the readers drain
                if predicate():
                    return
                raise AssertionError(f"fpr-launch exited ({self.process.returncode}) before {what}\n"
                                     f"{self.transcript()}")
            time.sleep(0.05)

    def wait_running(self, timeout: float = START_TIMEOUT) -> None:
        self.wait_for(lambda: any("starting lockstep" in line for line in list(self.stdout)), timeout,
                      "the lockstep loop to start")

    def exit_code(self, timeout: float) -> int:
        try:
            return self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"fpr-launch did not exit within {timeout:g} s\n{self.transcript()}") from None
        finally:
            for thread in self._threads:
                thread.join(timeout=5)

    def transcript(self) -> str:
        return "--- stdout\n" + "\n".join(self.stdout[-40:]) + "\n--- stderr\n" + "\n".join(self.stderr[-40:])

    def cleanup(self) -> None:
        for pid in [self.process.pid, *self.children.values()]:
            if not _gone(pid):
                try:
                    os.killpg(pid, signal.SIGKILL)
                except (ProcessLookupError, PermissionError):
                    pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:  # pragma: no cover
            pass


@pytest.fixture
def launcher_factory():
    started: list[Launcher] = []

    def make(*args: str) -> Launcher:
        launcher = Launcher(*args)
        started.append(launcher)
        return launcher

    yield make
    for launcher in started:
        launcher.cleanup()
        assert all(_gone(pid) for pid in launcher.children.values()), "orphaned node processes"


def _wait_gone(pids, timeout: float = 10.0) -> list[int]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        alive = [pid for pid in pids if not _gone(pid)]
        if not alive:
            return []
        time.sleep(0.05)
    return [pid for pid in pids if not _gone(pid)]


@pytest.mark.ros
def test_list_prints_the_stack_and_its_commands():
    from ament_index_python.packages import get_package_prefix

    executable = Path(get_package_prefix("fpr_bringup")) / "lib" / "fpr_bringup" / "fpr-launch"
    result = subprocess.run([str(executable), "--list", "--layout", "separate", "--record",
                             "/tmp/fpr-never-created-by-list"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    for label in LABELS + ["recorder"]:
        assert f"{label}: " in result.stdout
    assert "lib/fpr_control/attitude_controller --ros-args -r __node:=attitude_controller -r __ns:=/drone2" \
        in result.stdout


@pytest.mark.ros
@pytest.mark.parametrize("cli", ["fpr-launch", "fpr-demo"])
def test_params_files_are_laid_over_in_order_on_every_robot_node_and_a_missing_one_is_refused(cli, tmp_path, capsys):
    """--params a --params b: every node given the robot's file gets both, in that order (ROS 2 lays the second over
    the first); the control rate (the simulator's max_steps of a --duration) is read from both; the bridge keeps its
    own file."""
    from fpr_bringup import demo, launch_stack
    from fpr_control.common.config_files import config_path

    shared = str(config_path("params.yaml").resolve())   # the nodes get absolute, resolved paths
    faster = tmp_path / "rate.yaml"
    faster.write_text("/**:\n  ros__parameters:\n    control:\n      rate_hz: 500.0\n")
    argv = ["--params", shared, "--params", str(faster), "--duration", "2", "--layout", "separate"]
    if cli == "fpr-launch":
        args = launch_stack.build_parser().parse_args(argv)
        options = launch_stack.options_from_args(args)
    else:
        args = demo.build_parser().parse_args(argv + ["--out", str(tmp_path)])
        options = demo.stack_options(args, tmp_path / "recording", launch_stack.px4_options(args), 2.0)
    nodes = {node.label: node for node in options.nodes(args.params)}
    assert [nodes[label].params_files for label in LABELS] == [(shared, str(faster))] * len(LABELS)
    assert nodes["simulator"].parameter_dict["max_steps"] == 1000   # 2 s at the second file's 500 Hz
    missing = ["--params", shared, "--params", str(tmp_path / "missing.yaml")]
    with pytest.raises(SystemExit) as refused:
        if cli == "fpr-launch":
            launch_stack.build_parser().parse_args(missing)
        else:
            demo.build_parser().parse_args(missing + ["--out", str(tmp_path)])
    assert refused.value.code == 2 and "missing.yaml" in capsys.readouterr().err


@pytest.mark.ros
def test_a_plant_override_goes_to_the_simulator_only_and_a_bad_one_is_refused(tmp_path):
    from ament_index_python.packages import get_package_prefix

    executable = Path(get_package_prefix("fpr_bringup")) / "lib" / "fpr_bringup" / "fpr-launch"
    world = tmp_path / "world.yaml"
    world.write_text("drone: {mass: 1.65}\n")
    result = subprocess.run([str(executable), "--list", "--plant-params", str(world)], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    commands = [line for line in result.stdout.splitlines() if "--ros-args" in line]
    assert [line.split(":")[0] for line in commands if f"plant_params_file:={world}" in line] == ["simulator"]
    result = subprocess.run([str(executable), "--list", "--plant-params", str(tmp_path / "missing.yaml")],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "--plant-params" in result.stderr


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(240)
def test_real_stack_runs_and_ctrl_c_stops_every_node(launcher_factory):
    launcher = launcher_factory("--mission", str(SHORT_MISSION), "--max-steps", "400")
    launcher.wait_running()
    assert sorted(launcher.children) == sorted(PROCESS_LABELS)
    pids = list(launcher.children.values())
    time.sleep(1.0)
    assert not [label for label, pid in launcher.children.items() if _gone(pid)], launcher.transcript()
    assert all(line.split("] ", 1)[0].lstrip("[") in PROCESS_LABELS for line in launcher.stdout if line.startswith("["))
    started = time.monotonic()
    launcher.process.send_signal(signal.SIGINT)
    code = launcher.exit_code(STOP_TIMEOUT)
    assert code == 0, launcher.transcript()
    assert time.monotonic() - started < STOP_TIMEOUT
    assert _wait_gone(pids, 5.0) == [], launcher.transcript()
    assert not any("did not stop" in line for line in launcher.stderr), launcher.transcript()
    shutdown_errors = [line for line in launcher.stderr if "on shutdown" in line]
    if shutdown_errors:  # the nodes' own shutdown is the lead's: visible, not a failure of the launcher
        warnings.warn("nodes exited non-zero on SIGINT: " + "; ".join(shutdown_errors))


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(240)
@pytest.mark.parametrize("limits, held", [(("--duration", "0.2"), 0.2),
                                          (("--duration", "30", "--max-steps", "150"), 0.15)])  # max_steps first
def test_duration_stops_the_stack_on_simulated_time(launcher_factory, limits, held):
    launcher = launcher_factory("--mission", str(SHORT_MISSION), *limits)
    code = launcher.exit_code(START_TIMEOUT + STOP_TIMEOUT)
    assert code == 0, launcher.transcript()
    # Exactly the held time simulated: the simulator holds at its first step at or after it (or at max_steps), and
    # the monitor learns it from a status or from /clock (re-sent while held: even a monitor that matched late).
    stops = [float(m.group(1)) for line in launcher.stderr if (m := re.search(r"simulated time (\d+\.\d+) s; stopping",
                                                                               line))]
    assert stops == [held], launcher.transcript()
    assert _wait_gone(launcher.children.values()) == []


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(240)
def test_a_killed_node_stops_the_stack_and_is_named(launcher_factory):
    launcher = launcher_factory("--mission", str(SHORT_MISSION), "--layout", "separate")
    launcher.wait_running()
    victim = launcher.children["drone2/attitude_controller"]
    others = [pid for label, pid in launcher.children.items() if pid != victim]
    os.kill(victim, signal.SIGKILL)
    code = launcher.exit_code(STOP_TIMEOUT)
    assert code == 1, launcher.transcript()
    final = "\n".join(launcher.stderr)
    assert "node 'drone2/attitude_controller' died with exit code -9 (SIGKILL)" in final, launcher.transcript()
    assert _wait_gone(others) == [], launcher.transcript()


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(240)
def test_a_node_refusing_its_parameters_is_named(launcher_factory, tmp_path):
    from fpr_bringup.stack import default_params_file

    params = yaml.safe_load(Path(default_params_file()).read_text())
    params["/**"]["ros__parameters"]["drone"]["mass"] = -1.5
    bad = tmp_path / "bad_params.yaml"
    bad.write_text(yaml.safe_dump(params))
    launcher = launcher_factory("--params", str(bad))
    code = launcher.exit_code(START_TIMEOUT)
    assert code == 1, launcher.transcript()
    final = [line for line in launcher.stderr if line.startswith("fpr-launch: node '")]
    assert final, launcher.transcript()
    # The nodes' contract is exit code 2 with one line; any non-zero code must be named by the launcher.
    match = re.match(r"fpr-launch: node '([^']+)' died with exit code (\d+)", final[-1])
    assert match and match.group(1) in PROCESS_LABELS and int(match.group(2)) != 0, launcher.transcript()
    assert "mass" in final[-1], launcher.transcript()  # the node's one-line refusal is quoted
    assert _wait_gone(launcher.children.values()) == []


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(240)
def test_stack_api_runs_to_a_simulated_time(tmp_path):
    import io

    from fpr_bringup.launch_stack import Stack

    output = io.StringIO()
    stack = Stack(StackOptions(mission=str(SHORT_MISSION)).nodes(), output=output, announce=output)
    pids = []
    try:
        with stack:
            pids = list(stack.pids.values())
            reason = stack.wait(timeout=START_TIMEOUT, sim_time=0.1)
            assert reason == "sim_time", output.getvalue()[-3000:]
            assert stack.monitor.sim_time >= 0.1
            # The simulated time may come from /clock before the first status: the controller's comes too.
            deadline = time.monotonic() + 10.0
            while stack.monitor.mission_state == "" and time.monotonic() < deadline:
                stack.wait(timeout=0.1)
            assert stack.monitor.mission_state == "running", output.getvalue()[-3000:]
            assert stack.failure is None and all(not _gone(pid) for pid in pids)
        assert set(stack.shutdown_report) == set(PROCESS_LABELS) and not stack.escalated
    finally:
        for pid in pids:
            if not _gone(pid):
                os.killpg(pid, signal.SIGKILL)
    assert _wait_gone(pids) == []


@pytest.mark.ros
@pytest.mark.slow
@pytest.mark.timeout(240)
def test_nodes_do_not_outlive_a_killed_launcher(launcher_factory):
    launcher = launcher_factory("--mission", str(SHORT_MISSION))
    launcher.wait_for(lambda: len(launcher.children) == len(PROCESS_LABELS), START_TIMEOUT, "every node to start")
    pids = list(launcher.children.values())
    launcher.process.kill()  # SIGKILL: no clean-up code runs in fpr-launch; the parent-death signal must do it
    launcher.exit_code(10.0)
    assert _wait_gone(pids, 20.0) == [], launcher.transcript()

"""Bad input at every entry point a user reaches (executables, CLIs, topics, services, actions), issue 16.

Each class is tried with several variants, through the executable or the interface a user would
use, and asserts what a user expects (docs/failure_behaviour.md): a refusal is one line naming
the problem and exit status 2; a node stays alive and keeps answering valid input; a loop resumes;
no state beyond the limits is ever published.
"""
import io
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from ros_probe import INSTALL, NODE_EXECUTABLES as NODES, spin_future, spin_until
from ros_probe import start_node as start, stop_node as stop
import yaml

from fpr_control.common.config_files import config_path

pytestmark = [pytest.mark.ros, pytest.mark.faults]

CLIS = {"fpr-paper-sim": INSTALL / "fpr_sim/lib/fpr_sim/fpr-paper-sim",
        "fpr-demo": INSTALL / "fpr_bringup/lib/fpr_bringup/fpr-demo",
        "fpr-launch": INSTALL / "fpr_bringup/lib/fpr_bringup/fpr-launch",
        "fpr-singularity-map": INSTALL / "fpr_control/lib/fpr_control/fpr-singularity-map"}
HOVER_Q = np.concatenate([[0.0] * 6, [-0.7854] * 3, [0.0, 0.25, 0.0] * 3])


def refused_in_one_line(result: subprocess.CompletedProcess, *words: str) -> str:
    """The refusal line, after checking exit 2, exactly one such line holding every word, and no traceback."""
    assert result.returncode == 2, (result.returncode, result.stderr[-2000:])
    assert "Traceback" not in result.stderr + result.stdout, result.stderr[-3000:]
    lines = [line for line in result.stderr.splitlines() if "refusing to start" in line or "error:" in line
             or line.startswith("fpr-")]
    assert len(lines) == 1, result.stderr[-2000:]
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


def run_node(node: str, *arguments: str, params: Path | None = None) -> subprocess.CompletedProcess:
    ros_args = ["--ros-args", "--params-file", str(params or config_path("params.yaml")), *arguments]
    extra = ["-p", "output:=/tmp/unused-recording"] if node == "recorder" and "output" not in " ".join(arguments) \
        else []
    return subprocess.run([str(NODES[node]), *ros_args, *extra], capture_output=True, text=True, timeout=90)


# ---------------------------------------------------------------------- 1. parameter files rcl cannot read
def unreadable_files(tmp_path: Path) -> dict[str, Path]:
    syntax = tmp_path / "syntax.yaml"
    syntax.write_text("/**:\n  ros__parameters:\n    control: {kp: [1, 2\n")
    mixed = tmp_path / "mixed.yaml"  # valid YAML, refused by rcl's stricter parser
    mixed.write_text("/**:\n  ros__parameters:\n    weights: [1, 'two']\n")
    tab = tmp_path / "tab.yaml"
    tab.write_text("/**:\n\tros__parameters: {}\n")
    return {"syntax error": syntax, "missing file": tmp_path / "nope.yaml", "a folder": tmp_path,
            "list of mixed types": mixed, "tab indentation": tab}


@pytest.mark.parametrize("case", ["syntax error", "missing file", "a folder", "list of mixed types",
                                  "tab indentation"])
@pytest.mark.parametrize("node", sorted(NODES))
def test_every_node_refuses_a_parameter_file_it_cannot_read_in_one_line(tmp_path, node, case):
    path = unreadable_files(tmp_path)[case]
    result = subprocess.run([str(NODES[node]), "--ros-args", "--params-file", str(path)], capture_output=True,
                            text=True, timeout=90)
    refused_in_one_line(result, str(path))


# ---------------------------------------------------------------------- 2. unknown keys
def params_with(tmp_path: Path, change) -> Path:
    document = yaml.safe_load(config_path("params.yaml").read_text())
    change(document)
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


SHARED_TYPOS = {
    "control.feedbak_smoothing_s": lambda d: d["/**"]["ros__parameters"]["control"].__setitem__(
        "feedbak_smoothing_s", 0.0),
    "drone.max_thrust_N": lambda d: d["/**"]["ros__parameters"]["drone"].__setitem__("max_thrust_N", 10.0),
}


@pytest.mark.parametrize("typo", sorted(SHARED_TYPOS))
@pytest.mark.parametrize("node", sorted(NODES))
def test_every_node_refuses_an_unknown_key_in_the_shared_block(tmp_path, node, typo):
    result = run_node(node, params=params_with(tmp_path, SHARED_TYPOS[typo]))
    refused_in_one_line(result, f"'{typo}'")


@pytest.mark.parametrize("node, arguments, key, closest", [
    ("simulator", ["-p", "comand_timeout_s:=2.0"], "comand_timeout_s", "command_timeout_s"),
    ("simulator", ["-p", "sed:=3"], "sed", "seed"),
    ("passive_controller", ["-p", "mision_file:=none"], "mision_file", "mission_file"),
    ("attitude_controller", ["-p", "drone_indx:=2"], "drone_indx", "drone_index"),
    ("state_estimator", ["-p", "platform_topik:=/x"], "platform_topik", "platform_topic"),
    ("recorder", ["-p", "output:=/tmp/unused", "-p", "match_timeout:=1.0"], "match_timeout", "match_timeout_s"),
])
def test_a_misspelt_own_parameter_is_refused_naming_the_closest(node, arguments, key, closest):
    refused_in_one_line(run_node(node, *arguments), f"'{key}'", f"did you mean '{closest}'")


def test_a_misspelt_key_in_a_node_section_of_the_file_is_refused(tmp_path):
    path = params_with(tmp_path, lambda d: d.__setitem__("simulator", {"ros__parameters": {"lockstp": False}}))
    refused_in_one_line(run_node("simulator", params=path), "'lockstp'", "did you mean 'lockstep'")


# ---------------------------------------------------------------------- 3 and 4. command lines and missions
def write_mission(tmp_path: Path, segments) -> Path:
    path = tmp_path / "mission.yaml"
    path.write_text(yaml.safe_dump({"mission": {"start": [0.0] * 6 + [-0.7854] * 3, "segments": segments}}))
    return path


@pytest.mark.parametrize("cli, arguments, words", [
    ("fpr-paper-sim", ["--duration", "inf"], "--duration"),
    ("fpr-paper-sim", ["--duration", "nan"], "--duration"),
    ("fpr-paper-sim", ["--duration", "1e15"], "longest run"),
    ("fpr-paper-sim", ["--duration", "-2"], "--duration"),
    ("fpr-paper-sim", ["--seed", "-1"], "--seed"),
    ("fpr-paper-sim", ["--seed", "1e3"], "--seed"),
    ("fpr-paper-sim", ["--out", "{file}/sub"], "--out"),
    ("fpr-paper-sim", ["--plant-params", "{tmp}/nope.yaml"], "--plant-params"),
    ("fpr-demo", ["--duration", "inf"], "--duration"),
    ("fpr-demo", ["--seed", "-5"], "--seed"),
    ("fpr-demo", ["--out", "{file}/sub"], "--out"),
    ("fpr-launch", ["--duration", "1e300"], "longest run"),
    ("fpr-launch", ["--seed", "-1"], "--seed"),
    ("fpr-launch", ["--max-steps", "-1"], "--max-steps"),
    ("fpr-launch", ["--shutdown-timeout", "inf"], "--shutdown-timeout"),
    ("fpr-launch", ["--record", "{file}/bag"], "--record"),
    ("fpr-singularity-map", ["--threshold", "nan"], "--threshold"),
    ("fpr-singularity-map", ["--out", "{file}/map.png"], "--out"),
])
def test_every_cli_checks_its_options_before_any_work(tmp_path, cli, arguments, words):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    arguments = [a.format(file=blocker, tmp=tmp_path) for a in arguments]
    started = time.monotonic()
    result = subprocess.run([str(CLIS[cli]), *arguments], capture_output=True, text=True, timeout=120)
    refused_in_one_line(result, words)
    assert "simulated" not in result.stdout  # refused before the run, not after it
    assert time.monotonic() - started < 60


@pytest.mark.parametrize("segments, words", [
    ([], "no segments"),
    ([{"to": {"x": 0.1}, "duration": 1e-6}], "shorter than one control step"),
    ([{"to": {"x": 0.1}, "duration": 1e9}], "longer than the 600 s"),
    ([{"to": {"x": 0.1}, "duration": 400.0}, {"to": {"x": 0.0}, "duration": 400.0}], "longer than the 600 s"),
])
def test_paper_sim_refuses_a_mission_that_cannot_be_flown_in_one_line(tmp_path, segments, words):
    result = subprocess.run([str(CLIS["fpr-paper-sim"]), "--mission", str(write_mission(tmp_path, segments)),
                             "--out", str(tmp_path / "out"), "--no-plots"], capture_output=True, text=True,
                            timeout=120)
    refused_in_one_line(result, words)


def test_simulator_refuses_a_negative_seed_in_one_line():
    refused_in_one_line(run_node("simulator", "-p", "seed:=-1"), "'seed'")


# ---------------------------------------------------------------------- 5. lockstep against lying peers
def diagnostics_of(node, name: str) -> dict:
    from diagnostic_msgs.msg import DiagnosticArray

    latest = {}
    node.create_subscription(DiagnosticArray, "/diagnostics", lambda message: latest.update(
        {s.name: dict((v.key, v.value) for v in s.values) for s in message.status if s.name == name}), 10)
    return latest


def answers_once_matched(node, send_first, answered: list) -> bool:
    """Send the first message until its answer comes back (both ways matched; a resend is a repeat)."""
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        send_first()
        if spin_until(node, lambda: 0 in answered, 0.5):
            return True
    return False


def forged_free(answered: list, end: int) -> bool:
    """After the first answer (and its repeats), the answers are exactly steps 1..end-1: none to a forged step."""
    return answered[answered.count(0):] == list(range(1, end))


def robot_state(step: int, q=HOVER_Q):
    from fpr_msgs.msg import RobotState

    message = RobotState(step=step)
    message.q = np.asarray(q, dtype=float)
    return message


def test_passive_controller_drops_forged_steps_and_follows_a_restarted_simulator(ros_node):
    from fpr_msgs.msg import AttitudeSetpoint, RobotState

    from fpr_control.interface.ros_interface import CONTROL_QOS, STATE_TOPIC, drone_topic

    process = start("passive_controller", "-p", f"mission_file:={config_path('mission_short.yaml')}")
    try:
        answered = []
        ros_node.create_subscription(AttitudeSetpoint, drone_topic(1, "setpoint"),
                                     lambda m: answered.append(m.step), CONTROL_QOS)
        status = diagnostics_of(ros_node, "fpr passive controller")
        publisher = ros_node.create_publisher(RobotState, STATE_TOPIC, CONTROL_QOS)
        assert spin_until(ros_node, lambda: publisher.get_subscription_count() > 0, 30)
        assert answers_once_matched(ros_node, lambda: publisher.publish(robot_state(0)), answered)
        step = 1
        for forged in (10**9, 2**63, 6 + 1001, 3):  # far ahead, the largest, one beyond the bound (last: 6), behind
            publisher.publish(robot_state(forged))
            for _ in range(3):  # paced: a burst beyond the queue depth (10) would lose messages
                publisher.publish(robot_state(step))
                assert spin_until(ros_node, lambda: step in answered, 10), (step, answered)
                step += 1
        assert forged_free(answered, step)
        # The simulator restarts: its step 0, announced twice, then 1, 2.
        for restarted in (0, 0, 1, 2):
            publisher.publish(robot_state(restarted))
            spin_until(ros_node, lambda: False, 0.1)
        assert spin_until(ros_node, lambda: answered[-3:] == [0, 1, 2], 10), answered
        assert spin_until(ros_node, lambda: "fpr passive controller" in status and
                          int(status["fpr passive controller"]["resynchronisations"]) == 1 and
                          int(status["fpr passive controller"]["states_out_of_sequence"]) >= 5, 5), status
        assert status["fpr passive controller"]["mission_state"] == "holding"
        assert process.poll() is None
    finally:
        output = stop(process)
    assert "Traceback" not in output and "restarted or was reset" in output


def test_attitude_controller_drops_a_forged_setpoint_and_follows_a_restarted_simulator(ros_node):
    from fpr_msgs.msg import AttitudeSetpoint, DroneCommand

    from fpr_control.interface.ros_interface import CONTROL_QOS, drone_topic

    process = start("attitude_controller", "-r", "__ns:=/drone2", "-p", "drone_index:=2")
    try:
        answered = []
        ros_node.create_subscription(DroneCommand, drone_topic(2, "command"), lambda m: answered.append(m.step),
                                     CONTROL_QOS)
        status = diagnostics_of(ros_node, "fpr attitude controller 2")
        setpoints = ros_node.create_publisher(AttitudeSetpoint, drone_topic(2, "setpoint"), CONTROL_QOS)
        assert spin_until(ros_node, lambda: setpoints.get_subscription_count() > 0, 30)

        def send(step: int) -> None:
            setpoint = AttitudeSetpoint(drone_index=2, step=step)
            setpoint.thrust_world.z = 23.9
            setpoints.publish(setpoint)

        assert answers_once_matched(ros_node, lambda: send(0), answered)
        step = 1
        for forged in (10**12, 2**64 - 1, 4 + 1001):  # the last: one beyond the bound (last setpoint: 4)
            setpoint = AttitudeSetpoint(drone_index=2, step=forged)
            setpoint.thrust_world.z = 60.0
            setpoints.publish(setpoint)
            for _ in range(2):
                send(step)
                assert spin_until(ros_node, lambda: step in answered, 10), (step, answered)
                step += 1
        assert forged_free(answered, step)
        send(0)  # a restarted simulator's first step: the passive controller announces it twice
        spin_until(ros_node, lambda: False, 0.1)
        send(0)
        assert spin_until(ros_node, lambda: answered[-1] == 0, 10), answered
        send(1)
        assert spin_until(ros_node, lambda: answered[-2:] == [0, 1], 10), answered
        assert spin_until(ros_node, lambda: "fpr attitude controller 2" in status and
                          int(status["fpr attitude controller 2"]["resynchronisations"]) == 1 and
                          int(status["fpr attitude controller 2"]["setpoints_out_of_sequence"]) >= 3, 5), status
        assert process.poll() is None
    finally:
        output = stop(process)
    assert "Traceback" not in output


def test_attitude_controllers_runs_three_namespaced_nodes_each_configured_by_its_own_section(ros_node, tmp_path):
    from fpr_msgs.msg import AttitudeSetpoint, DroneCommand

    from fpr_control.interface.ros_interface import CONTROL_QOS, drone_topic

    params = params_with(tmp_path, lambda d: d.__setitem__(
        "/drone3/attitude_controller", {"ros__parameters": {"control": {"smc_ks": 12.5}}}))
    process = subprocess.Popen([str(NODES["attitude_controllers"]), "--ros-args", "--params-file", str(params)],
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        steps, indices = {i: [] for i in (1, 2, 3)}, {i: set() for i in (1, 2, 3)}
        for i in (1, 2, 3):
            ros_node.create_subscription(DroneCommand, drone_topic(i, "command"), lambda m, i=i: (
                steps[i].append(m.step), indices[i].add(m.drone_index)), CONTROL_QOS)
        names = {i: f"fpr attitude controller {i}" for i in (1, 2, 3)}
        status = {i: diagnostics_of(ros_node, names[i]) for i in (1, 2, 3)}
        setpoints = {i: ros_node.create_publisher(AttitudeSetpoint, drone_topic(i, "setpoint"), CONTROL_QOS)
                     for i in (1, 2, 3)}
        assert spin_until(ros_node, lambda: all(p.get_subscription_count() > 0 for p in setpoints.values()), 30)

        def send(topic_index: int, drone_index: int, step: int) -> None:
            setpoint = AttitudeSetpoint(drone_index=drone_index, step=step)
            setpoint.thrust_world.z = 23.9
            setpoints[topic_index].publish(setpoint)

        for i in (1, 2, 3):
            assert answers_once_matched(ros_node, lambda i=i: send(i, i, 0), steps[i]), steps
        assert indices == {1: {1}, 2: {2}, 3: {3}}  # each node answers in its own namespace as its own drone
        send(2, 1, 1)  # drone 1's setpoint on drone 2's topic: refused, not answered
        assert spin_until(ros_node, lambda: all(names[i] in status[i] for i in (1, 2, 3)) and
                          int(status[2][names[2]]["rejected_inputs"]) >= 1, 10), status
        assert 1 not in steps[2] and indices[2] == {2}
        gains = {i: status[i][names[i]]["gains"] for i in (1, 2, 3)}
        assert "smc_ks=12.5" in gains[3] and "smc_ks=10 " in gains[1] and "smc_ks=10 " in gains[2], gains
        assert process.poll() is None
    finally:
        output = stop(process)
    assert "Traceback" not in output


def stack_without(labels=()):
    """The lockstep stack on the short mission without the nodes labelled `labels`; (stack, log, every spec)."""
    from fpr_bringup.launch_stack import Stack
    from fpr_bringup.stack import StackOptions

    log = io.StringIO()
    specs = StackOptions(log_level="warn", mission=str(config_path("mission_short.yaml"))).nodes()
    nodes = [spec for spec in specs if spec.label not in labels]
    return Stack(nodes, output=log, announce=log, monitor=False), log, {s.label: s for s in specs}


@pytest.mark.timeout(300)
def test_a_second_simulator_is_refused_and_a_restarted_one_resumes_the_loop(ros_node):
    from fpr_msgs.msg import RobotState

    from fpr_control.interface.ros_interface import CONTROL_QOS, TRUTH_TOPIC

    steps = []
    ros_node.create_subscription(RobotState, TRUTH_TOPIC, lambda m: steps.append(m.step), CONTROL_QOS)
    stack, log, specs = stack_without(("simulator",))
    # peer_check_s 3: on a loaded machine discovery can take longer than the default 1 s
    command = [str(NODES["simulator"]), *specs["simulator"].ros_args(), "-p", "peer_check_s:=3.0"]
    with stack:
        simulator = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            assert spin_until(ros_node, lambda: steps and max(steps) > 1000, 120), log.getvalue()[-2000:]
            second = subprocess.run(command, capture_output=True, text=True, timeout=90)
            refused_in_one_line(second, "already publish", "/fpr/state", "one simulator per domain")
            assert max(steps) > 1000 and simulator.poll() is None
        finally:
            os.kill(simulator.pid, signal.SIGKILL)
            simulator.wait(timeout=10)
        spin_until(ros_node, lambda: False, 1.0)  # take what the killed simulator left in the queue
        old_last = max(steps)
        steps.clear()
        restarted = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            # The controllers held steps above 1000; the new simulator starts at 0, and the loop runs on. (Its
            # first steps may go out before this probe's subscription matches it: what counts is a count below
            # the old one.)
            assert spin_until(ros_node, lambda: steps and max(steps) > 300, 120), log.getvalue()[-2000:]
            assert min(steps) < old_last, (steps[:5], old_last)
        finally:
            stop(restarted)
        assert not stack.check(), stack.dead


# ---------------------------------------------------------------------- 6. resets
@pytest.mark.timeout(300)
def test_an_implausible_reset_is_refused_and_a_valid_one_resumes_the_loop(ros_node):
    from fpr_msgs.msg import RobotState
    from fpr_msgs.srv import ResetSimulation

    from fpr_control.interface.ros_interface import CONTROL_QOS, RESET_SERVICE, TRUTH_TOPIC
    from fpr_control.interface.state_limits import state_violation

    truths = []
    ros_node.create_subscription(RobotState, TRUTH_TOPIC, truths.append, CONTROL_QOS)
    status = diagnostics_of(ros_node, "fpr passive controller")
    stack, log, _ = stack_without()
    with stack:
        client = ros_node.create_client(ResetSimulation, RESET_SERVICE)
        assert client.wait_for_service(timeout_sec=60), log.getvalue()[-2000:]
        assert spin_until(ros_node, lambda: truths and truths[-1].step > 100, 120), log.getvalue()[-2000:]
        hover = np.concatenate([[0.0] * 6, [-0.7854] * 3, [0.0] * 9])
        for index, value, words in (
            (27, 1e5, "phi1_dot = 100000"),
            (21, -1e5, "phi_p_dot"),
            (18, 1e3, "x_dot"),
            (2, 5e3, "z = 5000"),
            (4, np.pi / 2, "theta_p"),
            (6, -1.7, "q1"),
            (13, 2.0, "theta2"),
        ):
            state = np.concatenate([hover, np.zeros(18)])
            state[index] = value
            answer = spin_future(ros_node, client.call_async(ResetSimulation.Request(
                q=state[:18], q_dot=state[18:], use_initial=False)), 30)
            assert not answer.success and answer.message.startswith("reset refused: implausible state") \
                and words in answer.message, answer.message
        target = hover.copy()
        target[:3] = (0.2, -0.1, 0.3)
        accepted = spin_future(ros_node, client.call_async(ResetSimulation.Request(
            q=target, q_dot=np.zeros(18), use_initial=False)), 30)
        assert accepted.success, accepted.message
        reset_step = int(re.search(r"step (\d+)", accepted.message).group(1))
        assert spin_until(ros_node, lambda: truths[-1].step > reset_step + 200, 120), log.getvalue()[-2000:]
        first_after = next(t for t in truths if t.step >= reset_step)
        np.testing.assert_allclose(first_after.q, target, atol=1e-9)
        assert all(state_violation(t.q, t.q_dot) is None for t in truths)
        assert spin_until(ros_node, lambda: "fpr passive controller" in status and
                          int(status["fpr passive controller"]["resynchronisations"]) >= 1, 5), status
        assert not stack.check(), stack.dead


# ---------------------------------------------------------------------- 3 and 8. goals
@pytest.mark.timeout(300)
def test_the_mission_action_refuses_goals_that_cannot_be_flown_or_start_away_from_the_robot(ros_node):
    from fpr_msgs.action import RunMission
    from fpr_msgs.msg import RobotState
    from rclpy.action import ActionClient

    from fpr_control.interface.ros_interface import CONTROL_QOS, MISSION_ACTION, STATE_TOPIC

    from fpr_bringup.launch_stack import Stack
    from fpr_bringup.stack import StackOptions

    log = io.StringIO()
    nodes = [spec if spec.label != "passive_controller" else
             type(spec)(**{**spec.__dict__, "parameters": spec.parameters + (("mission_file", "none"),)})
             for spec in StackOptions(log_level="warn", layout="separate").nodes()]  # the passive controller's own
    states = []
    ros_node.create_subscription(RobotState, STATE_TOPIC, lambda m: states.append(m.step), CONTROL_QOS)
    with Stack(nodes, output=log, announce=log, monitor=False) as stack:
        client = ActionClient(ros_node, RunMission, MISSION_ACTION)
        assert client.wait_for_server(timeout_sec=60), log.getvalue()[-2000:]
        assert spin_until(ros_node, lambda: len(states) > 10, 120), log.getvalue()[-2000:]
        start = [0.0] * 6 + [-0.7854] * 3
        waypoint = [0.05, 0.0, 0.02, 0.0, 0.0, 0.0] + [-0.7854] * 3

        def outcome(goal):
            handle = spin_future(ros_node, client.send_goal_async(goal), 30)
            return spin_future(ros_node, handle.get_result_async(), 120).result

        far_x = list(start)
        far_x[0] = 2.0
        far_q1 = list(start)
        far_q1[6] = -0.2854
        for goal, words in (
                (RunMission.Goal(start=far_x, waypoints=waypoint, durations=[1.5]), "from the measured configuration "
                 "in x, beyond goal_start_tolerance 0.05"),
                (RunMission.Goal(start=far_q1, waypoints=waypoint, durations=[1.5]), "in q1"),
                (RunMission.Goal(use_current_start=True, waypoints=[], durations=[]), "no segments"),
                (RunMission.Goal(use_current_start=True, waypoints=waypoint, durations=[1e-6]),
                 "shorter than one control step"),
                (RunMission.Goal(use_current_start=True, waypoints=waypoint, durations=[1e7]), "longer than"),
                (RunMission.Goal(use_current_start=True, waypoints=waypoint * 2, durations=[300.0, 301.0]),
                 "longer than")):
            result = outcome(goal)
            assert not result.success and result.message.startswith("mission rejected:") and words in \
                result.message, result.message
        result = outcome(RunMission.Goal(use_current_start=True, waypoints=waypoint, durations=[0.5]))
        assert result.success, result.message
        assert not stack.check(), stack.dead

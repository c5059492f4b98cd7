"""Fault injection against the real node processes: bad parameter files, bad messages, a dead controller in lockstep.

Each case drives the executables that `ros2 run` would start and asserts the documented outcome
(docs/failure_behaviour.md).
"""
import io
import os
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from ros_probe import NODE_EXECUTABLES, spin_until
from ros_probe import start_node as start, stop_node as stop
import yaml

from fpr_control.common.config_files import config_path

pytestmark = [pytest.mark.ros, pytest.mark.faults]

EXECUTABLES = {name: NODE_EXECUTABLES[name] for name in ("simulator", "passive_controller", "attitude_controller")}


def params_with(tmp_path: Path, change) -> Path:
    document = yaml.safe_load(config_path("params.yaml").read_text())
    change(document["/**"]["ros__parameters"])
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(document))
    return path


BAD_FILES = {
    "negative drone mass": (lambda p: p["drone"].__setitem__("mass", -1.5), "drone.mass"),
    "leg shorter than the platform radius": (lambda p: p["geometry"].__setitem__("leg_length", 0.05),
                                             "geometry.leg_length"),
    "gain of the wrong sign": (lambda p: p["control"].__setitem__("kp", -4.0), "control.kp"),
    "wrong type": (lambda p: p["control"].__setitem__("smc_lambda", "fifteen"), "control.smc_lambda"),
    "missing key": (lambda p: p["control"].pop("kd"), "control.kd"),
}


@pytest.mark.parametrize("case", sorted(BAD_FILES))
@pytest.mark.parametrize("node", sorted(EXECUTABLES))
def test_every_node_refuses_a_bad_parameter_file_naming_the_key(tmp_path, node, case):
    change, key = BAD_FILES[case]
    path = params_with(tmp_path, change)
    result = subprocess.run([str(EXECUTABLES[node]), "--ros-args", "--params-file", str(path)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr[-2000:]
    lines = [line for line in result.stderr.splitlines() if "refusing to start" in line]
    assert len(lines) == 1 and key in lines[0], result.stderr[-2000:]
    assert "Traceback" not in result.stderr


@pytest.mark.timeout(90)
def test_a_float_parameter_takes_an_integer_and_refuses_a_word_in_one_line():
    """`-p command_timeout_s:=2` is what users type: it means 2.0, not a crash on rclpy's type check."""
    process = start("simulator", "-p", "command_timeout_s:=2", "-p", "lockstep:=true")
    try:
        deadline = time.monotonic() + 60
        lines = []
        while time.monotonic() < deadline and process.poll() is None:
            lines.append(process.stdout.readline())
            if "simulator ready" in lines[-1]:
                break
    finally:
        output = "".join(lines) + stop(process)
    assert "simulator ready" in output and "Traceback" not in output, output
    result = subprocess.run([str(EXECUTABLES["simulator"]), "--ros-args", "--params-file",
                             str(config_path("params.yaml")), "-p", "command_timeout_s:=two"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr[-2000:]
    assert result.stderr.strip().splitlines()[-1] == ("SimulatorNode: refusing to start: parameter "
                                                      "'command_timeout_s' = 'two' refused: expected a number in "
                                                      "[0.01, 60.0]"), result.stderr[-2000:]


HUNG_TEARDOWN_NODE = """
import sys, time
from rclpy.node import Node
from fpr_control.interface.ros_interface import run_node

class HungTeardown(Node):
    def __init__(self):
        super().__init__("hung_teardown")
        print("ready", flush=True)

    def destroy_node(self):
        time.sleep(60.0)  # a teardown that never finishes, as rclpy's has been seen to

sys.exit(run_node(HungTeardown))
"""


@pytest.mark.timeout(90)
def test_a_node_whose_teardown_hangs_exits_soon_after_sigint_showing_where():
    import sys

    from fpr_control.interface.ros_interface import SHUTDOWN_GRACE_S

    process = subprocess.Popen([sys.executable, "-c", HUNG_TEARDOWN_NODE], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    try:
        assert process.stdout.readline().strip() == "ready", process.stderr.read()
        time.sleep(0.5)
        signalled = time.monotonic()
        process.send_signal(signal.SIGINT)
        code = process.wait(timeout=SHUTDOWN_GRACE_S + 20.0)
        took = time.monotonic() - signalled
    finally:
        if process.poll() is None:
            process.kill()
    assert code == 1  # faulthandler's exit: no clean teardown
    assert SHUTDOWN_GRACE_S <= took < SHUTDOWN_GRACE_S + 10.0
    error = process.stderr.read()
    assert error.startswith("Timeout (0:00:0") and "in destroy_node" in error, error  # where it hung


def diagnostics_of(node, name: str):
    from diagnostic_msgs.msg import DiagnosticArray

    latest = {}
    node.create_subscription(DiagnosticArray, "/diagnostics",
                             lambda message: latest.update({s.name: s for s in message.status if s.name == name}),
                             10)
    return latest


def test_attitude_controller_rejects_nan_and_keeps_answering(ros_node):
    from fpr_msgs.msg import AttitudeSetpoint, DroneCommand

    from fpr_control.interface.ros_interface import CONTROL_QOS, drone_topic

    process = start("attitude_controller", "-p", "drone_index:=1")
    try:
        commands = []
        ros_node.create_subscription(DroneCommand, drone_topic(1, "command"), commands.append, CONTROL_QOS)
        status = diagnostics_of(ros_node, "fpr attitude controller 1")
        setpoint_publisher = ros_node.create_publisher(AttitudeSetpoint, drone_topic(1, "setpoint"), CONTROL_QOS)
        assert spin_until(ros_node, lambda: setpoint_publisher.get_subscription_count() > 0
                          and ros_node.count_publishers(drone_topic(1, "command")) > 0, 20)
        time.sleep(0.5)
        bad_measurement = AttitudeSetpoint(drone_index=1, step=1)
        bad_measurement.thrust_world.z = 20.0
        bad_measurement.measured_eta = [float("nan"), 0.0, 0.0]
        bad_setpoint = AttitudeSetpoint(drone_index=1, step=1)
        bad_setpoint.thrust_world.z = float("inf")
        setpoint_publisher.publish(bad_measurement)
        setpoint_publisher.publish(bad_setpoint)
        good_setpoint = AttitudeSetpoint(drone_index=1, step=2)
        good_setpoint.thrust_world.z = 20.0
        setpoint_publisher.publish(good_setpoint)
        assert spin_until(ros_node, lambda: any(c.step == 2 for c in commands), 10), "no answer to a valid step"
        assert not any(c.step == 1 for c in commands)
        answer = next(c for c in commands if c.step == 2)
        assert np.isfinite(answer.thrust) and abs(answer.thrust - 20.0) < 1e-9  # level drone: u1 = z . t
        assert spin_until(ros_node, lambda: "fpr attitude controller 1" in status and
                          int(dict((v.key, v.value) for v in status["fpr attitude controller 1"].values)
                              ["rejected_inputs"]) >= 2, 5)
        assert process.poll() is None
    finally:
        output = stop(process)
    assert "Traceback" not in output


def test_passive_controller_rejects_a_malformed_state_and_keeps_answering(ros_node):
    from fpr_msgs.msg import AttitudeSetpoint, RobotState

    from fpr_control.interface.ros_interface import CONTROL_QOS, STATE_TOPIC, drone_topic

    process = start("passive_controller", "-p", f"mission_file:={config_path('mission_short.yaml')}")
    try:
        setpoints = []
        ros_node.create_subscription(AttitudeSetpoint, drone_topic(1, "setpoint"), setpoints.append, CONTROL_QOS)
        status = diagnostics_of(ros_node, "fpr passive controller")
        publisher = ros_node.create_publisher(RobotState, STATE_TOPIC, CONTROL_QOS)
        assert spin_until(ros_node, lambda: publisher.get_subscription_count() > 0, 20)
        time.sleep(0.5)
        start_q = np.concatenate([[0.0] * 6, [-0.7854] * 3, [0.0, 0.25, 0.0] * 3])
        bad = RobotState(step=0)
        bad.q = start_q.copy()
        bad.q[4] = float("nan")
        publisher.publish(bad)
        huge = RobotState(step=1)
        huge.q = start_q.copy()
        huge.q_dot = np.full(18, 1e9)
        publisher.publish(huge)
        good = RobotState(step=2)
        good.q = start_q
        publisher.publish(good)
        assert spin_until(ros_node, lambda: any(s.step == 2 for s in setpoints), 10), "no answer to a valid state"
        assert not any(s.step in (0, 1) for s in setpoints)
        answer = next(s for s in setpoints if s.step == 2)
        assert np.all(np.isfinite(answer.eta)) and 0.0 < answer.thrust_world.z < 60.0
        assert spin_until(ros_node, lambda: "fpr passive controller" in status and
                          int(dict((v.key, v.value) for v in status["fpr passive controller"].values)
                              ["rejected_inputs"]) >= 2, 5)
        assert process.poll() is None
    finally:
        output = stop(process)
    assert "Traceback" not in output


def test_simulator_never_integrates_a_nan_command(ros_node):
    from fpr_msgs.msg import AttitudeSetpoint, DroneCommand, RobotState

    from fpr_control.interface.ros_interface import CONTROL_QOS, TRUTH_TOPIC, drone_topic

    process = start("simulator", "-p", "command_timeout_s:=0.3", "-p", "truth_every_steps:=1")
    try:
        truths = []
        ros_node.create_subscription(RobotState, TRUTH_TOPIC, truths.append, CONTROL_QOS)
        status = diagnostics_of(ros_node, "fpr simulator")
        # Stand in for the controllers so that the simulator starts its lockstep.
        ros_node.create_subscription(RobotState, "/fpr/state", lambda m: None, CONTROL_QOS)
        for index in (1, 2, 3):  # the simulator starts once the critical path is connected
            ros_node.create_subscription(AttitudeSetpoint, drone_topic(index, "setpoint"), lambda m: None,
                                         CONTROL_QOS)
        publishers = [ros_node.create_publisher(DroneCommand, drone_topic(i, "command"), CONTROL_QOS)
                      for i in (1, 2, 3)]
        assert spin_until(ros_node, lambda: len(truths) > 0, 30), "the simulator did not start"
        for index, publisher in enumerate(publishers, start=1):
            publisher.publish(DroneCommand(drone_index=index, step=0, thrust=float("nan")))
        assert spin_until(ros_node, lambda: "fpr simulator" in status and status["fpr simulator"].level == b"\x02",
                          10), "the stall was not reported as an error"
        assert all(message.step == 0 for message in truths)  # never advanced on NaN
        first = truths[0]
        assert np.array_equal(truths[-1].q, first.q) and np.array_equal(truths[-1].q_dot, first.q_dot)
        values = dict((v.key, v.value) for v in status["fpr simulator"].values)
        assert int(values["rejected_inputs"]) >= 3 and "no command" in status["fpr simulator"].message
        assert process.poll() is None
    finally:
        output = stop(process)
    assert "Traceback" not in output


def test_a_lost_and_a_late_command_are_recovered_quietly_by_the_re_send(ros_node):
    """A peer that drops one answer, then delays another below command_timeout_s: the simulator re-sends the state
    after resend_after_s, the loop goes on, and nothing is reported as an error (the start-up handshake's path)."""
    from fpr_msgs.msg import AttitudeSetpoint, DroneCommand, RobotState

    from fpr_control.interface.ros_interface import CONTROL_QOS, STATE_TOPIC, drone_topic

    lost_step, late_step, late_s = 20, 40, 0.4  # command_timeout_s 1 s, resend_after_s 0.1 s (the defaults)
    process = start("simulator", "-p", "lockstep:=true")
    try:
        publishers = [ros_node.create_publisher(DroneCommand, drone_topic(i, "command"), CONTROL_QOS)
                      for i in (1, 2, 3)]
        for index in (1, 2, 3):  # the simulator starts once the critical path is connected
            ros_node.create_subscription(AttitudeSetpoint, drone_topic(index, "setpoint"), lambda m: None,
                                         CONTROL_QOS)
        seen, late, answered_at = [], [], {}
        status = diagnostics_of(ros_node, "fpr simulator")

        def answer(step: int, drones=(1, 2, 3)) -> None:
            for index in drones:  # no thrust, no torque: the robot falls for the few tens of ms of this test
                publishers[index - 1].publish(DroneCommand(drone_index=index, step=step))

        def on_state(message: RobotState) -> None:
            seen.append(message.step)
            first = seen.count(message.step) == 1
            if message.step == lost_step and first:
                answer(message.step, (1, 3))  # drone 2's command is lost
            elif message.step == late_step and first:
                answer(message.step, (1, 2))
                late.append((time.monotonic() + late_s, message.step))  # drone 3 answers late, once
            elif message.step != late_step:
                answer(message.step)
            answered_at.setdefault(message.step, time.monotonic())

        def answer_late() -> None:
            if late and time.monotonic() >= late[0][0]:
                answer(late.pop()[1], (3,))

        ros_node.create_subscription(RobotState, STATE_TOPIC, on_state, CONTROL_QOS)
        ros_node.create_timer(0.02, answer_late)
        assert spin_until(ros_node, lambda: seen and max(seen) >= 60, 60), seen[-20:]
        assert seen.count(lost_step) >= 2 and seen.count(late_step) >= 2  # re-sent, not skipped
        assert 0.08 < answered_at[lost_step + 1] - answered_at[lost_step] < 0.9  # one quiet re-send, no timeout
        assert late_s - 0.05 < answered_at[late_step + 1] - answered_at[late_step] < 0.9
        assert spin_until(ros_node, lambda: "fpr simulator" in status and int(dict(
            (v.key, v.value) for v in status["fpr simulator"].values)["states_re_sent"]) >= 2, 10), status
        assert status["fpr simulator"].level != b"\x02"  # no error on the simulator's diagnostics
        assert process.poll() is None
    finally:
        output = stop(process)
    assert "Traceback" not in output and "[ERROR]" not in output, output[-3000:]


def test_dead_controller_is_reported_and_a_restarted_one_resumes(tmp_path, ros_node):
    from fpr_msgs.msg import RobotState

    from fpr_bringup.launch_stack import Stack
    from fpr_bringup.stack import StackOptions
    from fpr_control.interface.ros_interface import CONTROL_QOS, TRUTH_TOPIC

    steps = []
    ros_node.create_subscription(RobotState, TRUTH_TOPIC, lambda m: steps.append(m.step), CONTROL_QOS)
    status = diagnostics_of(ros_node, "fpr simulator")
    log = io.StringIO()
    options = StackOptions(mission=str(config_path("mission_short.yaml")), log_level="warn", layout="separate")
    nodes = [spec for spec in options.nodes() if spec.label != "drone2/attitude_controller"]
    drone2 = next(spec for spec in options.nodes() if spec.label == "drone2/attitude_controller")
    command = [str(EXECUTABLES["attitude_controller"]), *drone2.ros_args()]
    with Stack(nodes, output=log, announce=log, monitor=False):
        controller = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        assert spin_until(ros_node, lambda: steps and max(steps) > 100, 120), log.getvalue()[-2000:]
        os.kill(controller.pid, signal.SIGKILL)
        controller.wait(timeout=10)
        killed_at = time.monotonic()
        assert spin_until(ros_node, lambda: "fpr simulator" in status and status["fpr simulator"].level == b"\x02"
                          and "[2]" in status["fpr simulator"].message, 10), "the dead controller was not reported"
        assert time.monotonic() - killed_at < 4.0  # command_timeout_s (1 s) + one diagnostics period
        stalled_at = max(steps)
        restarted = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            assert spin_until(ros_node, lambda: max(steps) > stalled_at + 100, 60), "no progress after the restart"
        finally:
            stop(restarted)

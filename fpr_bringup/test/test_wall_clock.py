"""A run whose plant refuses to step ends, as a failure, with the reason (issue 27): free-running and in lockstep.

The plant is driven into a joint stop by a reset to a leg just inside it, moving outward: the
next integration step would leave |q_i| <= pi/2, so the simulator ends the run, and everything
that waits on it learns why: fpr-launch exits 1 naming it, a mission goal in progress is aborted
with it, /fpr/run_failure carries it.
"""
import io
import subprocess
import time

import numpy as np
import pytest
from ros_probe import INSTALL, spin_future, spin_until

from fpr_control.common.config_files import config_path

pytestmark = [pytest.mark.ros, pytest.mark.faults]

FPR_LAUNCH = INSTALL / "fpr_bringup/lib/fpr_bringup/fpr-launch"


def at_a_joint_stop():
    """A plausible state (fpr_control.interface.state_limits) whose leg 1 reaches its stop within one step: q1 0.5 mrad
    inside -pi/2, moving out at 2 rad/s."""
    q = np.concatenate([[0.0] * 6, [-np.pi / 2 + 5e-4, -0.7854, -0.7854], [0.0] * 9])
    q_dot = np.zeros(18)
    q_dot[6] = -2.0
    return q, q_dot


def drive_into_a_joint_stop(ros_node, failures: list) -> float:
    """Reset the simulator to `at_a_joint_stop` (accepted); the time.monotonic() of the answer."""
    from diagnostic_msgs.msg import DiagnosticStatus
    from fpr_msgs.srv import ResetSimulation

    from fpr_control.interface.ros_interface import RESET_SERVICE, RUN_FAILURE_QOS, RUN_FAILURE_TOPIC

    ros_node.create_subscription(DiagnosticStatus, RUN_FAILURE_TOPIC, failures.append, RUN_FAILURE_QOS)
    client = ros_node.create_client(ResetSimulation, RESET_SERVICE)
    assert client.wait_for_service(timeout_sec=60)
    q, q_dot = at_a_joint_stop()
    answer = spin_future(ros_node, client.call_async(ResetSimulation.Request(q=q, q_dot=q_dot, use_initial=False)),
                         30)
    assert answer.success, answer.message
    return time.monotonic()


@pytest.mark.timeout(300)
def test_a_free_running_stack_whose_plant_hits_a_joint_stop_ends_with_the_reason_and_exit_1(ros_node):
    from fpr_msgs.msg import RobotState

    from fpr_control.interface.ros_interface import CONTROL_QOS, STATE_TOPIC

    states, failures = [], []
    ros_node.create_subscription(RobotState, STATE_TOPIC, lambda m: states.append(m.step), CONTROL_QOS)
    launcher = subprocess.Popen([str(FPR_LAUNCH), "--free-running", "--duration", "60", "--log-level", "warn",
                                 "--mission", str(config_path("mission_short.yaml"))],
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert spin_until(ros_node, lambda: len(states) > 200, 120), "no state came"
        reset_at = drive_into_a_joint_stop(ros_node, failures)
        assert spin_until(ros_node, lambda: failures, 5), "no /fpr/run_failure"
        told_after = time.monotonic() - reset_at
        output, _ = launcher.communicate(timeout=60)
        ended_after = time.monotonic() - reset_at
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.communicate()
    reason = failures[0].message
    assert "refused" in reason and "q1" in reason and "outside" in reason, reason
    assert told_after < 1.0, told_after
    assert launcher.returncode == 1, output[-3000:]
    assert "node 'simulator' died with exit code 3" in output and "q1" in output.splitlines()[-1], output[-3000:]
    assert ended_after < 30.0, ended_after   # the stack's teardown included; the launcher never waits for S = 60


@pytest.mark.timeout(300)
def test_in_lockstep_a_plant_that_refuses_to_step_ends_the_run_and_the_mission_action_says_why(ros_node):
    from fpr_msgs.action import RunMission
    from fpr_msgs.msg import RobotState
    from rclpy.action import ActionClient

    from fpr_control.interface.ros_interface import CONTROL_QOS, MISSION_ACTION, STATE_TOPIC

    from fpr_bringup.launch_stack import Stack
    from fpr_bringup.stack import StackOptions

    log = io.StringIO()
    nodes = [spec if spec.label != "passive_controller" else
             type(spec)(**{**spec.__dict__, "parameters": spec.parameters + (("mission_file", "none"),)})
             for spec in StackOptions(log_level="warn", layout="separate").nodes()]
    states, failures = [], []
    ros_node.create_subscription(RobotState, STATE_TOPIC, lambda m: states.append(m.step), CONTROL_QOS)
    with Stack(nodes, output=log, announce=log, monitor=False) as stack:
        client = ActionClient(ros_node, RunMission, MISSION_ACTION)
        assert client.wait_for_server(timeout_sec=60), log.getvalue()[-2000:]
        assert spin_until(ros_node, lambda: len(states) > 10, 120), log.getvalue()[-2000:]
        drive_into_a_joint_stop(ros_node, failures)
        assert spin_until(ros_node, lambda: failures, 5), log.getvalue()[-2000:]
        assert spin_until(ros_node, lambda: stack.check(), 10), log.getvalue()[-2000:]
        assert stack.failure == ("simulator", 3), stack.dead
        goal = RunMission.Goal(use_current_start=True, waypoints=[0.0] * 6 + [-0.7854] * 3, durations=[5.0])
        handle = spin_future(ros_node, client.send_goal_async(goal), 30)
        result = spin_future(ros_node, handle.get_result_async(), 30).result
        assert not result.success and "the run has ended" in result.message and "q1" in result.message, \
            result.message

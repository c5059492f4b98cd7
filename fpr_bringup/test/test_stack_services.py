"""The stack's interfaces end to end: the RunMission action (refused with the reason, flown with feedback and
an error summary), the reset service, and the free-running mode."""
import io
import re
import time

import numpy as np
import pytest
from ros_probe import spin_future, spin_until

pytestmark = [pytest.mark.ros, pytest.mark.slow]


def start_stack(**options):
    from fpr_bringup.launch_stack import Stack
    from fpr_bringup.stack import StackOptions

    log = io.StringIO()
    overrides = options.pop("passive", None)
    stack = {"layout": "separate", **options.pop("stack", {})} if overrides else options.pop("stack", {})
    nodes = StackOptions(log_level="warn", **stack).nodes()  # separate: the passive controller's own process
    if overrides:
        nodes = [spec if spec.label != "passive_controller" else
                 type(spec)(**{**spec.__dict__, "parameters": spec.parameters + tuple(overrides.items())})
                 for spec in nodes]
    assert not overrides or any(spec.label == "passive_controller" for spec in nodes)
    return Stack(nodes, output=log, announce=log, monitor=False), log


def test_mission_action_refuses_a_singular_goal_and_flies_a_valid_one(ros_node):
    from fpr_msgs.action import RunMission
    from fpr_msgs.msg import RobotState
    from rclpy.action import ActionClient

    from fpr_control.interface.ros_interface import CONTROL_QOS, MISSION_ACTION, STATE_TOPIC

    states = []
    ros_node.create_subscription(RobotState, STATE_TOPIC, states.append, CONTROL_QOS)
    stack, log = start_stack(passive={"mission_file": "none"})
    with stack:
        client = ActionClient(ros_node, RunMission, MISSION_ACTION)
        assert client.wait_for_server(timeout_sec=60), log.getvalue()[-2000:]
        # A goal's start is checked against the measured state: send it once the state flows to the controller,
        # that is once the lockstep advances (a state re-sent while a late-matching controller has none yet is
        # the same step again).
        assert spin_until(ros_node, lambda: len({state.step for state in states}) > 10, 120), log.getvalue()[-2000:]
        start = [0.0] * 6 + [-0.7854] * 3
        singular = RunMission.Goal(start=start, use_current_start=False,
                                   waypoints=[0.0] * 6 + [0.2] * 3, durations=[2.0])
        handle = spin_future(ros_node, client.send_goal_async(singular), 30)
        result = spin_future(ros_node, handle.get_result_async(), 30).result
        assert not result.success and "det A" in result.message and "segment 1" in result.message

        feedback = []
        valid = RunMission.Goal(start=start, use_current_start=False,
                                waypoints=[0.1, 0.0, 0.05, 0.0, 0.0, 0.1] + [-0.7854] * 3, durations=[1.0])
        handle = spin_future(ros_node, client.send_goal_async(valid, feedback_callback=feedback.append), 30)
        assert handle.accepted
        result = spin_future(ros_node, handle.get_result_async(), 180).result
        assert result.success, result.message
        assert list(result.coordinate_names)[:3] == ["x", "y", "z"] and len(result.mean_abs_error) == 9
        # The controller sees measurements only: its error summary is the uniform noise on [-a, a] (mean
        # absolute value a / 2) plus the tracking error, E|n + e| <= a / 2 + E|e|, with E|e| below half
        # the paper's bound.
        amplitude = 0.01
        assert all(0.8 * amplitude / 2 < e < amplitude / 2 + 7.5e-3 / 2 for e in result.mean_abs_error), \
            list(result.mean_abs_error)
        assert feedback and all(0.0 <= f.feedback.progress <= 1.0 for f in feedback)
        assert not stack.check(), stack.dead


def test_reset_service_and_free_running_mode(ros_node):
    from fpr_msgs.msg import RobotState
    from fpr_msgs.srv import ResetSimulation

    from fpr_control.interface.ros_interface import CONTROL_QOS, RESET_SERVICE, TRUTH_TOPIC

    truths = []
    ros_node.create_subscription(RobotState, TRUTH_TOPIC, truths.append, CONTROL_QOS)
    stack, log = start_stack(stack={"lockstep": False})
    with stack:
        client = ros_node.create_client(ResetSimulation, RESET_SERVICE)
        assert client.wait_for_service(timeout_sec=60), log.getvalue()[-2000:]
        deadline = time.monotonic() + 60
        import rclpy
        while time.monotonic() < deadline and (not truths or truths[-1].step < 500):
            rclpy.spin_once(ros_node, timeout_sec=0.05)
        assert truths and truths[-1].step >= 500, "the free-running simulator does not advance"
        q = np.concatenate([[1.0, 2.0, 3.0, 0.0, 0.0, 0.0], [-0.7854] * 3, [0.0] * 9])
        refused = spin_future(ros_node, client.call_async(ResetSimulation.Request(
            q=np.full(18, np.nan), q_dot=np.zeros(18), use_initial=False)), 30)
        assert not refused.success and "NaN" in refused.message
        accepted = spin_future(ros_node, client.call_async(ResetSimulation.Request(
            q=q, q_dot=np.zeros(18), use_initial=False)), 30)
        assert accepted.success, accepted.message
        reset_step = int(re.search(r"step (\d+)", accepted.message).group(1))
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and truths[-1].step < reset_step:
            rclpy.spin_once(ros_node, timeout_sec=0.05)
        first_after = next(t for t in truths if t.step >= reset_step)  # older ones were still in flight
        # The plant jumped to the requested state: exactly at the reset step, and within g t^2 of it
        # (from rest) if this reader, too slow for 1 kHz, lost that message (KEEP_LAST 10).
        elapsed = (first_after.step - reset_step) * 1e-3
        np.testing.assert_allclose(first_after.q, q, atol=1e-12 + 9.81 * elapsed ** 2)
        assert not stack.check(), stack.dead

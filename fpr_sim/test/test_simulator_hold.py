"""The simulator holds at `max_steps` (free-running too), re-sends /clock at the held time, and stamps steps without drift."""
import time

import pytest

pytestmark = pytest.mark.ros


def test_a_stamp_is_the_step_over_the_rate_to_the_nanosecond_at_a_rate_that_does_not_divide_1e9():
    from builtin_interfaces.msg import Time

    from fpr_sim.simulator_node import set_stamp

    # 3000 steps at 300 Hz are 10 s; 3000 x round(1e9 / 300) ns would be 1 us short.
    assert (lambda t: (t.sec, t.nanosec))(set_stamp(Time(), 3000, 300.0)) == (10, 0)
    assert (lambda t: (t.sec, t.nanosec))(set_stamp(Time(), 1, 300.0)) == (0, 3_333_333)
    assert (lambda t: (t.sec, t.nanosec))(set_stamp(Time(), 2, 300.0)) == (0, 6_666_667)
    assert (lambda t: (t.sec, t.nanosec))(set_stamp(Time(), 1234567, 1000.0)) == (1234, 567_000_000)


def test_a_free_running_simulator_holds_at_max_steps_and_keeps_telling_the_held_time():
    import rclpy
    from fpr_msgs.msg import RobotState
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from fpr_control.config_files import config_path
    from fpr_control.ros_interface import TELEMETRY_QOS, TRUTH_TOPIC
    from fpr_sim.simulator_node import HELD_CLOCK_PERIOD_S, SimulatorNode

    steps = 25
    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", "--params-file", str(config_path("params.yaml")),
                                      "-p", "peer_check_s:=0.0", "-p", "lockstep:=false",
                                      "-p", f"max_steps:={steps}", "-p", "truth_every_steps:=1"])
    simulator = SimulatorNode(context=context)
    listener = rclpy.create_node("hold_listener", context=context)
    clocks: list[tuple[float, int]] = []  # (wall time, stamp ns)
    truths: list[int] = []
    listener.create_subscription(Clock, "/clock", lambda m: clocks.append(
        (time.monotonic(), m.clock.sec * 1_000_000_000 + m.clock.nanosec)), 100)
    listener.create_subscription(RobotState, TRUTH_TOPIC, lambda m: truths.append(m.step), TELEMETRY_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(simulator)
    executor.add_node(listener)
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline and not (simulator.held and len(clocks) >= 4 and clocks[-1][1] == clocks[-4][1]):
            executor.spin_once(timeout_sec=0.01)
        assert simulator.held, f"not held after 20 s: {simulator.steps_taken} steps taken"
        held_since = time.monotonic()
        while time.monotonic() - held_since < 5 * HELD_CLOCK_PERIOD_S:
            executor.spin_once(timeout_sec=0.01)
        assert simulator.steps_taken == steps and simulator.step == steps
        held_ns = steps * 1_000_000_000 // round(simulator.params.control_rate_hz)
        assert max(stamp for _, stamp in clocks) == held_ns  # never beyond the held step
        repeats = [wall for wall, stamp in clocks if stamp == held_ns]
        assert len(repeats) >= 4, clocks  # re-sent while held, for a reader that matched late
        gaps = [b - a for a, b in zip(repeats, repeats[1:])]
        assert min(gaps) >= 0.5 * HELD_CLOCK_PERIOD_S, gaps  # at its period, not at the control rate
        assert truths and truths[-1] == steps and max(truths) == steps  # the held step's truth went out, once
        assert truths.count(steps) == 1, truths
    finally:
        executor.shutdown()
        listener.destroy_node()
        simulator.destroy_node()
        context.try_shutdown()

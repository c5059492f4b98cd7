"""The simulator holds at `max_steps` (free-running too), re-sends /clock at the held time, and stamps steps without
drift."""
import time

import pytest

pytestmark = pytest.mark.ros


def test_a_stamp_is_the_step_over_the_rate_to_the_nanosecond_at_a_rate_that_does_not_divide_1e9():
    from builtin_interfaces.msg import Time

    from fpr_sim.nodes.simulator_node import set_stamp

    # 3000 steps at 300 Hz are 10 s; 3000 x round(1e9 / 300) ns would be 1 us short.
    assert (lambda t: (t.sec, t.nanosec))(set_stamp(Time(), 3000, 300.0)) == (10, 0)
    assert (lambda t: (t.sec, t.nanosec))(set_stamp(Time(), 1, 300.0)) == (0, 3_333_333)
    assert (lambda t: (t.sec, t.nanosec))(set_stamp(Time(), 2, 300.0)) == (0, 6_666_667)
    assert (lambda t: (t.sec, t.nanosec))(set_stamp(Time(), 1234567, 1000.0)) == (1234, 567_000_000)


def test_a_free_running_simulator_holds_at_max_steps_and_keeps_telling_the_held_time():
    """Also its plant log: every step's truth (as /fpr/state_truth sends it) and inputs, in blocks of 10."""
    import numpy as np
    import rclpy
    from fpr_msgs.msg import DroneCommand, PlantLog, RobotState
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from fpr_control.common.config_files import config_path
    from fpr_msgs.msg import AttitudeSetpoint

    from fpr_control.interface.ros_interface import (
        CONTROL_QOS,
        PLANT_LOG_TOPIC,
        STATE_TOPIC,
        TELEMETRY_QOS,
        TRUTH_TOPIC,
        drone_topic,
    )
    from fpr_control.interface.step_log import PLANT_LOG_COLUMNS, PLANT_LOG_OPTIONAL, unpack_blocks
    from fpr_sim.loop.simulator_core import HELD_CLOCK_PERIOD_S
    from fpr_sim.nodes.simulator_node import SimulatorNode

    steps = 45
    context = rclpy.Context()
    rclpy.init(context=context, args=["--ros-args", "--params-file", str(config_path("params.yaml")),
                                      "-p", "peer_check_s:=0.0", "-p", "lockstep:=false",
                                      "-p", f"max_steps:={steps}", "-p", "truth_every_steps:=1",
                                      "-p", "plant_log_steps:=10"])
    simulator = SimulatorNode(context=context)
    listener = rclpy.create_node("hold_listener", context=context)
    clocks: list[tuple[float, int]] = []  # (wall time, stamp ns)
    truths: list[int] = []
    truth_q: dict[int, np.ndarray] = {}
    logs: list = []
    listener.create_subscription(Clock, "/clock", lambda m: clocks.append(
        (time.monotonic(), m.clock.sec * 1_000_000_000 + m.clock.nanosec)), 100)
    listener.create_subscription(RobotState, TRUTH_TOPIC, lambda m: (truths.append(m.step), truth_q.setdefault(
        m.step, np.array(m.q))), TELEMETRY_QOS)
    listener.create_subscription(PlantLog, PLANT_LOG_TOPIC, logs.append, TELEMETRY_QOS)
    commands = [listener.create_publisher(DroneCommand, drone_topic(i, "command"), CONTROL_QOS) for i in (1, 2, 3)]
    # Stand-ins for the controllers' inputs: free-running, the simulator too starts stepping only once they listen.
    listener.create_subscription(RobotState, STATE_TOPIC, lambda _m: None, CONTROL_QOS)
    for index in (1, 2, 3):
        listener.create_subscription(AttitudeSetpoint, drone_topic(index, "setpoint"), lambda _m: None, CONTROL_QOS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(simulator)
    executor.add_node(listener)
    try:
        deadline = time.monotonic() + 20.0
        match_deadline = time.monotonic() + 10.0  # the simulator steps only once spun: let everything match first
        while time.monotonic() < match_deadline and not (
                all(publisher.get_subscription_count() for publisher in commands)
                and simulator.truth_publisher.get_subscription_count()
                and simulator.plant_log_publisher.get_subscription_count()):
            time.sleep(0.01)
        for index, publisher in enumerate(commands, start=1):  # free-running: held until the next command
            command = DroneCommand(drone_index=index, thrust=7.0 + index, eta_desired=[0.1 * index, 0.0, -0.1])
            command.torque.x = 0.01 * index
            publisher.publish(command)
        while time.monotonic() < deadline and not (
            simulator.held and len(clocks) >= 4 and clocks[-1][1] == clocks[-4][1]
        ):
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
        assert [(m.first_step, m.count) for m in logs] == [(0, 10), (10, 10), (20, 10), (30, 10), (40, 5)]
        assert not any(len(m.contact_wrench) for m in logs)   # no tool, no scene: no contact column
        assert [m.header.stamp.nanosec for m in logs] == [9_000_000, 19_000_000, 29_000_000, 39_000_000, 44_000_000]
        logged, columns = unpack_blocks(logs, PLANT_LOG_COLUMNS, PLANT_LOG_OPTIONAL)
        assert logged.tolist() == list(range(steps))  # the held step has no inputs integrated from it
        assert all(np.array_equal(columns["q"][k], truth_q[k]) for k in range(steps))
        # the commands reached the plant at some step (free-running holds the latest): from then on, logged
        applied = np.flatnonzero(columns["thrust"][:, 2] == 10.0)
        assert applied.size and applied[-1] == steps - 1 and np.all(np.diff(applied) == 1)
        assert columns["thrust"][-1].tolist() == [8.0, 9.0, 10.0]
        assert columns["torque"][-1].tolist() == [0.01, 0, 0, 0.02, 0, 0, 0.03, 0, 0]
        assert columns["eta_desired"][-1].tolist() == pytest.approx([0.1, 0, -0.1, 0.2, 0, -0.1, 0.3, 0, -0.1])
    finally:
        executor.shutdown()
        listener.destroy_node()
        simulator.destroy_node()
        context.try_shutdown()

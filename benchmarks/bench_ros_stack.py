"""Lockstep ROS 2 stack at 1 kHz: real-time factor with every node in its own process and with all in one
process, and the latency of each hop (p50, p99) measured by a probe subscribed to the control topics."""
from __future__ import annotations

import argparse
import io
import time

import numpy as np

from fpr_control.config_files import config_path


def multi_process(steps: int) -> dict:
    import rclpy
    from fpr_msgs.msg import AttitudeSetpoint, DroneCommand, RobotState
    from rclpy.node import Node

    from fpr_bringup.launch_stack import Stack
    from fpr_bringup.stack import StackOptions
    from fpr_control.ros_interface import CONTROL_QOS, STATE_TOPIC, drone_topic, make_executor

    rclpy.init()
    probe = Node("latency_probe")
    seen: dict[tuple[str, int], float] = {}

    def stamp(kind: str):
        return lambda message: seen.setdefault((kind, message.step), time.perf_counter())

    probe.create_subscription(RobotState, STATE_TOPIC, stamp("state"), CONTROL_QOS)
    for index in (1, 2, 3):
        probe.create_subscription(AttitudeSetpoint, drone_topic(index, "setpoint"), stamp(f"setpoint{index}"),
                                  CONTROL_QOS)
        probe.create_subscription(DroneCommand, drone_topic(index, "command"), stamp(f"command{index}"),
                                  CONTROL_QOS)
    executor = make_executor()
    executor.add_node(probe)
    log = io.StringIO()
    nodes = StackOptions(max_steps=steps, log_level="warn").nodes()
    with Stack(nodes, output=log, announce=log, monitor=False) as stack:
        deadline = time.monotonic() + 60.0 + steps * 0.02
        while ("state", steps) not in seen and time.monotonic() < deadline and not stack.check():
            executor.spin_once(timeout_sec=0.05)
    probe.destroy_node()
    rclpy.try_shutdown()
    first = min(k for (kind, k) in seen if kind == "state")
    last = max(k for (kind, k) in seen if kind == "state")
    wall = seen[("state", last)] - seen[("state", first)]
    hops = {"state -> setpoints (passive controller)": [], "setpoints -> commands (attitude controllers)": [],
            "commands -> next state (simulator)": []}
    for k in range(first, last):
        try:
            state = seen[("state", k)]
            setpoint = max(seen[(f"setpoint{i}", k)] for i in (1, 2, 3))
            command = max(seen[(f"command{i}", k)] for i in (1, 2, 3))
            following = seen[("state", k + 1)]
        except KeyError:
            continue  # the probe missed a message of that step
        hops["state -> setpoints (passive controller)"].append(setpoint - state)
        hops["setpoints -> commands (attitude controllers)"].append(command - setpoint)
        hops["commands -> next state (simulator)"].append(following - command)
    return {"rtf": (last - first) * 1e-3 / wall, "hops": hops, "steps": last - first}


def one_process(steps: int) -> float:
    from fpr_bringup.single_process import run

    done, wall = run(str(config_path("params.yaml")), steps)
    return done * 1e-3 / wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="lockstep steps per configuration (default 5000)")
    args = parser.parse_args()
    result = multi_process(args.steps)
    print(f"separate processes (5 nodes + probe): real-time factor {result['rtf']:.2f} over {result['steps']} steps")
    for name, values in result["hops"].items():
        values = np.array(values) * 1e3
        print(f"  {name:<46} p50 {np.percentile(values, 50):6.2f} ms  p99 {np.percentile(values, 99):6.2f} ms")
    print(f"one process, one EventsExecutor: real-time factor {one_process(args.steps):.2f}")


if __name__ == "__main__":
    main()

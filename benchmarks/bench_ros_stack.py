"""Lockstep ROS 2 stack at 1 kHz: real-time factor with every node in its own process and with all in one
process, the latency of each hop (p50, p99) measured by a probe subscribed to the control topics, and
the CPU time each process spends per step (from /proc: where the two cores go)."""
from __future__ import annotations

import argparse
import io
import os
import time

import numpy as np

from fpr_control.config_files import config_path


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (/proc/<pid>/stat fields 14 and 15)."""
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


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
    mark = steps // 5  # CPU accounting from here on: start-up (imports, discovery) left out
    with Stack(nodes, output=log, announce=log, monitor=False) as stack:
        deadline = time.monotonic() + 60.0 + steps * 0.02
        cpu_start: dict[str, float] = {}
        while ("state", steps) not in seen and time.monotonic() < deadline and not stack.check():
            executor.spin_once(timeout_sec=0.05)
            if not cpu_start and ("state", mark) in seen:
                pids = {**stack.pids, "latency probe + launcher (this process)": os.getpid()}
                cpu_start = {label: cpu_seconds(pid) for label, pid in pids.items()}
        try:
            cpu_per_step = {label: (cpu_seconds(pids[label]) - start) / (steps - mark)
                            for label, start in cpu_start.items()}
        except FileNotFoundError:  # a node exited early: no CPU figures
            cpu_per_step = {}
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
    return {"rtf": (last - first) * 1e-3 / wall, "hops": hops, "steps": last - first, "cpu": cpu_per_step}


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
    wall_per_step = 1e-3 / result["rtf"]
    print(f"  CPU time per step ({wall_per_step * 1e3:.2f} ms of wall time per step, two cores):")
    for label, seconds in result["cpu"].items():
        print(f"    {label:<44} {seconds * 1e3:6.2f} ms  ({100.0 * seconds / wall_per_step:4.0f} % of a core)")
    print(f"    {'all':<44} {sum(result['cpu'].values()) * 1e3:6.2f} ms")
    print(f"one process, one EventsExecutor: real-time factor {one_process(args.steps):.2f}")


if __name__ == "__main__":
    main()

"""The stack free-running on the wall clock under load (issue 27): achieved rate, missed deadlines, errors, failures.

Each configuration flies the mission (default the paper's) on the free-running stack at the
control rate with the recorder on (make demo's topics), in a fresh stack, interleaved over
`--runs` rounds so that a shared machine's load falls on all alike; medians are printed.

  quiet    nothing beside the stack
  cpu      a CPU-bound process beside it (a busy loop at normal priority)
  jitter   every critical-path message between the processes (the state, the three commands)
           delayed by a random 0-5 ms: a relay process sits between the simulator and the controllers
           (the simulator's topics are remapped to it), delivering each message on its own deadline,
           so messages also overtake each other

Reported per run: the simulator's achieved step rate and missed deadlines, the steps integrated
on a held command and the largest command age (the simulator's last /diagnostics), whether an
observer reached its bound (the controllers' status), the share of plant steps the controllers
answered, and the worst mean |error| of the passive coordinates and of the drone angles as
multiples of the paper's bounds (on the answered steps, from the plant and reference logs), or
how the run ended if it did not complete.
"""
from __future__ import annotations

import argparse
import heapq
import io
import json
import random
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve()
RELAYED = ("/fpr/state", "/drone1/command", "/drone2/command", "/drone3/command")
RELAY_SUFFIX = "_relayed"  # the simulator's side of a relayed topic


def relay(max_delay_s: float) -> None:
    """Deliver each message of RELAYED after a random delay of U(0, max_delay_s): the simulator publishes the state
    on /fpr/state_relayed and reads the commands on /droneN/command_relayed (remapped)."""
    import rclpy
    from fpr_msgs.msg import DroneCommand, RobotState
    from rclpy.node import Node

    from fpr_control.ros_interface import CONTROL_QOS

    rclpy.init()
    node = Node("critical_path_jitter")
    pending, lock, wake = [], threading.Lock(), threading.Event()
    order = [0]

    def route(source: str, target: str, kind) -> None:
        publisher = node.create_publisher(kind, target, CONTROL_QOS)

        def on_message(message) -> None:
            with lock:
                order[0] += 1
                heapq.heappush(pending, (time.monotonic() + random.uniform(0.0, max_delay_s), order[0], publisher,
                                         message))
            wake.set()

        node.create_subscription(kind, source, on_message, CONTROL_QOS)

    route("/fpr/state" + RELAY_SUFFIX, "/fpr/state", RobotState)
    for index in (1, 2, 3):
        route(f"/drone{index}/command", f"/drone{index}/command" + RELAY_SUFFIX, DroneCommand)

    def deliver() -> None:
        while rclpy.ok():
            with lock:
                due = pending[0][0] - time.monotonic() if pending else 0.01
                if pending and due <= 0.0:
                    _, _, publisher, message = heapq.heappop(pending)
                    publisher.publish(message)
                    continue
            wake.clear()
            wake.wait(max(due, 0.0))

    threading.Thread(target=deliver, daemon=True).start()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass


def last_status(messages: dict, name: str) -> dict:
    """The key -> value of the last recorded /diagnostics status named `name` ({} if none)."""
    for _time, array in reversed(messages.get("/diagnostics", [])):
        for status in array.status:
            if status.name == name:
                return {item.key: item.value for item in status.values}
    return {}


def run_once(configuration: str, mission: str, limit_s: float, folder: Path) -> dict:
    """One free-running flight of `configuration`; its row."""
    from fpr_bringup.demo import PLANT_LOG_TOPIC, build_record, record_topics
    from fpr_bringup.launch_stack import Stack, free_running_wall_limit
    from fpr_bringup.recorder_node import read_recording
    from fpr_bringup.stack import ProcessSpec, StackOptions
    from fpr_control.parameters import RobotParameters
    from fpr_control.config_files import config_path
    from fpr_sim import report

    recording = folder / "recording"
    options = StackOptions(mission=mission, lockstep=False, duration=limit_s, record=str(recording),
                           record_topics=record_topics(lean=False), monitored=True, log_level="warn")
    nodes = options.nodes()
    if configuration == "jitter":
        remaps = [argument for topic in RELAYED for argument in ("-r", f"{topic}:={topic}{RELAY_SUFFIX}")]
        nodes = [type(spec)(**{**spec.__dict__, "ros_arguments": spec.ros_arguments + tuple(remaps)})
                 if spec.label == "simulator" else spec for spec in nodes]
        nodes.append(ProcessSpec("jitter", (sys.executable, str(HERE), "--relay", "0.005")))
    elif configuration == "cpu":
        nodes.append(ProcessSpec("cpu_load", (sys.executable, "-c", "while True: pass")))
    log = io.StringIO()
    wall_limit = free_running_wall_limit(limit_s)
    with Stack(nodes, output=log, announce=log, stop_last=("recorder", "jitter", "cpu_load")) as stack:
        reason = stack.wait(timeout=wall_limit, sim_time=limit_s)
    row = {"configuration": configuration, "ended": reason}
    if stack.failure is not None:
        row["ended"] = stack.failure_message()[:300]
        return row
    params = RobotParameters.from_yaml(config_path("params.yaml"))
    messages = read_recording(recording)
    record, steps, counts = build_record(messages, params.dt, limit_s)
    summary = report.summarise(record, 0, 0.0)
    means = list(summary["mean_abs_error"].values())
    simulator = last_status(messages, "fpr simulator")
    clamped = [last_status(messages, name).get("disturbance_clamped") for name in
               ("fpr passive controller", *(f"fpr attitude controller {i}" for i in (1, 2, 3)))]
    row.update(passive_ratio=max(means[:9]) / report.PASSIVE_BOUND, attitude_ratio=max(means[9:]) / report.ATTITUDE_BOUND,
               answered=len(steps) / max(counts[PLANT_LOG_TOPIC], 1),
               achieved_rate_hz=float(simulator.get("achieved_rate_hz", "nan")),
               missed_deadlines=int(simulator.get("missed_deadlines", -1)),
               held_steps=simulator.get("steps_on_a_held_command", "?"),
               command_age=simulator.get("command_age_steps", "?"),
               observer_at_bound=any(value == "True" for value in clamped))
    return row


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="rounds over the configurations (default 3)")
    parser.add_argument("--configurations", nargs="+", default=["quiet", "cpu", "jitter"])
    parser.add_argument("--mission", default="", help="mission YAML (default: the shipped paper mission)")
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the mission's)")
    parser.add_argument("--json", type=Path, default=None, help="also write every row to this file")
    parser.add_argument("--relay", type=float, default=None, help=argparse.SUPPRESS)  # the jitter relay process
    args = parser.parse_args()
    if args.relay is not None:
        relay(args.relay)
        return 0
    from fpr_control.config_files import config_path
    from fpr_control.trajectory import Mission

    mission = args.mission or str(config_path("mission_paper.yaml"))
    limit = args.duration or Mission.from_yaml(mission).duration
    rows = []
    for round_index in range(args.runs):
        for configuration in args.configurations:
            with tempfile.TemporaryDirectory(prefix="fpr-bench-wall-") as folder:
                row = run_once(configuration, mission, limit, Path(folder))
            row["round"] = round_index
            rows.append(row)
            print(json.dumps(row), flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    print(f"\nmedians over {args.runs} run(s), {limit:g} s of {Path(mission).name}, free-running at the control rate, "
          "recorder on")
    print(f"{'configuration':<14}{'completed':>10}{'rate Hz':>9}{'missed':>8}{'answered':>9}{'passive x':>10}"
          f"{'drones x':>9}{'observer at bound':>19}")
    for configuration in args.configurations:
        mine = [row for row in rows if row["configuration"] == configuration]
        done = [row for row in mine if "passive_ratio" in row]

        def median(key: str) -> float:
            return statistics.median(row[key] for row in done) if done else float("nan")

        print(f"{configuration:<14}{len(done):>6}/{len(mine):<3}{median('achieved_rate_hz'):9.0f}"
              f"{median('missed_deadlines'):8.0f}{median('answered'):9.2f}{median('passive_ratio'):10.2f}"
              f"{median('attitude_ratio'):9.2f}{sum(row['observer_at_bound'] for row in done):>14}/{len(done)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

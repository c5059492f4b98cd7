"""The stack free-running on the wall clock under load (issue 27): achieved rate, missed deadlines, errors, failures.

Each configuration flies the mission (default the paper's) on the free-running stack at the
control rate with the recorder on (make demo's topics), in a fresh stack, interleaved over
`--runs` rounds so that a shared machine's load falls on all alike; medians are printed.

  quiet    nothing beside the stack
  cpu      a CPU-bound process beside it (a busy loop at normal priority)
  jitter   every critical-path callback of the controllers (the passive controller's state, each
           attitude controller's setpoint) delayed by a random 0-5 ms before it runs; each controller
           in a process of its own (the separate layout: the drones' controllers run side by side, as
           on three vehicles), started through this script with its callback wrapped

Reported per run: the simulator's achieved step rate and missed deadlines, the steps integrated
on a held command and the largest command age (the simulator's last /diagnostics), whether an
observer reached its bound (the controllers' status), the share of plant steps the controllers
answered, and the worst mean |error| of the passive coordinates and of the drone angles as
multiples of the paper's bounds (on the answered steps, from the plant and reference logs), or
how the run ended if it did not complete.
"""
from __future__ import annotations

import argparse
import io
import json
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()


def jittered_node(kind: str, max_delay_s: float, ros_args: list[str]) -> int:
    """One controller node (`kind`: passive or attitude) whose critical-path callback (the passive controller's
    state, the attitude controller's setpoint) is delayed by U(0, max_delay_s) before it runs."""
    from fpr_control.nodes.attitude_controller_node import AttitudeControllerNode
    from fpr_control.nodes.composed_controllers import CONTROLLER_REFUSALS
    from fpr_control.nodes.passive_controller_node import PassiveControllerNode
    from fpr_control.interface.ros_interface import run_node

    node_class, callback = ((PassiveControllerNode, "on_state") if kind == "passive" else
                            (AttitudeControllerNode, "on_setpoint"))
    original = getattr(node_class, callback)

    def late(node, message):
        time.sleep(random.uniform(0.0, max_delay_s))
        return original(node, message)

    setattr(node_class, callback, late)
    return run_node(node_class, CONTROLLER_REFUSALS, [node_class.__name__, *ros_args])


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
    from fpr_control.common.parameters import RobotParameters
    from fpr_control.common.config_files import config_path
    from fpr_sim.loop import report

    recording = folder / "recording"
    options = StackOptions(mission=mission, lockstep=False, duration=limit_s, record=str(recording),
                           record_topics=record_topics(lean=False), monitored=True, log_level="warn",
                           layout="separate" if configuration == "jitter" else "composed")
    nodes = options.nodes()
    if configuration == "jitter":
        kinds = {"passive_controller": "passive", **{f"drone{i}/attitude_controller": "attitude" for i in (1, 2, 3)}}
        nodes = [ProcessSpec(spec.label, (sys.executable, str(HERE), "--jittered-node", kinds[spec.label], "0.005",
                                          *spec.ros_args())) if spec.label in kinds else spec for spec in nodes]
    elif configuration == "cpu":
        nodes.append(ProcessSpec("cpu_load", (sys.executable, "-c", "while True: pass")))
    log = io.StringIO()
    wall_limit = free_running_wall_limit(limit_s)
    with Stack(nodes, output=log, announce=log, stop_last=("recorder", "cpu_load")) as stack:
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
    row.update(passive_ratio=max(means[:9]) / report.PASSIVE_BOUND,
               attitude_ratio=max(means[9:]) / report.ATTITUDE_BOUND,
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
    if sys.argv[1:2] == ["--jittered-node"]:   # a controller's process of the jitter configuration
        return jittered_node(sys.argv[2], float(sys.argv[3]), sys.argv[4:])
    args = parser.parse_args()
    from fpr_control.common.config_files import config_path
    from fpr_control.maths.trajectory import Mission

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
        done = [row for row in mine if row["ended"] == "sim_time"]

        def median(key: str) -> float:
            return statistics.median(row[key] for row in done) if done else float("nan")

        print(f"{configuration:<14}{len(done):>6}/{len(mine):<3}{median('achieved_rate_hz'):9.0f}"
              f"{median('missed_deadlines'):8.0f}{median('answered'):9.2f}{median('passive_ratio'):10.2f}"
              f"{median('attitude_ratio'):9.2f}{sum(row['observer_at_bound'] for row in done):>14}/{len(done)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

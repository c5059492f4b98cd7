"""Lockstep ROS 2 stack at 1 kHz: real-time factor and CPU per step of each layout, paired with a baseline and a
ceiling.

Every configuration runs in a fresh subprocess, and the configurations are interleaved over
`--runs` rounds, so a shared machine's load falls on all of them alike; medians are printed.

  separate / composed / single   this workspace's stack in each layout (fpr_bringup.stack LAYOUTS)
  recorded                       the default layout with make demo's recorder (every fpr topic but the
                                 1 kHz critical path; every step comes in the plant and reference logs)
  baseline                       another fpr workspace's stack (--baseline DIR: a checkout of an
                                 earlier commit, built with `make build`), its default layout
  ceiling-<layout>               an empty-work lockstep of the same messages in the processes of
                                 that layout: state -> 3 setpoints -> 3 commands -> next state, with
                                 no maths (what the ROS transport alone allows on this machine)

The real-time factor is measured from the ground truth's steps against the wall clock (a probe
subscribed to /fpr/state_truth only, off the critical path); CPU is user + system time of every
process of the stack per step, from /proc, after the first fifth of the steps (start-up left out).
With --hops, one more separate-layout run with a probe on the control topics gives the latency of
each hop (that probe adds its own load, so it is not part of the RTF figures).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()
DT = 1e-3


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of a process so far (/proc/<pid>/stat fields 14 and 15)."""
    with open(f"/proc/{pid}/stat") as stat:
        fields = stat.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def child_pids(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as children:
            return [int(p) for p in children.read().split()]
    except FileNotFoundError:
        return []


def measure(pids: list[int], step_of, steps: int, timeout_s: float, spin) -> dict:
    """Spin until step_of() reaches `steps`; RTF between the first fifth and the end, CPU per step of `pids`."""
    mark = steps // 5
    deadline = time.monotonic() + timeout_s
    cpu_start, wall_start, step_start = None, 0.0, 0
    while step_of() < steps and time.monotonic() < deadline:
        spin()
        if cpu_start is None and step_of() >= mark:
            cpu_start = sum(cpu_seconds(p) for p in pids)
            wall_start, step_start = time.perf_counter(), step_of()
    if cpu_start is None or step_of() < steps:
        raise RuntimeError(f"the stack reached step {step_of()} of {steps} in {timeout_s:.0f} s")
    wall = time.perf_counter() - wall_start
    done = step_of() - step_start
    cpu = sum(cpu_seconds(p) for p in pids) - cpu_start
    return {"rtf": done * DT / wall, "cpu_ms_per_step": cpu / done * 1e3}


def truth_probe(name: str):
    """rclpy initialised and a node that keeps the highest ground-truth step it saw: (node, executor, step list)."""
    import rclpy
    from fpr_msgs.msg import RobotState
    from rclpy.node import Node

    from fpr_control.interface.ros_interface import CONTROL_QOS, TRUTH_TOPIC, make_executor

    rclpy.init()
    probe = Node(name)
    last = [-1]
    probe.create_subscription(RobotState, TRUTH_TOPIC, lambda m: last.__setitem__(0, max(last[0], m.step)),
                              CONTROL_QOS)
    executor = make_executor()
    executor.add_node(probe)
    return probe, executor, last


def run_stack(layout: str, steps: int) -> dict:
    """One run of this (or the baseline's) workspace's stack; the probe listens to the ground truth only."""
    import rclpy

    from fpr_bringup.launch_stack import Stack
    from fpr_bringup.stack import StackOptions

    probe, executor, last = truth_probe("rtf_probe")
    options = {"max_steps": steps, "log_level": "warn"}
    if layout == RECORDED:  # what make demo runs: the default layout and the demo's recorder
        from fpr_bringup.demo import record_topics

        options["record"] = tempfile.mkdtemp(prefix="bench-ros-stack-")
        options["record_topics"] = record_topics(lean=False)
    elif layout != "default":
        options["layout"] = layout
    log = open(os.devnull, "w")
    try:
        with Stack(StackOptions(**options).nodes(), output=log, announce=log, monitor=False) as stack:
            pids = list(stack.pids.values())
            while last[0] < 0 and not stack.check():
                executor.spin_once(timeout_sec=0.05)
            return measure(pids, lambda: last[0], steps, 60.0 + steps * 0.02,
                           lambda: executor.spin_once(timeout_sec=0.05))
    finally:
        probe.destroy_node()
        rclpy.try_shutdown()
        if "record" in options:
            shutil.rmtree(options["record"], ignore_errors=True)


# The processes of each layout's empty-work lockstep (roles as `--role` takes them), as the stack's layouts group them.
CEILING_PROCESSES = {
    "separate": [[["simulator"]], [["passive"]], [["attitude", "1"]], [["attitude", "2"]], [["attitude", "3"]]],
    "composed": [[["simulator"]], [["passive"], ["attitude", "1"], ["attitude", "2"], ["attitude", "3"]]],
    "single": [[["simulator"], ["passive"], ["attitude", "1"], ["attitude", "2"], ["attitude", "3"]]],
}
CEILINGS = {f"ceiling-{layout}": layout for layout in CEILING_PROCESSES}
RECORDED = "recorded"  # the default layout with the recorder make demo starts


def run_ceiling(layout: str, steps: int) -> dict:
    """The same messages in the same processes as `layout`, doing no work (this file's --role processes)."""
    import rclpy

    processes = [subprocess.Popen([sys.executable, str(HERE), "--steps", str(steps),
                                   *(argument for role in roles for argument in ("--role", *role))])
                 for roles in CEILING_PROCESSES[layout]]
    probe, executor, last = truth_probe("ceiling_probe")
    try:
        while last[0] < 0:
            executor.spin_once(timeout_sec=0.05)
            if any(p.poll() is not None for p in processes):
                raise RuntimeError("an empty-work process exited early")
        return measure([p.pid for p in processes], lambda: last[0], steps, 60.0 + steps * 0.02,
                       lambda: executor.spin_once(timeout_sec=0.05))
    finally:
        for process in processes:
            process.terminate()
        for process in processes:
            process.wait(10)
        probe.destroy_node()
        rclpy.try_shutdown()


def empty_process(roles: list[list[str]], steps: int) -> None:
    """One process of the empty-work lockstep: a node per role on one executor, the stack's topics, types and
    QoS, no maths."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from fpr_control.interface.ros_interface import make_executor

    rclpy.init()
    executor = make_executor()
    for role in roles:
        executor.add_node(empty_node(role, steps))
    try:
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.5)
    except (KeyboardInterrupt, ExternalShutdownException):  # the benchmark's SIGTERM
        pass


def empty_node(role: list[str], steps: int):
    """The node of one role: simulator (stops after `steps`), passive, or attitude N."""
    from fpr_msgs.msg import AttitudeSetpoint, DroneCommand, RobotState
    from rclpy.node import Node

    from fpr_control.interface.ros_interface import CONTROL_QOS, STATE_TOPIC, TELEMETRY_QOS, TRUTH_TOPIC, drone_topic

    node = Node(f"empty_{'_'.join(role)}")
    if role[0] == "simulator":
        state_publisher = node.create_publisher(RobotState, STATE_TOPIC, CONTROL_QOS)
        truth_publisher = node.create_publisher(RobotState, TRUTH_TOPIC, TELEMETRY_QOS)
        state, answers, sent = RobotState(), set(), [time.monotonic()]

        def publish() -> None:
            state_publisher.publish(state)
            if state.step % 10 == 0:
                truth_publisher.publish(state)
            sent[0] = time.monotonic()

        def on_command(message: DroneCommand) -> None:
            if message.step != state.step:
                return
            answers.add(message.drone_index)
            if len(answers) == 3 and state.step < steps:
                answers.clear()
                state.step += 1
                publish()

        for index in (1, 2, 3):
            node.create_subscription(DroneCommand, drone_topic(index, "command"), on_command, CONTROL_QOS)
        node.create_timer(0.1, lambda: publish() if time.monotonic() - sent[0] > 0.1 else None)  # start, losses
    elif role[0] == "passive":
        publishers = [node.create_publisher(AttitudeSetpoint, drone_topic(i, "setpoint"), CONTROL_QOS)
                      for i in (1, 2, 3)]
        setpoints = [AttitudeSetpoint(drone_index=i) for i in (1, 2, 3)]

        def on_state(message: RobotState) -> None:
            for publisher, setpoint in zip(publishers, setpoints):
                setpoint.step = message.step
                publisher.publish(setpoint)

        node.create_subscription(RobotState, STATE_TOPIC, on_state, CONTROL_QOS)
    else:
        index = int(role[1])
        publisher = node.create_publisher(DroneCommand, drone_topic(index, "command"), CONTROL_QOS)
        command = DroneCommand(drone_index=index)

        def on_setpoint(message: AttitudeSetpoint) -> None:
            command.step = message.step
            publisher.publish(command)

        node.create_subscription(AttitudeSetpoint, drone_topic(index, "setpoint"), on_setpoint, CONTROL_QOS)
    return node


def workspace_python(workspace: Path, arguments: list[str]) -> list[str]:
    """A command running this file with `workspace`'s environment (its scripts/env.sh: venv and install/)."""
    command = f"cd {workspace} && FPR_ENV_QUIET=1 source scripts/env.sh && exec python {HERE} " + " ".join(arguments)
    return ["bash", "-c", command]


def one(configuration: str, steps: int, baseline: Path | None) -> dict | None:
    """Run one configuration in a subprocess; its JSON result, or None (reported) if it failed."""
    if configuration == "baseline":
        command = workspace_python(baseline, ["--one", "default", "--steps", str(steps)])
    else:
        command = [sys.executable, str(HERE), "--one", configuration, "--steps", str(steps)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120 + steps * 0.05)
    lines = [line for line in done.stdout.splitlines() if line.startswith("{")]
    if done.returncode != 0 or not lines:
        print(f"  {configuration}: failed ({done.returncode}): {done.stderr.strip()[-400:]}", file=sys.stderr)
        return None
    return json.loads(lines[-1])


def hops(steps: int) -> None:
    """Latency of each hop in the separate layout, from a probe on the control topics."""
    import numpy as np
    import rclpy
    from fpr_msgs.msg import AttitudeSetpoint, DroneCommand, RobotState
    from rclpy.node import Node

    from fpr_bringup.launch_stack import Stack
    from fpr_bringup.stack import StackOptions
    from fpr_control.interface.ros_interface import CONTROL_QOS, STATE_TOPIC, drone_topic, make_executor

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
    log = open(os.devnull, "w")
    with Stack(StackOptions(max_steps=steps, log_level="warn", layout="separate").nodes(), output=log,
               announce=log, monitor=False):
        deadline = time.monotonic() + 60.0 + steps * 0.02
        while ("state", steps) not in seen and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
    probe.destroy_node()
    rclpy.try_shutdown()
    names = {"state -> setpoints (passive controller)": [], "setpoints -> commands (attitude controllers)": [],
             "commands -> next state (simulator)": []}
    for k in range(steps):
        try:
            state = seen[("state", k)]
            setpoint = max(seen[(f"setpoint{i}", k)] for i in (1, 2, 3))
            command = max(seen[(f"command{i}", k)] for i in (1, 2, 3))
            following = seen[("state", k + 1)]
        except KeyError:
            continue  # the probe missed a message of that step
        for name, value in zip(names, (setpoint - state, command - setpoint, following - command)):
            names[name].append(value)
    print("hop latency, separate layout (probe on every control topic):")
    for name, values in names.items():
        values = np.array(values) * 1e3
        print(f"  {name:<46} p50 {np.percentile(values, 50):6.2f} ms  p99 {np.percentile(values, 99):6.2f} ms")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=5000, help="lockstep steps per run (default 5000)")
    parser.add_argument("--runs", type=int, default=3, help="rounds over the configurations (default 3)")
    parser.add_argument("--baseline", type=Path, default=None, metavar="DIR",
                        help="an fpr workspace built at an earlier commit, run as the baseline in the same rounds")
    parser.add_argument("--configurations", nargs="+", default=[*CEILING_PROCESSES, *CEILINGS],
                        choices=[*CEILING_PROCESSES, RECORDED, *CEILINGS], help="what to run besides the baseline")
    parser.add_argument("--hops", action="store_true", help="also print the latency of each hop (separate layout)")
    parser.add_argument("--one", help=argparse.SUPPRESS)  # internal: one run, JSON on stdout
    parser.add_argument("--role", nargs="+", action="append", help=argparse.SUPPRESS)  # internal: a ceiling's node
    args = parser.parse_args()
    # A DDS domain of its own (inherited by every process it starts): other stacks on the machine stay apart.
    os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 200))
    if args.role:
        return empty_process(args.role, args.steps)
    if args.one:
        result = run_ceiling(CEILINGS[args.one], args.steps) if args.one in CEILINGS else \
            run_stack(args.one, args.steps)
        print(json.dumps(result))
        return None
    configurations = (["baseline"] if args.baseline else []) + args.configurations
    results: dict[str, list[dict]] = {name: [] for name in configurations}
    for round_index in range(args.runs):
        for name in configurations:
            result = one(name, args.steps, args.baseline)
            if result is not None:
                results[name].append(result)
                print(f"  round {round_index + 1} {name:<17} RTF {result['rtf']:.2f}  CPU "
                      f"{result['cpu_ms_per_step']:.2f} ms/step", flush=True)
    print(f"\nmedians over {args.runs} rounds of {args.steps} steps (RTF; CPU ms per step of every process):")
    medians = {name: (statistics.median(v["rtf"] for v in values),
                      statistics.median(v["cpu_ms_per_step"] for v in values))
               for name, values in results.items() if values}
    for name in results:
        if name not in medians:
            print(f"  {name:<17} no successful run")
            continue
        rtf, cpu = medians[name]
        versus = ""
        if "baseline" in medians and name != "baseline":
            versus = f"   x{rtf / medians['baseline'][0]:.2f} RTF, x{cpu / medians['baseline'][1]:.2f} CPU vs baseline"
        if f"ceiling-{name}" in medians:
            versus += f"; {rtf / medians[f'ceiling-{name}'][0]:.2f} of its ceiling's RTF"
        print(f"  {name:<17} RTF {rtf:5.2f}   CPU {cpu:5.2f} ms/step{versus}")
    if args.hops:
        hops(args.steps)


if __name__ == "__main__":
    main()

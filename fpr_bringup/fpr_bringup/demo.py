"""`fpr-demo` (`make demo`): the paper's section V run on the full multi-process ROS 2 stack, recorded, then reported.

1. Starts the stack (simulator in lockstep, passive controller, three attitude controllers, the
   recorder) with the shipped params.yaml and mission_paper.yaml, noise and drag on
   (`fpr_bringup.launch_stack.Stack`); the nodes' output goes to `<out>/launch.log`.
2. Shows progress on one line, twice a second: simulated time (from /fpr/controller_status) and
   the real-time factor (simulated seconds per wall second since the first status).
3. Stops when the controller reports mission_state 'done' (or at `--duration` seconds of
   simulated time), then shuts the stack down (the recorder last); the recorder closes
   `<out>/recording/`, every fpr topic but the markers as an MCAP file in rosbag2 layout
   (Foxglove, PlotJuggler, `ros2 bag play`).
4. From the recording builds the run record (one row per control step, joined by the `step`
   field: ground truth from /fpr/state_truth, q_p^d from /fpr/reference, eta_i^d, u1 and tau from
   /droneN/command), and writes, as `fpr-paper-sim` does, `<out>/summary.json` (same keys), the
   plots of Figs. 6-8, and prints the error table against Table II. real_time_factor = simulated
   duration / wall duration between the first and the last recorded ground-truth state (their
   reception times, the recording's publish times).

Exit status: 0 on success, 1 if a node died, the stack stalled or the recording is incomplete,
2 for bad options.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import time
from pathlib import Path

import numpy as np
from fpr_control import cli_types

from .launch_stack import Stack
from .stack import StackOptions

RECORDED_TOPICS = ("/fpr/state_truth", "/fpr/reference", "/drone1/command", "/drone2/command", "/drone3/command")
STALL_SECONDS = 60.0  # wall seconds without simulated-time progress before the demo gives up


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fpr-demo", description=__doc__.splitlines()[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=cli_types.duration_s, default=None,
                        help="simulated seconds to run (default: the whole mission)")
    parser.add_argument("--seed", type=cli_types.seed, default=0, help="measurement-noise seed (default 0)")
    parser.add_argument("--mission", type=cli_types.existing_file, default=None,
                        help="mission YAML (default: fpr_bringup/config/mission_paper.yaml)")
    parser.add_argument("--params", type=cli_types.existing_file, default=None,
                        help="ROS 2 parameter file (default: fpr_bringup/config/params.yaml)")
    parser.add_argument("--plant-params", type=cli_types.existing_file, default=None, metavar="FILE",
                        help="partial parameter file: the true world (masses, inertias, geometry, joint offset, "
                             "drag, noise) where it differs from the controllers' model; the simulator only")
    parser.add_argument("--out", type=cli_types.writable_folder, default=Path("results"),
                        help="output folder (default results/)")
    parser.add_argument("--no-record", action="store_true",
                        help="run without the recorder (progress and real-time factor only, no report)")
    parser.add_argument("--no-plots", action="store_true", help="write summary.json without the figures")
    parser.add_argument("--lean-recording", action="store_true",
                        help="record only what the report needs plus status, /clock, poses and diagnostics "
                             "(default: every fpr topic but the markers, the recorder's list)")
    return parser


def record_topics(lean: bool) -> tuple[str, ...]:
    if not lean:
        return ()  # the recorder's default list
    return RECORDED_TOPICS + ("/fpr/controller_status", "/clock", "/fpr/platform_pose", "/drone1/pose",
                              "/drone2/pose", "/drone3/pose", "/diagnostics")


def prepare_recording_folder(folder: Path) -> None:
    """Remove a previous recording of ours; refuse to delete anything else."""
    if not folder.exists():
        return
    entries = list(folder.iterdir())
    ours = all(entry.name == "metadata.yaml" or entry.suffix == ".mcap" for entry in entries)
    if not ours:
        raise FileExistsError(f"{folder} holds files that are not a recording; move them away first")
    shutil.rmtree(folder)


def build_record(messages: dict, dt: float, limit_s: float | None):
    """RunRecord rows for every step present on all five topics (first message of a step wins), up to limit_s."""
    from fpr_sim.report import RunRecord

    def by_step(topic: str) -> dict:
        table = {}
        for _log_time, message in messages.get(topic, []):
            table.setdefault(int(message.step), message)
        return table

    truth, reference = by_step("/fpr/state_truth"), by_step("/fpr/reference")
    commands = [by_step(f"/drone{i}/command") for i in (1, 2, 3)]
    steps = sorted(set(truth) & set(reference) & set(commands[0]) & set(commands[1]) & set(commands[2]))
    if limit_s is not None:
        steps = [step for step in steps if step * dt < limit_s - 1e-9]
    record = RunRecord.allocate(len(steps))
    for row, step in enumerate(steps):
        record.time[row] = step * dt
        record.coordinates[row] = truth[step].q
        record.reference[row] = reference[step].q_p
        for index, command in enumerate(commands):
            message = command[step]
            record.attitude_setpoint[row, 3 * index:3 * index + 3] = message.eta_desired
            record.thrust[row, index] = message.thrust
            record.torque[row, index] = (message.torque.x, message.torque.y, message.torque.z)
    missing = {topic: len(table) for topic, table in zip(RECORDED_TOPICS, (truth, reference, *commands))}
    return record, steps, missing


def recorded_real_time_factor(messages: dict, wall_times_ns: list[int], dt: float) -> float:
    """Simulated seconds per wall second, between the first and last recorded ground-truth states.

    wall_times_ns: when the recorder received each of those states (`recorder_node.publish_times`),
    in the same order; the log times are simulated time."""
    states = messages.get("/fpr/state_truth", [])
    if len(states) < 2 or len(wall_times_ns) != len(states):
        return float("nan")
    first, last = states[0][1], states[-1][1]
    wall = (wall_times_ns[-1] - wall_times_ns[0]) * 1e-9
    return (int(last.step) - int(first.step)) * dt / wall if wall > 0 else float("inf")


def check_steps(steps: list[int]) -> str:
    """'' if the steps run from the first without a gap, else what is missing."""
    if not steps:
        return "no complete step recorded"
    gaps = np.flatnonzero(np.diff(steps) != 1)
    if gaps.size:
        return (f"{gaps.size} gap(s) in the recorded steps, first after step {steps[gaps[0]]} "
                f"(next {steps[gaps[0] + 1]})")
    return ""


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)

    from fpr_control.config_files import config_path
    from fpr_control.parameters import ParameterError, RobotParameters, load_plant_overrides, plant_parameters
    from fpr_control.trajectory import Mission, MissionError
    from fpr_sim import report

    try:
        params = RobotParameters.from_yaml(args.params or config_path("params.yaml"))
        mission = Mission.from_yaml(args.mission or config_path("mission_paper.yaml"))
        overrides = load_plant_overrides(args.plant_params) if args.plant_params else None
        plant_parameters(params, overrides)   # refuse a bad combination before starting anything
    except (ParameterError, MissionError, FileNotFoundError) as error:
        print(f"fpr-demo: {error}", file=sys.stderr)
        return 2
    out = args.out
    recording = out / "recording"
    try:
        out.mkdir(parents=True, exist_ok=True)
        if not args.no_record:
            prepare_recording_folder(recording)
    except (OSError, FileExistsError) as error:
        print(f"fpr-demo: {error}", file=sys.stderr)
        return 2
    limit = args.duration if args.duration is not None else mission.duration
    options = StackOptions(mission=str(args.mission or ""), plant_params=str(args.plant_params or ""), seed=args.seed, noise=True, drag=True, lockstep=True,
                           record="" if args.no_record else str(recording),
                           record_topics=() if args.no_record else record_topics(args.lean_recording), monitored=True)
    nodes = options.nodes(args.params)
    log_path = out / "launch.log"
    print(f"fpr-demo: section V run on the ROS 2 stack ({len(nodes)} processes, lockstep at "
          f"{params.control_rate_hz:g} Hz, noise and drag on, seed {args.seed}), {limit:g} s simulated; "
          f"node output in {log_path}")

    with open(log_path, "w", buffering=1) as log, \
            Stack(nodes, output=log, announce=log, monitor=options.monitored).stopping_on_signals() as stack:
        wall_start = time.monotonic()
        reason = "?"
        stalled = False
        try:
            stack.start()
            last_progress, last_sim = time.monotonic(), None
            tty, last_line = sys.stdout.isatty(), 0.0
            while True:
                reason = stack.wait(timeout=0.5, sim_time=limit, until_done=args.duration is None)
                monitor = stack.monitor
                sim = monitor.sim_time
                rtf = monitor.real_time_factor()
                now = time.monotonic()
                line = (f"  sim {sim if sim is not None else 0.0:7.3f} s / {limit:g} s"
                        f"  ({100.0 * (sim or 0.0) / limit:5.1f} %)"
                        f"  real-time factor {rtf:5.2f}" if rtf is not None else
                        f"  sim {sim if sim is not None else 0.0:7.3f} s / {limit:g} s  (starting)")
                if tty:
                    print(f"\r{line}  wall {now - wall_start:6.1f} s ", end="", flush=True)
                elif now - last_line >= 5.0 or reason != "timeout":  # a log, not a terminal: a line every 5 s
                    print(f"{line}  wall {now - wall_start:6.1f} s", flush=True)
                    last_line = now
                if reason != "timeout":
                    break
                if sim != last_sim:
                    last_progress, last_sim = now, sim
                elif now - last_progress > STALL_SECONDS:
                    stalled = True
                    break
            if tty:
                print()
        finally:
            report_codes = stack.stop()
        wall = time.monotonic() - wall_start

    if stack.failure is not None:
        print(f"fpr-demo: {stack.failure_message()} (see {log_path})", file=sys.stderr)
        return 1
    if stalled:
        print(f"fpr-demo: simulated time stuck at {stack.monitor.sim_time} s for {STALL_SECONDS:g} s; "
              f"stack stopped (see {log_path})", file=sys.stderr)
        return 1
    interrupted = stack.signals_seen
    if interrupted:
        print(f"fpr-demo: interrupted at simulated time {stack.monitor.sim_time} s; reporting what was recorded")
    print(f"fpr-demo: stack stopped ({reason}) after {wall:.1f} s wall; live real-time factor "
          f"{stack.monitor.real_time_factor() or float('nan'):.2f}")
    if args.no_record:
        return 0
    if report_codes.get("recorder") not in (0,) or not (recording / "metadata.yaml").is_file():
        print(f"fpr-demo: the recorder did not close {recording} cleanly (exit code "
              f"{report_codes.get('recorder')}); see {log_path}", file=sys.stderr)
        return 1

    from .recorder_node import publish_times, read_metadata, read_recording

    started = time.monotonic()
    messages = read_recording(recording, RECORDED_TOPICS)
    record, steps, counts = build_record(messages, params.dt, limit)
    problem = check_steps(steps)
    if steps and steps[0] != 0:
        firsts = ", ".join(f"{topic} {min((int(m.step) for _t, m in messages.get(topic, [])), default='none')}"
                           for topic in RECORDED_TOPICS)
        problem = problem or f"the recording starts at step {steps[0]}, not 0 (first step of {firsts})"
    metadata = read_metadata(recording)
    print(f"fpr-demo: read {sum(len(v) for v in messages.values())} messages of {metadata['message_count']} "
          f"recorded in {time.monotonic() - started:.1f} s; {len(steps)} complete steps "
          f"({', '.join(f'{t} {n}' for t, n in counts.items())})")
    if problem:
        print(f"fpr-demo: incomplete recording: {problem}", file=sys.stderr)
        if len(steps) < 2:
            return 1
    real_time_factor = recorded_real_time_factor(messages, publish_times(recording, "/fpr/state_truth"), params.dt)
    summary = report.summarise(record, args.seed, real_time_factor, params, overrides)
    path = report.write_summary(summary, out)
    plots = [] if args.no_plots else report.plot(record, out)
    print(report.table(summary))
    print(f"wrote {path}" + "".join(f", {p.name}" for p in plots) + f"; recording in {recording}")
    if problem:
        return 1
    expected = int(round(limit / params.dt))
    if not interrupted and len(steps) < expected:
        print(f"fpr-demo: only {len(steps)} of the {expected} steps were recorded", file=sys.stderr)
        return 1
    return 130 if interrupted else 0


if __name__ == "__main__":
    sys.exit(main())

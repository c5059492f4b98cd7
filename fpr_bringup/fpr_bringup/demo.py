"""`fpr-demo` (`make demo`): the paper's section V run on the full multi-process ROS 2 stack, recorded, then reported.

1. Starts the stack (simulator in lockstep, passive controller, three attitude controllers, the
   recorder) with the shipped params.yaml and mission_paper.yaml, noise and drag on unless
   `--no-noise` / `--no-drag` (`fpr_bringup.stack_processes.Stack`); `--use-sim-time`,
   `--log-level` and `--free-running` as for fpr-launch; the nodes' output goes to
   `<out>/launch.log`. Free-running, the plant steps on the wall clock whether the controllers kept
   up or not, and the errors are those of the steps they answered.
2. Shows progress on one line, twice a second: simulated time (from /fpr/controller_status and
   /clock) and the real-time factor (simulated seconds per wall second since the first status).
3. The simulator holds at the mission's end (or at `--duration` seconds of simulated time);
   the demo then shuts the stack down (the recorder last); the recorder closes
   `<out>/recording/`, every fpr topic (the markers included) but the 1 kHz critical path
   (`--record-critical-path` adds it, `--lean-recording` keeps only a few) as a rosbag2 recording
   in MCAP storage, on the simulation clock (Foxglove, PlotJuggler, `ros2 bag play`).
4. From the recording builds the run record (one row per control step, by step: ground truth,
   eta_i^d, u1, tau and the true contact wrench from /fpr/plant_log, q_p^d from /fpr/reference_log,
   each a block of 10 steps per message, so the recorder wakes 200 times a second, not 5000), and
   writes, as `fpr-paper-sim` does, `<out>/summary.json` (same keys), the plots of Figs. 6-8, and
   prints the error table against Table II; summary.json's `stack_options` records noise, drag,
   use_sim_time and log_level, and with `--scene` (the true world's, the simulator's only) its
   `scene` block the largest contact force and the steps in contact, as `fpr-paper-sim --scene`
   writes them. real_time_factor = simulated duration / wall duration between the first and the
   last recorded ground-truth state (their reception times, which the recorder keeps on its
   wall-clock channel).

With `--px4` (docs/px4.md, step 8) three PX4 SITL autopilots fly the drones: px4_simulator
replaces the simulator, the MAVLink bridge streams the setpoints, and the three PX4 instances are
started from `--px4-bin` (working folders in `<out>/px4/` unless `--px4-run-dir`) or by the user.
The demo switches them to OFFBOARD and arms them once they accept (the plant is held until then, and
the stall watch waits), and adds to summary.json a `px4` block: the share of exchanges at which a PX4
answered late and the per-instance counters, from the simulator's last recorded /diagnostics. The
real-time factor then counts from the last recorded state of the held first step.

Exit status: 0 on success, 1 if a node died, the stack stalled, the PX4s could not be armed or the
recording is incomplete, 2 for bad options.
"""
from __future__ import annotations

import argparse
import shutil
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from fpr_control.common import cli_types
from fpr_control.interface.ros_interface import (CONTACT_ESTIMATE_TOPIC, CONTACT_WRENCH_TOPIC, PLANT_LOG_TOPIC,
                                                 REFERENCE_LOG_TOPIC, TRUTH_TOPIC)
from fpr_control.interface.step_log import PLANT_LOG_COLUMNS, PLANT_LOG_OPTIONAL, REFERENCE_LOG_COLUMNS, unpack_blocks

from .launch_arguments import add_px4_arguments, add_scene_argument, add_stack_arguments, px4_options
from .stack_monitor import PX4_TAKE_OFF_TIMEOUT_S, take_off_px4
from .stack_processes import Stack
from .stack import StackOptions

# The run record's sources (every step, a block per message) and the ground truth (its reception times give the
# real-time factor).
RECORDED_TOPICS = (PLANT_LOG_TOPIC, REFERENCE_LOG_TOPIC, TRUTH_TOPIC)
STALL_SECONDS = 60.0  # wall seconds without simulated-time progress before the demo gives up


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fpr-demo", description=__doc__.splitlines()[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--duration", type=cli_types.duration_s, default=None,
                        help="simulated seconds to run (default: the whole mission)")
    parser.add_argument("--seed", type=cli_types.seed, default=0, help="measurement-noise seed (default 0)")
    parser.add_argument("--mission", type=cli_types.existing_file, default=None,
                        help="mission YAML (default: fpr_control/config/mission_paper.yaml)")
    parser.add_argument("--params", type=cli_types.existing_file, action="append", default=None, metavar="FILE",
                        help="ROS 2 parameter file (default: fpr_control/config/params.yaml); repeated, each later "
                             "file replaces the keys it holds, as fpr-paper-sim's, e.g. --params params.yaml "
                             "--params tool_probe.yaml: every node gets the files in that order")
    parser.add_argument("--plant-params", type=cli_types.existing_file, default=None, metavar="FILE",
                        help="partial parameter file: the true world (masses, inertias, geometry, joint offset, "
                             "drag, noise) where it differs from the controllers' model; the simulator only")
    add_scene_argument(parser)
    parser.add_argument("--out", type=cli_types.writable_folder, default=Path("results"),
                        help="output folder (default results/)")
    add_stack_arguments(parser)  # --no-noise, --no-drag, --use-sim-time, --log-level, --layout: fpr-launch's own
    parser.add_argument("--no-record", action="store_true",
                        help="run without the recorder (progress and real-time factor only, no report)")
    parser.add_argument("--no-plots", action="store_true", help="write summary.json without the figures")
    recording = parser.add_mutually_exclusive_group()
    recording.add_argument("--lean-recording", action="store_true",
                           help="record only what the report needs plus status, /clock, poses and diagnostics "
                                "(default: every fpr topic but the 1 kHz critical path, the markers included)")
    recording.add_argument("--record-critical-path", action="store_true",
                           help="also record the critical path, /fpr/state and each drone's setpoint and command "
                                "at every step (default: not, the plant log holds the inputs of every step; "
                                "these 7 messages per step cost the stack about half its speed)")
    add_px4_arguments(parser, launcher=False)
    return parser


def time_left(sim: float | None, limit: float, rtf: float | None) -> str:
    """'about 1 min 05 s left': the wall time the rest of the run takes at the current real-time factor."""
    if sim is None or not rtf or rtf <= 0.0:
        return "time left unknown"
    seconds = max(limit - sim, 0.0) / rtf
    minutes, rest = divmod(int(round(seconds)), 60)
    return f"about {minutes} min {rest:02d} s left" if minutes else f"about {rest} s left"


def stack_options(args: argparse.Namespace, recording: Path, px4: dict, limit: float) -> StackOptions:
    """The stack fpr-demo starts: lockstep unless --free-running, holding at `limit` (--duration, or the mission's
    end), watched, recording to `recording` unless --no-record."""
    return StackOptions(mission=str(args.mission or ""), plant_params=str(args.plant_params or ""), scene=args.scene,
                        seed=args.seed,
                        noise=not args.no_noise, drag=not args.no_drag, lockstep=not args.free_running,
                        duration=limit, record="" if args.no_record else str(recording),
                        record_topics=() if args.no_record else record_topics(args.lean_recording,
                                                                              args.record_critical_path),
                        use_sim_time=args.use_sim_time, log_level=args.log_level, layout=args.layout,
                        monitored=True, **px4)


def run_options(options: StackOptions) -> dict:
    """summary.json's `stack_options`: what changes a run's physics or its nodes beyond the parameter files."""
    return {"noise": options.noise, "drag": options.drag, "use_sim_time": options.use_sim_time,
            "log_level": options.log_level, "layout": options.layout, "lockstep": options.lockstep}


def record_topics(lean: bool, critical_path: bool = False) -> tuple[str, ...]:
    """The recorder's topics: its default list (every fpr topic) less the critical path unless `critical_path`;
    with `lean` only what the report needs and a few low-rate topics."""
    from .recorder_node import CRITICAL_PATH_TOPICS, DEFAULT_TOPICS

    if critical_path:
        return ()  # the recorder's default list
    if not lean:
        return tuple(topic for topic in DEFAULT_TOPICS if topic not in CRITICAL_PATH_TOPICS)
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
    """RunRecord rows for every step that both the plant log and the reference log hold (the first row of a step
    wins), up to limit_s; also the steps and how many steps each log held."""
    from fpr_sim.loop.report import RunRecord

    plant_steps, plant = unpack_blocks((m for _t, m in messages.get(PLANT_LOG_TOPIC, [])), PLANT_LOG_COLUMNS,
                                       PLANT_LOG_OPTIONAL)
    reference_steps, reference = unpack_blocks((m for _t, m in messages.get(REFERENCE_LOG_TOPIC, [])),
                                               REFERENCE_LOG_COLUMNS)
    steps = np.intersect1d(plant_steps, reference_steps)
    if limit_s is not None:
        steps = steps[steps * dt < limit_s - 1e-9]
    rows, reference_rows = np.searchsorted(plant_steps, steps), np.searchsorted(reference_steps, steps)
    record = RunRecord.allocate(len(steps))
    record.time[:] = steps * dt
    record.coordinates[:] = plant["q"][rows]
    record.reference[:] = reference["q_p"][reference_rows]
    record.attitude_setpoint[:] = plant["eta_desired"][rows]
    record.thrust[:] = plant["thrust"][rows]
    record.torque[:] = plant["torque"][rows].reshape(-1, 3, 3)
    record.contact_wrench[:] = plant["contact_wrench"][rows]
    counts = {PLANT_LOG_TOPIC: len(plant_steps), REFERENCE_LOG_TOPIC: len(reference_steps)}
    return record, [int(step) for step in steps], counts


def recorded_estimate_error(messages: dict, rate_hz: float) -> dict:
    """`report.estimate_error` of the recorded contact wrench estimate against the recorded truth, at the steps both
    were published (every 10 steps by default), in the tool frame's axes (the estimate's at the measured attitude,
    the truth's at the true one); {} if the controller published no estimate (no tool, or not recorded)."""
    from fpr_control.interface.wrench_messages import wrench_vector
    from fpr_sim.loop import report

    def by_step(topic: str) -> dict[int, np.ndarray]:
        return {round((m.header.stamp.sec + m.header.stamp.nanosec * 1e-9) * rate_hz): wrench_vector(m)
                for _t, m in messages.get(topic, [])}

    truth, estimate = by_step(CONTACT_WRENCH_TOPIC), by_step(CONTACT_ESTIMATE_TOPIC)
    if not estimate:
        return {}
    steps = sorted(set(truth) & set(estimate))
    return report.estimate_error(np.array([truth[k] for k in steps]), np.array([estimate[k] for k in steps]))


def recorded_real_time_factor(messages: dict, wall_times_ns: list[int], dt: float) -> float:
    """Simulated seconds per wall second, between the last recorded ground-truth state of the first step (with
    PX4 in the loop that step is held, and published again, while the PX4s boot and arm) and the last one.

    wall_times_ns: when the recorder received each of those states (`recorder_node.reception_times`),
    in the same order; the log times are simulated time."""
    states = messages.get("/fpr/state_truth", [])
    if len(states) < 2 or len(wall_times_ns) != len(states):
        return float("nan")
    moved = next((index for index, (_log, state) in enumerate(states) if state.step != states[0][1].step), None)
    if moved is None:
        return float("nan")
    first, last = states[moved - 1][1], states[-1][1]
    wall = (wall_times_ns[-1] - wall_times_ns[moved - 1]) * 1e-9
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


def px4_summary(messages: dict) -> dict:
    """The simulator's PX4 link counters (px4_*) from its last recorded /diagnostics status ({} if none)."""
    for _log_time, array in reversed(messages.get("/diagnostics", [])):
        for status in array.status:
            values = {item.key: item.value for item in status.values}
            if "px4_late_share" in values:
                return {key: _value(text) for key, text in values.items() if key.startswith("px4_")}
    return {}


def _value(text: str):
    """A diagnostics value (always a string) as the number or flag it spells, else the string."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return {"True": True, "False": False}.get(text, text)


@dataclass
class Flight:
    """How the stack's run ended: what stopped it, whether it stalled or the PX4s refused, the recorder's exit."""

    reason: str = "?"
    stalled: bool = False
    take_off_failure: str = ""
    wall_s: float = 0.0
    exit_codes: dict = field(default_factory=dict)


def progress_line(sim: float | None, limit: float, rtf: float | None, holding: bool) -> str:
    done = f"  sim {sim if sim is not None else 0.0:7.3f} s / {limit:g} s"
    if rtf is not None and not holding:
        return (f"{done}  ({100.0 * (sim or 0.0) / limit:5.1f} %)  real-time factor {rtf:5.2f}  "
                f"{time_left(sim, limit, rtf)}")
    return f"{done}  " + ("(PX4 booting: waiting for OFFBOARD and arming)" if holding else "(starting)")


def fly(stack: Stack, args: argparse.Namespace, limit: float, log) -> Flight:
    """Start the stack, show progress until the simulated time, the mission's end, a stall or a signal; stop it."""
    flight = Flight()
    wall_start = time.monotonic()
    take_off: list[str] = []  # '' once the PX4s are in OFFBOARD and armed, else why not
    taking_off = threading.Thread(target=lambda: take_off.append(take_off_px4(
        stack.monitor, PX4_TAKE_OFF_TIMEOUT_S, lambda text: print(f"fpr-demo: {text}", file=log, flush=True),
        stop=stack.stopping)), name="fpr-demo-px4-take-off", daemon=True)
    try:
        stack.start()
        if args.px4:
            taking_off.start()
        last_progress, last_sim = time.monotonic(), None
        tty, last_line = sys.stdout.isatty(), 0.0
        while True:
            flight.reason = stack.wait(timeout=0.5, sim_time=limit, until_done=args.duration is None)
            sim = stack.monitor.sim_time
            now = time.monotonic()
            if take_off and take_off[0]:
                stack.request_stop()
            holding = taking_off.is_alive()
            line = progress_line(sim, limit, stack.monitor.real_time_factor(), holding)
            if tty:
                print(f"\r{line}  wall {now - wall_start:6.1f} s ", end="", flush=True)
            elif now - last_line >= 5.0 or flight.reason != "timeout":  # a log, not a terminal: a line every 5 s
                print(f"{line}  wall {now - wall_start:6.1f} s", flush=True)
                last_line = now
            if flight.reason != "timeout":
                break
            if sim != last_sim or holding:  # the plant is held while the PX4s boot and arm
                last_progress, last_sim = now, sim
            elif now - last_progress > STALL_SECONDS:
                flight.stalled = True
                break
        if tty:
            print()
    finally:
        flight.exit_codes = stack.stop()
    flight.wall_s = time.monotonic() - wall_start
    flight.take_off_failure = take_off[0] if take_off else ""
    return flight


def report_recording(recording: Path, args: argparse.Namespace, params, overrides, options: StackOptions,
                     limit: float, interrupted: bool) -> int:
    """Read the recording back, check its steps, write summary.json, the figures and the table; the exit code."""
    from fpr_sim.loop import report

    from .recorder_node import read_metadata, read_recording, reception_times

    started = time.monotonic()
    messages = read_recording(recording, RECORDED_TOPICS + (("/diagnostics",) if args.px4 else ())
                              + ((CONTACT_WRENCH_TOPIC, CONTACT_ESTIMATE_TOPIC) if args.scene else ()))
    record, steps, counts = build_record(messages, params.dt, limit)
    # Free-running, a controller that fell behind skips states: the errors are those of the steps it answered.
    problem = check_steps(steps) if options.lockstep else "" if steps else "no complete step recorded"
    if steps and steps[0] != 0:
        firsts = ", ".join(f"{topic} {min((int(m.first_step) for _t, m in messages.get(topic, [])), default='none')}"
                           for topic in (PLANT_LOG_TOPIC, REFERENCE_LOG_TOPIC))
        problem = problem or f"the recording starts at step {steps[0]}, not 0 (first step of {firsts})"
    metadata = read_metadata(recording)
    print(f"fpr-demo: read {sum(len(v) for v in messages.values())} messages of {metadata['message_count']} "
          f"recorded in {time.monotonic() - started:.1f} s; {len(steps)} complete steps "
          f"({', '.join(f'{t} {n}' for t, n in counts.items())})")
    if problem:
        print(f"fpr-demo: incomplete recording: {problem}", file=sys.stderr)
        if len(steps) < 2:
            return 1
    real_time_factor = recorded_real_time_factor(messages, reception_times(recording), params.dt)
    summary = report.summarise(record, args.seed, real_time_factor, params, overrides)
    summary["stack_options"] = run_options(options)
    if args.scene:
        summary["scene"] = report.contact_summary(record, scene_source(args.scene, params, overrides))
        summary["scene"].update(recorded_estimate_error(messages, params.control_rate_hz))
    if args.px4:
        summary["px4"] = px4_summary(messages)
        print(f"fpr-demo: PX4 in the loop: late answers at {summary['px4'].get('px4_late_share', 'unknown')} of "
              f"{summary['px4'].get('px4_exchanges', '?')} exchanges (from the last recorded /diagnostics)")
    path = report.write_summary(summary, args.out)
    plots = [] if args.no_plots else report.plot(record, args.out)
    print(report.table(summary))
    print(f"wrote {path}" + "".join(f", {p.name}" for p in plots) + f"; recording in {recording}")
    if problem:
        return 1
    expected = int(round(limit / params.dt))
    if not options.lockstep:
        print(f"fpr-demo: free-running: the controllers answered {len(steps)} of the {counts[PLANT_LOG_TOPIC]} "
              "steps the plant took; the errors are those of the answered steps")
    elif not interrupted and len(steps) < expected:
        print(f"fpr-demo: only {len(steps)} of the {expected} steps were recorded", file=sys.stderr)
        return 1
    return 130 if interrupted else 0


def read_run_inputs(args: argparse.Namespace) -> tuple | None:
    """(parameters, mission, plant overrides) of the options, checked together before anything starts; None
    (the reason on stderr) if one is refused."""
    from fpr_control.common.config_files import config_path
    from fpr_control.common.parameters import ParameterError, RobotParameters, load_plant_overrides, plant_parameters
    from fpr_control.maths.trajectory import Mission, MissionError
    from fpr_control.interface.ros_interface import refuse_other_drone_counts

    try:
        params = RobotParameters.from_yaml(*(args.params or [config_path("params.yaml")]))
        mission = Mission.from_yaml(args.mission or config_path("mission_paper.yaml"))
        overrides = load_plant_overrides(args.plant_params) if args.plant_params else None
        plant_parameters(params, overrides)   # refuse a bad combination before starting anything
        refuse_other_drone_counts(params, "ROS stack")
        if args.scene:
            scene_source(args.scene, params, overrides)   # a missing or malformed scene too
    except (ParameterError, MissionError, FileNotFoundError) as error:
        print(f"fpr-demo: {error}", file=sys.stderr)
        return None
    return params, mission, overrides


def scene_source(scene: str, params, overrides) -> str:
    """The source of the simulator's scene: the file, moved by the true world's scene.offset (as Plant does)."""
    from fpr_control.common.parameters import plant_parameters
    from fpr_sim.plant.scene import load_scene

    return load_scene(scene).moved(plant_parameters(params, overrides).scene_offset).source


def flight_failure(stack: Stack, flight: Flight, log_path: Path) -> str:
    """Why the flight failed (a node died, the PX4s did not take off, the simulated time stalled); '' if not."""
    if stack.failure is not None:
        return f"{stack.failure_message()} (see {log_path})"
    if flight.take_off_failure:
        return f"{flight.take_off_failure} (see {log_path})"
    if flight.stalled:
        return (f"simulated time stuck at {stack.monitor.sim_time} s for {STALL_SECONDS:g} s; "
                f"stack stopped (see {log_path})")
    return ""


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        px4 = px4_options(args)
    except ValueError as error:
        parser.error(str(error))
    if px4.get("px4_bin") and not px4["px4_run_dir"]:
        px4["px4_run_dir"] = str((args.out / "px4").resolve())

    inputs = read_run_inputs(args)
    if inputs is None:
        return 2
    params, mission, overrides = inputs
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
    options = stack_options(args, recording, px4, limit)
    try:
        nodes = options.nodes(args.params) + options.processes()
    except (FileNotFoundError, ValueError) as error:  # a bad PX4 SITL file or binary
        print(f"fpr-demo: {error}", file=sys.stderr)
        return 2
    log_path = out / "launch.log"
    print(f"fpr-demo: section V run on the ROS 2 stack ({len(nodes)} processes, "
          f"{'lockstep' if options.lockstep else 'free-running'} at "
          f"{params.control_rate_hz:g} Hz, noise {'on' if options.noise else 'off'}, drag "
          f"{'on' if options.drag else 'off'}, seed {args.seed}"
          + (", three PX4 SITL autopilots in the loop" if args.px4 else "") + f"), {limit:g} s simulated; "
          f"node output in {log_path}")

    with open(log_path, "w", buffering=1) as log, \
            Stack(nodes, output=log, announce=log, monitor=options.monitored,
                  watch_px4=args.px4).stopping_on_signals() as stack:
        flight = fly(stack, args, limit, log)

    failure = flight_failure(stack, flight, log_path)
    if failure:
        print(f"fpr-demo: {failure}", file=sys.stderr)
        return 1
    interrupted = bool(stack.signals_seen)
    if interrupted:
        print(f"fpr-demo: interrupted at simulated time {stack.monitor.sim_time} s; reporting what was recorded")
    print(f"fpr-demo: stack stopped ({flight.reason}) after {flight.wall_s:.1f} s wall; live real-time factor "
          f"{stack.monitor.real_time_factor() or float('nan'):.2f}")
    if args.no_record:
        return 0
    if flight.exit_codes.get("recorder") not in (0,) or not (recording / "metadata.yaml").is_file():
        print(f"fpr-demo: the recorder did not close {recording} cleanly (exit code "
              f"{flight.exit_codes.get('recorder')}); see {log_path}", file=sys.stderr)
        return 1
    return report_recording(recording, args, params, overrides, options, limit, interrupted)


if __name__ == "__main__":
    sys.exit(main())

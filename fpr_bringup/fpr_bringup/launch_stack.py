"""`fpr-launch`: start the fpr stack as separate processes, what `ros2 launch fpr_bringup fpr.launch.py` does on a full
install.

Every node of `fpr_bringup.stack.stack_description()` runs from `<prefix>/lib/<pkg>/<exe>` (the
prefix found with ament_index `get_package_prefix`, as `ros2 run` does) with its namespace and the
parameter file. Each output line (stdout and stderr of the node, merged) is printed prefixed with
`[<node label>]`.

Shutdown: Ctrl-C (SIGINT) or SIGTERM sends SIGINT to every node (the recorder last, once the
nodes it records are down), waits up to `--shutdown-timeout` seconds, then SIGTERM, then SIGKILL (each node runs in
its own process group, so a terminal's
Ctrl-C reaches the nodes once, through the launcher). A second Ctrl-C skips the wait. The nodes
also get SIGTERM if the launcher itself dies (Linux parent-death signal), so none is orphaned.

If any node exits while the stack runs, the others are stopped and `fpr-launch` exits 1, naming the
node and its exit code. Exit 0 after Ctrl-C / SIGTERM or `--duration`; 2 for bad options.

`--duration S` simulates exactly S seconds: the simulator holds at step S x control rate (its
`max_steps`), and the stack stops once the monitor sees that simulated time, on /clock (re-sent while
the simulator holds, so a monitor that matched late still sees it) or on the passive controller's
`/fpr/controller_status` (header stamp = step * dt, every `status_every_steps` steps). Both run at
1/10 of the control rate or less by default, so watching them costs the machine little.
`--until-done` stops it when the status reports mission_state 'done'. Free-running, the simulated
time follows the wall clock only as fast as the machine steps the plant, and a plant that refused to
step ends the run (the simulator exits, `fpr-launch` exits 1 with its reason); `--duration S` is
bounded on the wall clock too: at most S / FREE_RUNNING_MIN_RTF + STARTUP_ALLOWANCE_S wall seconds,
after which the stack stops and `fpr-launch` exits 1, saying how far the simulation got.

Python API (used by the tests and `fpr-demo`; `fpr_bringup.stack_processes`, the monitor `fpr_bringup.stack_monitor`):

    with Stack(StackOptions(max_steps=2000).nodes()) as stack:   # start() on enter, stop() on exit
        reason = stack.wait(timeout=30.0, sim_time=1.0)           # 'sim_time', 'done', 'died', 'stop', 'timeout'
        print(stack.monitor.sim_time, stack.failure)              # failure: (label, returncode) or None
"""
from __future__ import annotations

import argparse
import signal
import sys
import threading

from fpr_control.common import cli_types

from .launch_arguments import add_px4_arguments, add_scene_argument, add_stack_arguments, px4_options
from .stack import ProcessSpec, StackOptions, describe
from .stack_monitor import PX4_TAKE_OFF_TIMEOUT_S, take_off_px4
from .stack_processes import Stack, executable_path

FREE_RUNNING_MIN_RTF = 0.5  # free-running: a --duration not reached at half real time is a failed run
STARTUP_ALLOWANCE_S = 120.0  # wall seconds for the nodes to start (a cold kernel cache compiles for a minute or more)


def free_running_wall_limit(duration_s: float) -> float:
    """The wall seconds a free-running stack gets to simulate `duration_s`."""
    return duration_s / FREE_RUNNING_MIN_RTF + STARTUP_ALLOWANCE_S


# ---------------------------------------------------------------------- command line
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fpr-launch", description=__doc__.splitlines()[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="Exit status: 0 after Ctrl-C/SIGTERM/--duration, 1 if a node died "
                                            "(e.g. the simulator, when its plant refused to step) or a free-running "
                                            "--duration was not reached in time, 2 for bad options.")
    parser.add_argument("--params", type=cli_types.existing_file, action="append", default=None, metavar="FILE",
                        help="ROS 2 parameter file (default: fpr_control/config/params.yaml); repeated, each later "
                             "file replaces the keys it holds, as fpr-paper-sim's, e.g. --params params.yaml "
                             "--params tool_probe.yaml: every node gets the files in that order")
    parser.add_argument("--mission", type=cli_types.existing_file, default=None,
                        help="mission YAML for the simulator's start and the passive controller "
                             "(default: fpr_control/config/mission_paper.yaml)")
    parser.add_argument("--plant-params", type=cli_types.existing_file, default=None, metavar="FILE",
                        help="partial parameter file: the true world (masses, inertias, geometry, joint offset, "
                             "drag, noise) where it differs from the controllers' model; the simulator only")
    add_scene_argument(parser)
    parser.add_argument("--seed", type=cli_types.seed, default=0, help="measurement-noise seed (default 0)")
    add_stack_arguments(parser)
    parser.add_argument("--max-steps", type=cli_types.non_negative_int, default=0,
                        help="the simulator stops stepping after N steps (nodes stay up; 0 = unlimited)")
    parser.add_argument("--record", type=cli_types.new_folder, default=None, metavar="DIR",
                        help="also start the recorder, writing an MCAP rosbag2 folder DIR (must not exist: rosbag2 "
                             "refuses to overwrite a recording)")
    parser.add_argument("--duration", type=cli_types.duration_s, default=None, metavar="S",
                        help="simulate exactly S seconds (the simulator holds there), then stop the stack")
    parser.add_argument("--until-done", action="store_true",
                        help="stop when /fpr/controller_status reports mission_state 'done'")
    parser.add_argument("--shutdown-timeout", type=cli_types.positive_float, default=10.0,
                        help="seconds to wait after SIGINT before SIGTERM/SIGKILL (default 10)")
    parser.add_argument("--view", action="store_true",
                        help="also the viewer node: the robot live in the browser (MeshCat on 127.0.0.1; its URL "
                             "is in the viewer's first log line), drawn from the ground truth off the 1 kHz path")
    parser.add_argument("--list", action="store_true", help="print the stack (nodes, parameters) and exit")
    add_px4_arguments(parser)
    return parser


def options_from_args(args: argparse.Namespace) -> StackOptions:
    return StackOptions(mission=str(args.mission) if args.mission else "",
                        plant_params=str(args.plant_params) if args.plant_params else "", scene=args.scene,
                        seed=args.seed,
                        noise=not args.no_noise,
                        drag=not args.no_drag, lockstep=not args.free_running, max_steps=args.max_steps,
                        duration=args.duration or 0.0,
                        record=str(args.record) if args.record else "", use_sim_time=args.use_sim_time,
                        log_level=args.log_level, layout=args.layout, view=args.view,
                        monitored=args.duration is not None or args.until_done or args.px4_arm,
                        **px4_options(args))


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        options = options_from_args(args)
        nodes = options.nodes(args.params) + options.processes()
        # --duration past --max-steps: the simulator holds at max_steps, so the stack stops there
        hold = options.hold_time(args.params) if args.duration is not None else None
        stop_time = args.duration if hold is None else min(args.duration, hold)
    except (FileNotFoundError, ValueError) as error:  # a bad parameter file is a ValueError too
        print(f"fpr-launch: {error}", file=sys.stderr)
        return 2
    if args.list:
        print_stack(nodes)
        return 0

    stack = Stack(nodes, monitor=options.monitored, shutdown_timeout=args.shutdown_timeout, watch_px4=args.px4_arm)
    with stack.stopping_on_signals():
        try:
            try:
                stack.start()
            except FileNotFoundError as error:
                print(f"fpr-launch: {error}", file=sys.stderr)
                return 2
            run_failure = run(stack, args, options.lockstep, stop_time)
        finally:
            stack.stop()
    return exit_status(stack, run_failure)


def print_stack(nodes: list) -> None:
    """--list: the stack's nodes and parameters, and each node's command line."""
    print(describe(nodes))
    for spec in nodes:
        if isinstance(spec, ProcessSpec):
            continue
        try:
            print(f"{spec.label}: {' '.join(spec.command(executable_path(spec)))}")
        except FileNotFoundError as error:
            print(f"{spec.label}: {error}")


def run(stack: Stack, args: argparse.Namespace, lockstep: bool, stop_time: float | None) -> list[str]:
    """Run the started stack (taking the PX4s off with --px4-arm) until it is to stop, and say why; returns why
    the run failed, if it did without a node dying (first reason first)."""
    run_failure: list[str] = []
    if args.px4_arm:
        def take_off() -> None:
            failure = take_off_px4(stack.monitor, PX4_TAKE_OFF_TIMEOUT_S, stack._say, stop=stack.stopping)
            if failure:
                run_failure.append(failure)
                stack.request_stop()

        threading.Thread(target=take_off, name="fpr-launch-px4-take-off", daemon=True).start()
    wall_limit = free_running_wall_limit(stop_time) if stop_time is not None and not lockstep else None
    reason = stack.wait(timeout=wall_limit, sim_time=stop_time, until_done=args.until_done)
    if reason == "timeout":
        reached = stack.monitor.sim_time or 0.0
        run_failure.append(f"--duration {stop_time:g}: the free-running simulation reached {reached:.3f} s "
                           f"in {wall_limit:g} wall seconds (it must run at {FREE_RUNNING_MIN_RTF:g} x "
                           "real time or faster)")
    if run_failure:
        stack._say(f"{run_failure[0]}; stopping the stack")
    elif reason == "died":
        stack._say(f"{stack.failure_message()}; stopping the others")
    elif reason == "stop":
        stack._say(f"{signal.Signals(stack.signals_seen[0]).name} received; stopping the stack")
    elif reason in ("sim_time", "done"):
        stack._say(f"simulated time {stack.monitor.sim_time:.3f} s"
                   + (" (mission done)" if reason == "done" else "") + "; stopping the stack")
    return run_failure


def exit_status(stack: Stack, run_failure: list[str]) -> int:
    """1 if a node died or the run failed (said on stderr), else 0; says how the stack stopped."""
    if stack.failure is not None:
        print(f"fpr-launch: {stack.failure_message()}", file=sys.stderr)
        return 1
    if run_failure:
        print(f"fpr-launch: {run_failure[0]}", file=sys.stderr)
        return 1
    if stack.escalated:
        stack._say(f"stopped, but {', '.join(stack.escalated)} needed SIGTERM/SIGKILL")
    else:
        stack._say("all nodes stopped")
    return 0

if __name__ == "__main__":
    sys.exit(main())

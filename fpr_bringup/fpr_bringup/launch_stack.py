"""`fpr-launch`: start the fpr stack as separate processes, what `ros2 launch fpr_bringup fpr.launch.py` does on a full install.

Every node of `fpr_bringup.stack.stack_description()` runs from `<prefix>/lib/<pkg>/<exe>` (the
prefix found with ament_index `get_package_prefix`, as `ros2 run` does) with its namespace and the
parameter file. Each output line (stdout and stderr of the node, merged) is printed prefixed with
`[<node label>]`.

Shutdown: Ctrl-C (SIGINT) or SIGTERM sends SIGINT to every node (the recorder last, once the
nodes it records are down), waits up to `--shutdown-timeout` seconds, then SIGTERM, then SIGKILL (each node runs in its own process group, so a terminal's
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

Python API (used by the tests and `fpr-demo`):

    with Stack(StackOptions(max_steps=2000).nodes()) as stack:   # start() on enter, stop() on exit
        reason = stack.wait(timeout=30.0, sim_time=1.0)           # 'sim_time', 'done', 'died', 'stop', 'timeout'
        print(stack.monitor.sim_time, stack.failure)              # failure: (label, returncode) or None
"""
from __future__ import annotations

import argparse
import collections
import contextlib
import ctypes
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import IO, Callable, Iterable, Sequence

import numpy as np
from fpr_control.common import cli_types

from .stack import DEFAULT_LAYOUT, LAYOUTS, NodeSpec, ProcessSpec, StackOptions, describe

_PR_SET_PDEATHSIG = 1
VEHICLE_COMMAND_SERVICE = "/fpr/vehicle_command"
PX4_TAKE_OFF_COMMANDS = ("offboard_start", "arm")
PX4_TAKE_OFF_TIMEOUT_S = 600.0  # wall seconds for the PX4s to boot and accept OFFBOARD and arming
PX4_ATTITUDE_AGREEMENT_RAD = 0.1  # PX4's estimate vs the simulator's measurement (noise 1e-2) before arming
FREE_RUNNING_MIN_RTF = 0.5  # free-running: a --duration not reached at half real time is a failed run
STARTUP_ALLOWANCE_S = 120.0  # wall seconds for the nodes to start (a cold kernel cache compiles for a minute or more)


def free_running_wall_limit(duration_s: float) -> float:
    """The wall seconds a free-running stack gets to simulate `duration_s`."""
    return duration_s / FREE_RUNNING_MIN_RTF + STARTUP_ALLOWANCE_S


def executable_path(spec: NodeSpec) -> str:
    """`<prefix of the package>/lib/<package>/<executable>`, as `ros2 run` finds it; FileNotFoundError if absent."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(spec.package)
    except PackageNotFoundError as error:
        raise FileNotFoundError(f"package '{spec.package}' of node '{spec.label}' not found in AMENT_PREFIX_PATH "
                                f"(build the workspace and source scripts/env.sh)") from error
    path = Path(prefix) / "lib" / spec.package / spec.executable
    if not (path.is_file() and os.access(path, os.X_OK)):
        raise FileNotFoundError(f"executable of node '{spec.label}' not found: {path}")
    return str(path)


def child_environment(base: dict[str, str] | None = None) -> dict[str, str]:
    env = dict(os.environ if base is None else base)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("PYTHONUNBUFFERED", "1")  # node output reaches the prefixer line by line
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


def _exit_description(code: int | None) -> str:
    if code is None:
        return "still running"
    if code < 0:
        try:
            return f"exit code {code} ({signal.Signals(-code).name})"
        except ValueError:
            return f"exit code {code}"
    return f"exit code {code}"


def _set_parent_death_signal() -> None:  # runs in the child between fork and exec
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):  # not Linux: the launcher's own clean-up still applies
        pass


class NodeProcess:
    """One running node (or other process of the stack): its Popen, the thread prefixing its output, its last lines."""

    def __init__(self, spec: NodeSpec | ProcessSpec, command: list[str]) -> None:
        self.spec = spec
        self.label = spec.label
        self.command = command
        self.process: subprocess.Popen | None = None
        self.tail: collections.deque[str] = collections.deque(maxlen=20)
        self.reader: threading.Thread | None = None
        self.expected_exit = False  # set once we asked it to stop

    @property
    def pid(self) -> int | None:
        return self.process.pid if self.process else None

    @property
    def returncode(self) -> int | None:
        return self.process.poll() if self.process else None

    def signal(self, signum: int) -> None:
        """Signal the node's process group (the node and anything it started)."""
        if self.process is None or self.process.poll() is not None:
            return
        try:
            os.killpg(self.process.pid, signum)
        except ProcessLookupError:
            pass
        except PermissionError:  # pragma: no cover
            self.process.send_signal(signum)


class Monitor:
    """Watches /fpr/controller_status and /clock from a private rclpy context in a background thread; with `watch_px4`
    also each drone's attitude as the simulator measures it (/droneN/state) and as PX4 estimates it (the
    bridge's /droneN/telemetry/state), and calls /fpr/vehicle_command."""

    def __init__(self, watch_px4: bool = False) -> None:
        self.watch_px4 = watch_px4
        self.simulated_eta: dict[int, np.ndarray] = {}  # drone index -> latest measured Bryant angles
        self.px4_eta: dict[int, np.ndarray] = {}  # drone index -> latest PX4 estimate, through the bridge
        self.sim_time: float | None = None  # latest simulated time, of a status or of /clock (s)
        self.step: int | None = None
        self.mission_state: str = ""
        self.mission_time: float = 0.0
        self.first: tuple[float, float] | None = None  # (wall, sim) at the last status of the first step
        self.last: tuple[float, float] | None = None  # (wall, sim) at the latest status
        self.done_event = threading.Event()
        self.updated = threading.Event()
        self._context = None
        self._executor = None
        self._node = None
        self._thread: threading.Thread | None = None
        self._vehicle_client = None

    def start(self) -> None:
        import rclpy
        from fpr_msgs.msg import ControllerStatus, DroneState
        from fpr_msgs.srv import VehicleCommand
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock

        from fpr_control.interface.ros_interface import CONTROL_QOS

        self._context = rclpy.Context()
        rclpy.init(context=self._context, signal_handler_options=SignalHandlerOptions.NO)
        self._node = rclpy.create_node("fpr_launch_monitor", context=self._context,
                                       start_parameter_services=False, enable_rosout=False)
        self._node.create_subscription(ControllerStatus, "/fpr/controller_status", self._on_status, 10)
        self._node.create_subscription(Clock, "/clock", self._on_clock, 10)
        self._vehicle_client = self._node.create_client(VehicleCommand, VEHICLE_COMMAND_SERVICE)
        for index in (1, 2, 3) if self.watch_px4 else ():
            for topic, table in ((f"/drone{index}/state", self.simulated_eta),
                                 (f"/drone{index}/telemetry/state", self.px4_eta)):
                self._node.create_subscription(  # BEST_EFFORT: matches a publisher of either reliability
                    DroneState, topic, lambda m, i=index, t=table: t.__setitem__(i, np.array(m.eta, dtype=float)),
                    CONTROL_QOS)
        try:
            from rclpy.experimental import EventsExecutor
            self._executor = EventsExecutor(context=self._context)
        except ImportError:  # pragma: no cover - older rclpy
            from rclpy.executors import SingleThreadedExecutor
            self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, name="fpr-launch-monitor", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while self._context.ok():
                self._executor.spin_once(timeout_sec=0.1)
        except Exception:  # noqa: BLE001 - shutdown races end the thread, nothing else to do
            pass

    def _advance_sim_time(self, stamp) -> float:
        """Simulated time only moves on (a status may come after a later /clock)."""
        sim = stamp.sec + stamp.nanosec * 1e-9
        if self.sim_time is None or sim > self.sim_time:
            self.sim_time = sim
        return sim

    def _on_clock(self, message) -> None:
        self._advance_sim_time(message.clock)
        self.updated.set()

    def _on_status(self, message) -> None:
        now = time.monotonic()
        sim = self._advance_sim_time(message.header.stamp)
        self.step = int(message.step)
        self.mission_state, self.mission_time = message.mission_state, float(message.mission_time)
        if self.first is None or self.first[1] == sim:  # a held first step (PX4 booting) is not simulated time
            self.first = (now, sim)
        self.last = (now, sim)
        if message.mission_state == "done":
            self.done_event.set()
        self.updated.set()

    def vehicle_command(self, command: str, timeout: float = 10.0, drone_index: int = 0) -> tuple[bool, str]:
        """(success, message) of a /fpr/vehicle_command call to the MAVLink bridge (all drones by default);
        (False, why) if the service is not there or does not answer within `timeout`."""
        from fpr_msgs.srv import VehicleCommand

        if not self._vehicle_client.wait_for_service(timeout_sec=timeout):
            return False, f"no {VEHICLE_COMMAND_SERVICE} service within {timeout:g} s (is the MAVLink bridge up?)"
        done = threading.Event()
        future = self._vehicle_client.call_async(VehicleCommand.Request(drone_index=drone_index, command=command))
        future.add_done_callback(lambda _future: done.set())
        if not done.wait(timeout):
            future.cancel()
            return False, f"{command}: no answer from {VEHICLE_COMMAND_SERVICE} within {timeout:g} s"
        response = future.result()
        return bool(response.success), response.message

    def px4_attitude_disagreement(self) -> float | None:
        """Largest |PX4's estimated angle - the simulator's measured one| (rad, wrapped) over the three drones'
        Bryant angles; None until both came for every drone."""
        if len(self.simulated_eta) < 3 or len(self.px4_eta) < 3:
            return None
        worst = 0.0
        for index in (1, 2, 3):
            difference = np.angle(np.exp(1j * (self.px4_eta[index] - self.simulated_eta[index])))
            worst = max(worst, float(np.max(np.abs(difference))))
        return worst

    def real_time_factor(self) -> float | None:
        """Simulated seconds per wall second since the first status."""
        if self.first is None or self.last is None or self.last[0] - self.first[0] < 1e-3:
            return None
        return (self.last[1] - self.first[1]) / (self.last[0] - self.first[0])

    def stop(self) -> None:
        if self._context is None:
            return
        try:
            self._context.try_shutdown()
        except Exception:  # noqa: BLE001
            pass
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        try:
            self._executor.shutdown()
            self._node.destroy_node()
        except Exception:  # noqa: BLE001
            pass
        self._context = None


def take_off_px4(monitor: Monitor, timeout: float, say: Callable[[str], None], retry_s: float = 2.0,
                 stop: threading.Event | None = None) -> str:
    """Wait until PX4's attitude estimates agree with the simulator, then offboard_start, then arm, the three
    PX4s through the bridge, each retried every `retry_s` until accepted.

    The wait: PX4 accepts arming as soon as its estimator runs, before it has aligned the heading with the
    magnetometer (measured: armed 1.3 s after boot with a heading 90 deg off, which then flew the first
    second of the mission in the wrong directions), so the three estimates (the bridge's telemetry) must agree
    with the simulator's measured angles within PX4_ATTITUDE_AGREEMENT_RAD at two checks `retry_s` apart.
    OFFBOARD first: PX4 then arms straight into the bridge's attitude setpoints, with no moment in Hold's
    position control (px4_simulator holds the plant until all three are armed, and the controllers answer
    the held state, so the setpoint stream PX4 needs before OFFBOARD is there). Returns '' once both are
    accepted, else why not after `timeout` wall seconds (or when `stop` is set). `monitor` needs watch_px4."""
    deadline = time.monotonic() + timeout
    agreed = 0
    while agreed < 2:
        disagreement = monitor.px4_attitude_disagreement()
        agreed = agreed + 1 if disagreement is not None and disagreement < PX4_ATTITUDE_AGREEMENT_RAD else 0
        if agreed == 2:
            say(f"PX4's attitude estimates agree with the simulator within {disagreement:.3f} rad")
            break
        if time.monotonic() + retry_s > deadline or (stop is not None and stop.is_set()):
            return (f"PX4's attitude estimates did not agree with the simulator within {timeout:g} s (largest "
                    f"difference {'unknown: no telemetry' if disagreement is None else f'{disagreement:.3f} rad'})")
        if stop is not None:
            stop.wait(retry_s)
        else:
            time.sleep(retry_s)
    for command in PX4_TAKE_OFF_COMMANDS:
        while True:
            success, message = monitor.vehicle_command(command, timeout=max(1.0, min(30.0, deadline - time.monotonic())))
            if success:
                say(message)
                break
            if time.monotonic() + retry_s > deadline or (stop is not None and stop.is_set()):
                return f"PX4 did not accept {command} within {timeout:g} s; last answer: {message}"
            if stop is not None:
                stop.wait(retry_s)
            else:
                time.sleep(retry_s)
    return ""


class Stack:
    """The stack's processes: start(), wait(...), stop(); `failure` names the first node that died."""

    def __init__(self, nodes: Sequence[NodeSpec | ProcessSpec], output: IO[str] | None = None, monitor: bool = True,
                 shutdown_timeout: float = 10.0, env: dict[str, str] | None = None, prefix: bool = True,
                 announce: IO[str] | None = None, stop_last: Iterable[str] = ("recorder",),
                 resolve: Callable[[NodeSpec], str] | None = None, watch_px4: bool = False) -> None:
        self.specs = list(nodes)
        self.resolve = resolve or executable_path  # NodeSpec -> path of its executable
        self.stop_last = frozenset(stop_last)
        labels = [spec.label for spec in self.specs]
        if len(set(labels)) != len(labels):
            raise ValueError(f"node labels are not unique: {labels}")
        self.output = output if output is not None else sys.stdout
        self.announce = announce if announce is not None else sys.stderr
        self.prefix = prefix
        self.shutdown_timeout = shutdown_timeout
        self.env = child_environment(env)
        self.nodes: list[NodeProcess] = []
        self.monitor: Monitor | None = Monitor(watch_px4) if monitor else None
        self.failure: tuple[str, int] | None = None  # first node seen dead while running
        self.dead: dict[str, int] = {}  # every node that exited unasked: label -> code
        self.shutdown_report: dict[str, int | None] = {}
        self.escalated: list[str] = []  # nodes that needed SIGTERM/SIGKILL
        self.started_at: float | None = None
        self._stop_requested = threading.Event()
        self._hurry = threading.Event()
        self.signals_seen: list[int] = []   # by stopping_on_signals()
        self._output_lock = threading.Lock()
        self._stopped = False

    # ------------------------------------------------------------------ life cycle
    def start(self) -> "Stack":
        # All found, or none started; a ProcessSpec (a PX4 instance) carries its own command.
        commands = [(spec, list(spec.argv) if isinstance(spec, ProcessSpec) else spec.command(self.resolve(spec)))
                    for spec in self.specs]
        if self.monitor is not None:
            self.monitor.start()
        self.started_at = time.monotonic()
        try:
            for spec, command in commands:
                node = NodeProcess(spec, command)
                env, cwd = self.env, None
                if isinstance(spec, ProcessSpec):
                    env = {**self.env, **dict(spec.env)}
                    if spec.cwd:
                        Path(spec.cwd).mkdir(parents=True, exist_ok=True)
                        cwd = spec.cwd
                node.process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                                stderr=subprocess.STDOUT, env=env, cwd=cwd, process_group=0,
                                                preexec_fn=_set_parent_death_signal, close_fds=True)
                self.nodes.append(node)
                node.reader = threading.Thread(target=self._pump, args=(node,), name=f"out-{node.label}",
                                               daemon=True)
                node.reader.start()
                self._say(f"started {node.label} (pid {node.pid})")
        except BaseException:
            self.stop()
            raise
        return self

    def __enter__(self) -> "Stack":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def pids(self) -> dict[str, int]:
        return {node.label: node.pid for node in self.nodes if node.pid is not None}

    def node(self, label: str) -> NodeProcess:
        for node in self.nodes:
            if node.label == label:
                return node
        raise KeyError(label)

    def request_stop(self) -> None:
        """Ask wait() to return 'stop' (signal handlers call this; safe from any thread)."""
        self._stop_requested.set()

    @property
    def stopping(self) -> threading.Event:
        """Set once a stop was requested (for helper threads that must give up then)."""
        return self._stop_requested

    @contextlib.contextmanager
    def stopping_on_signals(self):
        """While inside: SIGINT/SIGTERM ask wait() to return 'stop', a second one hurries stop(); the signals
        received are in `signals_seen`. The previous handlers come back on exit."""
        def on_signal(signum, _frame) -> None:
            self.signals_seen.append(signum)
            if len(self.signals_seen) == 1:
                self.request_stop()
            else:
                self.hurry()

        previous = {signum: signal.signal(signum, on_signal) for signum in (signal.SIGINT, signal.SIGTERM)}
        try:
            yield self
        finally:
            for signum, handler in previous.items():
                signal.signal(signum, handler)

    def check(self) -> list[tuple[str, int]]:
        """Nodes that exited unasked since the last call; records the first as `failure`."""
        newly = []
        for node in self.nodes:
            code = node.returncode
            if code is not None and not node.expected_exit and node.label not in self.dead:
                self.dead[node.label] = code
                newly.append((node.label, code))
                if self.failure is None:
                    self.failure = (node.label, code)
        return newly

    def wait(self, timeout: float | None = None, sim_time: float | None = None, until_done: bool = False,
             poll: float = 0.05) -> str:
        """Block until a node dies ('died'), stop is requested ('stop'), the simulated time reaches `sim_time`
        ('sim_time'), the mission is done ('done', with until_done) or `timeout` wall seconds pass ('timeout')."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            for label, code in self.check():
                self._say(f"node '{label}' died with {_exit_description(code)}")
            if self.failure is not None:
                return "died"
            if self._stop_requested.is_set():
                return "stop"
            if self.monitor is not None:
                if until_done and self.monitor.done_event.is_set():
                    return "done"
                if sim_time is not None and self.monitor.sim_time is not None and \
                        self.monitor.sim_time >= sim_time - 1e-9:
                    return "sim_time"
            if deadline is not None and time.monotonic() >= deadline:
                return "timeout"
            if self.monitor is not None:  # woken by the next status (every 10 steps): a stop on sim time is on time
                self.monitor.updated.clear()
                self.monitor.updated.wait(poll)
            else:
                time.sleep(poll)

    def stop(self, timeout: float | None = None) -> dict[str, int | None]:
        """SIGINT every running node, wait up to `timeout` (default shutdown_timeout), then SIGTERM, then SIGKILL.

        Returns label -> exit code. Idempotent."""
        if self._stopped:
            return self.shutdown_report
        self._stopped = True
        timeout = self.shutdown_timeout if timeout is None else timeout
        self.check()
        running = [node for node in self.nodes if node.returncode is None]
        first = [node for node in running if node.label not in self.stop_last]
        last = [node for node in running if node.label in self.stop_last]
        for wave in (first, last):  # e.g. the recorder after the nodes it records
            for node in wave:
                node.expected_exit = True
                node.signal(signal.SIGINT)
            self._wait_all(wave, timeout, interruptible=True)
        for signum, grace in ((signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            left = [node for node in running if node.returncode is None]
            if not left:
                break
            for node in left:
                node.expected_exit = True
                if node.label not in self.escalated:
                    self.escalated.append(node.label)
                self._say(f"{node.label} did not stop; sending {signal.Signals(signum).name}")
                node.signal(signum)
            self._wait_all(left, grace)
        for node in self.nodes:
            if node.reader is not None:
                node.reader.join(timeout=2.0)
        if self.monitor is not None:
            self.monitor.stop()
        self.shutdown_report = {node.label: node.returncode for node in self.nodes}
        for node in running:
            code = node.returncode
            if code not in (0, -signal.SIGINT, 128 + signal.SIGINT) and node.label not in self.escalated:
                self._say(f"warning: {node.label} exited with {_exit_description(code)} on shutdown")
        return self.shutdown_report

    def _wait_all(self, nodes: Iterable[NodeProcess], timeout: float, interruptible: bool = False) -> None:
        deadline = time.monotonic() + timeout
        for node in nodes:
            while node.returncode is None and time.monotonic() < deadline:
                if interruptible and self._hurry.is_set():
                    return
                time.sleep(0.02)

    def hurry(self) -> None:
        """A second Ctrl-C during stop(): skip the rest of the SIGINT grace period."""
        self._hurry.set()

    @property
    def returncode(self) -> int:
        """0 if no node died while running, else 1."""
        return 0 if self.failure is None else 1

    def failure_message(self) -> str:
        if self.failure is None:
            return ""
        label, code = self.failure
        message = f"node '{label}' died with {_exit_description(code)}"
        node = self.node(label)
        if node.tail:
            message += f"; its last output: {node.tail[-1]}"
        others = [f"'{other}' ({_exit_description(c)})" for other, c in self.dead.items() if other != label]
        if others:
            message += f"; also exited: {', '.join(others)}"
        return message

    # ------------------------------------------------------------------ output
    def _pump(self, node: NodeProcess) -> None:
        stream = node.process.stdout
        prefix = f"[{node.label}] " if self.prefix else ""
        for raw in iter(stream.readline, b""):
            line = raw.decode("utf-8", errors="replace").rstrip("\r\n")
            node.tail.append(line)
            with self._output_lock:
                try:
                    self.output.write(prefix + line + "\n")
                    self.output.flush()
                except (ValueError, OSError):  # output closed: keep draining the pipe
                    pass
        stream.close()

    def _say(self, text: str) -> None:
        with self._output_lock:
            try:
                self.announce.write(f"[fpr-launch] {text}\n")
                self.announce.flush()
            except (ValueError, OSError):
                pass


# ---------------------------------------------------------------------- command line
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fpr-launch", description=__doc__.splitlines()[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter,
                                     epilog="Exit status: 0 after Ctrl-C/SIGTERM/--duration, 1 if a node died "
                                            "(e.g. the simulator, when its plant refused to step) or a free-running "
                                            "--duration was not reached in time, 2 for bad options.")
    parser.add_argument("--params", type=cli_types.existing_file, default=None,
                        help="ROS 2 parameter file (default: fpr_control/config/params.yaml)")
    parser.add_argument("--mission", type=cli_types.existing_file, default=None,
                        help="mission YAML for the simulator's start and the passive controller "
                             "(default: fpr_control/config/mission_paper.yaml)")
    parser.add_argument("--plant-params", type=cli_types.existing_file, default=None, metavar="FILE",
                        help="partial parameter file: the true world (masses, inertias, geometry, joint offset, "
                             "drag, noise) where it differs from the controllers' model; the simulator only")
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


def add_stack_arguments(parser: argparse.ArgumentParser) -> None:
    """The options fpr-launch and fpr-demo share, defined once: noise, drag, clock, log level, layout."""
    parser.add_argument("--free-running", action="store_true",
                        help="simulator on a wall timer instead of lockstep: the plant steps at the control rate "
                             "whether the controllers kept up or not (each drone's newest command held), as a real "
                             "robot would")
    parser.add_argument("--no-noise", action="store_true", help="perfect measurements")
    parser.add_argument("--no-drag", action="store_true", help="no drag on the drones")
    parser.add_argument("--use-sim-time", action="store_true", help="controllers and recorder follow /clock")
    parser.add_argument("--log-level", default="", help="ROS log level of every node (e.g. warn)")
    parser.add_argument("--layout", choices=LAYOUTS, default=DEFAULT_LAYOUT,
                        help=f"which nodes share a process (default {DEFAULT_LAYOUT}): separate = one process per "
                             "node; composed = the passive and the three attitude controllers in one process, the "
                             "simulator in another; single = simulator and controllers in one process (the "
                             "fastest; simulator backend only)")


def add_px4_arguments(parser: argparse.ArgumentParser, launcher: bool = True) -> None:
    """--px4 and its options: fpr-launch's (launcher), or fpr-demo's (which always arms, and keeps the
    instances' folders in its output folder)."""
    group = parser.add_argument_group("PX4 in the loop (docs/px4.md, step 8)")
    group.add_argument("--px4", action="store_true",
                       help="three PX4 SITL autopilots fly the drones: px4_simulator instead of the simulator, and "
                            "the MAVLink bridge; without --px4-bin the three PX4 instances are started by you")
    if launcher:
        group.add_argument("--vehicles", action="store_true",
                           help="fly PX4 vehicles (docs/px4.md): the MAVLink bridge (--bridge-params) and the state "
                                "estimator instead of a simulator; the passive controller waits for a RunMission "
                                "goal unless --mission is given")
        group.add_argument("--px4-arm", action="store_true",
                           help="with --px4: once the PX4s accept them, switch all three to OFFBOARD and arm them "
                                "(through /fpr/vehicle_command; the plant is held until all three are armed)")
    group.add_argument("--px4-bin", type=cli_types.existing_file, default=None, metavar="PATH",
                       help="with --px4: start three instances of this PX4 SITL binary "
                            "(PX4-Autopilot/build/px4_sitl_default/bin/px4)")
    group.add_argument("--px4-sitl-file", type=cli_types.existing_file, default=None, metavar="FILE",
                       help="with --px4: rotor, sensor and link parameters (default fpr_sim/config/px4_sitl.yaml; "
                            "its link.base_port - 4560 is the first PX4 instance)")
    group.add_argument("--px4-run-dir", type=Path, default=None, metavar="DIR",
                       help="with --px4-bin: the instances' working folders go here, px4-<instance> (default: "
                            + ("a folder under the system's temporary folder)" if launcher else "<out>/px4)"))
    group.add_argument("--bridge-params", type=cli_types.existing_file, default=None, metavar="FILE",
                       help="with --px4: the MAVLink bridge's parameter file (default fpr_bringup/config/"
                            "mavlink_bridge.yaml; the vehicles' ports, system ids and thrust model are set from the "
                            "PX4 SITL file)")


def px4_options(args: argparse.Namespace) -> dict:
    """The StackOptions fields of the --px4 arguments; ValueError for a PX4 option without --px4."""
    given = [name for name in ("px4_bin", "px4_sitl_file", "px4_run_dir", "bridge_params")
             if getattr(args, name) is not None] + (["px4_arm"] if getattr(args, "px4_arm", False) else [])
    if getattr(args, "vehicles", False):
        if args.px4 or given != (["bridge_params"] if args.bridge_params is not None else []):
            raise ValueError("--vehicles flies vehicles: of the PX4 options it takes --bridge-params only")
        return {"backend": "px4", "bridge_params": str(args.bridge_params or "")}
    if given and not args.px4:
        raise ValueError(f"--{given[0].replace('_', '-')} needs --px4")
    if args.px4_run_dir is not None and args.px4_bin is None:
        raise ValueError("--px4-run-dir needs --px4-bin (the folders are those of the instances it starts)")
    if not args.px4:
        return {}
    return {"backend": "px4_sitl", "px4_bin": str(args.px4_bin or ""), "px4_sitl_file": str(args.px4_sitl_file or ""),
            "px4_run_dir": str(args.px4_run_dir or ""), "bridge_params": str(args.bridge_params or "")}


def options_from_args(args: argparse.Namespace) -> StackOptions:
    return StackOptions(mission=str(args.mission) if args.mission else "",
                        plant_params=str(args.plant_params) if args.plant_params else "", seed=args.seed,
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
        print(describe(nodes))
        for spec in nodes:
            if isinstance(spec, ProcessSpec):
                continue
            try:
                print(f"{spec.label}: {' '.join(spec.command(executable_path(spec)))}")
            except FileNotFoundError as error:
                print(f"{spec.label}: {error}")
        return 0

    stack = Stack(nodes, monitor=options.monitored, shutdown_timeout=args.shutdown_timeout, watch_px4=args.px4_arm)
    with stack.stopping_on_signals():
        try:
            try:
                stack.start()
            except FileNotFoundError as error:
                print(f"fpr-launch: {error}", file=sys.stderr)
                return 2
            run_failure: list[str] = []
            if args.px4_arm:
                def take_off() -> None:
                    failure = take_off_px4(stack.monitor, PX4_TAKE_OFF_TIMEOUT_S, stack._say, stop=stack.stopping)
                    if failure:
                        run_failure.append(failure)
                        stack.request_stop()

                threading.Thread(target=take_off, name="fpr-launch-px4-take-off", daemon=True).start()
            wall_limit = free_running_wall_limit(stop_time) if stop_time is not None and not options.lockstep \
                else None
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
        finally:
            stack.stop()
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

"""fpr-launch's process supervision: the stack's nodes as child processes, their output, their exits and stop."""
from __future__ import annotations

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

from .stack import NodeSpec, ProcessSpec
from .stack_monitor import Monitor

_PR_SET_PDEATHSIG = 1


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

"""Waiting on a condition while watching processes, for tests: a process that exits ends the wait at once, by name.

A test of a whole stack waits minutes for its processes to start (a loaded machine); were one of them to
die at start-up, a plain wait would sit out its whole timeout and then report only that the condition
never came. `wait_until` polls the watched processes between looks at the condition and raises
`ProcessExited`, naming the process, its exit code and its last output lines, as soon as one has exited.
"""
from __future__ import annotations

import subprocess
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable

LAST_LINES = 15


class ProcessExited(AssertionError):
    """A watched process exited while a test waited on it."""


@dataclass(frozen=True)
class Watched:
    """One process to watch: its name, its exit code (None while it runs) and its last output lines."""

    label: str
    exit_code: Callable[[], int | None]
    last_lines: Callable[[], list[str]]


def watch_popen(label: str, process: subprocess.Popen, log_path: Path) -> Watched:
    """A child whose output goes to `log_path`."""
    def last_lines() -> list[str]:
        try:
            return log_path.read_text(errors="replace").splitlines()[-LAST_LINES:]
        except OSError:
            return []
    return Watched(label, process.poll, last_lines)


def watch_stack(stack) -> list[Watched]:
    """Every node of a started fpr_bringup.launch_stack.Stack (its stdout and stderr are one stream, kept in
    each node's tail by a reader thread)."""
    def last_lines(node) -> list[str]:
        if node.reader is not None:
            node.reader.join(timeout=2.0)  # the node has exited: let the reader take its last lines (pipe EOF)
        return list(node.tail)[-LAST_LINES:]
    return [Watched(node.label, lambda node=node: node.returncode, lambda node=node: last_lines(node))
            for node in stack.nodes]


def wait_until(condition: Callable[[], bool], timeout_s: float, watched: Iterable[Watched], what: str,
               poll_s: float = 0.05) -> None:
    """Return once condition() holds; ProcessExited as soon as a watched process has exited (checked after
    the condition, so a process that exits once it has done its part does not fail the wait), AssertionError
    naming `what` after timeout_s."""
    watched = list(watched)
    deadline = time.monotonic() + timeout_s
    while not condition():
        for process in watched:
            code = process.exit_code()
            if code is not None:
                lines = "\n".join(f"    {line}" for line in process.last_lines()) or "    (no output)"
                raise ProcessExited(f"{process.label} exited with code {code} while waiting for {what}; its last "
                                    f"output lines:\n{lines}")
        if time.monotonic() >= deadline:
            raise AssertionError(f"{what}: not within {timeout_s:g} s (every watched process still runs)")
        time.sleep(poll_s)

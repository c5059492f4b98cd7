"""`fpr-sweep`: the cases of a sweep file as Ray tasks, embedded on this machine or on a Ray cluster, into one results
folder.

The Ray layer is thin: `connect` starts an embedded Ray (or joins a cluster), `run_cases` keeps at most
`slots` cases in flight as tasks of `sweep.run_case` (or another runner) and hands each row over as it
comes; a task whose worker dies is a `crashed` row. Everything else (cases, rows, tables) is in
`sweep` and `sweep_table`, which know nothing of Ray.

Embedded Ray binds to 127.0.0.1 only (RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0, Ray's single-node switch),
without dashboard or usage statistics. On a cluster (`--address`), every node must have this
workspace set up at the same path (`make setup` also fills each node's kernel cache).
"""
from __future__ import annotations

import argparse
import logging
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping, Sequence

from fpr_control.common.cli_types import existing_file, non_negative_int

from fpr_sim.batch import sweep, sweep_table

os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")


def connect(address: str | None, workers: int | None) -> tuple[bool, int]:
    """Start an embedded Ray with `workers` CPUs (default: this machine's) or join the cluster at `address`
    ("auto" or HOST:PORT); returns (whether this call started Ray, how many cases to keep in flight)."""
    if address is None:
        os.environ.setdefault("RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER", "0")  # read when ray is first imported
    import ray

    if ray.is_initialized():
        started = False
    else:
        options: dict[str, Any] = {"address": address} if address else {
            "address": "local", "num_cpus": workers or os.cpu_count() or 1}
        ray.init(include_dashboard=False, log_to_driver=False, logging_level=logging.WARNING, **options)
        started = True
    cpus = int(ray.cluster_resources().get("CPU", 1))
    return started, max(1, min(workers, cpus) if workers else cpus)


def _execute(runner: Callable[[Mapping[str, Any]], dict], case: Mapping[str, Any]) -> dict:
    """The task: the runner's row, with the Ray node that ran it."""
    import ray

    return {**runner(case), "ray_node": ray.get_runtime_context().get_node_id()}


def run_cases(cases: Iterable[Mapping[str, Any]], on_row: Callable[[dict], None], slots: int,
              runner: Callable[[Mapping[str, Any]], dict] = sweep.run_case) -> None:
    """Run each case as a Ray task of `runner` (one CPU, not retried), at most `slots` at a time, calling `on_row`
    with each row as it finishes. A task that raises or whose worker dies gives a `crashed` row. On an
    exception (e.g. KeyboardInterrupt) the tasks still running are cancelled."""
    import ray
    from ray.exceptions import RayError

    task = ray.remote(num_cpus=1, max_retries=0)(_execute)
    runner_ref = ray.put(runner)
    pending: dict[Any, Mapping[str, Any]] = {}
    todo = iter(cases)
    try:
        while True:
            while len(pending) < slots and (case := next(todo, None)) is not None:
                pending[task.remote(runner_ref, case)] = case
            if not pending:
                return
            (ref,), _ = ray.wait(list(pending), num_returns=1)
            case = pending.pop(ref)
            try:
                row = ray.get(ref)
            except RayError as error:
                row = sweep.failure(case, "crashed", _first_line(error))
            on_row(row)
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)


def run_all(cases: Sequence[Mapping[str, Any]], address: str | None, workers: int | None) -> tuple[list[dict], float]:
    """The cases' rows in case order, each run as a Ray task (embedded Ray, or the cluster at `address`), and the
    seconds from the first case sent to the last row (the throughput's time: Ray's start-up left out)."""
    warm_kernels()
    started, slots = connect(address, workers)
    rows: list[dict] = []
    progress = Progress(len(cases))

    def on_row(row: dict) -> None:
        rows.append(row)
        progress.update(row)

    try:
        run_cases(cases, on_row, slots)
    finally:
        progress.close()
        if started:
            import ray
            ray.shutdown()
    return sorted(rows, key=lambda row: row["case_index"]), time.monotonic() - progress.start


def _first_line(error: BaseException) -> str:
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return f"{type(error).__name__}: {lines[0] if lines else ''}"[:500]


class Progress:
    """A one-line progress bar on stderr: cases done, failures, time left (a line per 10 % when not a terminal)."""

    def __init__(self, total: int) -> None:
        self.total, self.done, self.failed = total, 0, 0
        self.start = time.monotonic()
        self.tty = sys.stderr.isatty()   # the stream itself is not kept: Ray Tune pickles its callbacks
        self._last_tenth = -1

    def update(self, row: Mapping[str, Any]) -> None:
        self.done += 1
        self.failed += row.get("status") != "finished"
        tenth = 10 * self.done // max(self.total, 1)
        if self.tty or tenth != self._last_tenth or self.done == self.total:
            self._last_tenth = tenth
            sys.stderr.write(("\r" if self.tty else "") + self.line() + ("" if self.tty else "\n"))
            sys.stderr.flush()

    def line(self) -> str:
        elapsed = time.monotonic() - self.start
        left = elapsed / self.done * (self.total - self.done) if self.done else math.nan
        width = 24
        filled = width * self.done // max(self.total, 1)
        return (f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} cases, {self.failed} failed, "
                f"{_clock(elapsed)} elapsed, {_clock(left)} left")

    def close(self) -> None:
        if self.tty and self.done:
            sys.stderr.write("\n")


def _clock(seconds: float) -> str:
    if not math.isfinite(seconds):
        return "--:--"
    minutes, secs = divmod(int(round(seconds)), 60)
    return f"{minutes // 60}:{minutes % 60:02d}:{secs:02d}"


def warm_kernels() -> int:
    """Load (or, the first time after a source change, compile) every kernel of a closed-loop run in this process,
    so workers on this machine find them in the disk cache; returns how many were compiled here."""
    from fpr_control.common.config_files import config_path
    from fpr_control.common.parameters import RobotParameters
    from fpr_control.maths.trajectory import Mission

    from fpr_sim.loop.closed_loop import ClosedLoop

    before = sweep.compiled_kernel_count()
    ClosedLoop(RobotParameters(), Mission.from_yaml(config_path("mission_short.yaml"))).run(0.01)
    return sweep.compiled_kernel_count() - before


def git_version() -> str | None:
    """`git describe --always --dirty` of the tree this module lies in, if it is a git work tree."""
    try:
        result = subprocess.run(["git", "describe", "--always", "--dirty"], cwd=Path(__file__).resolve().parent,
                                capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    if result.returncode != 0:
        return None
    return result.stdout.strip() or None


def positive_int(text: str) -> int:
    """An argparse type: an integer >= 1."""
    value = non_negative_int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text} must be at least 1")
    return value


def add_ray_arguments(parser: argparse.ArgumentParser, what: str) -> None:
    """--address and --workers, as fpr-sweep and fpr-tune take them (`what`: what a worker runs, plural)."""
    parser.add_argument("--address", default=None,
                        help="join a Ray cluster: 'auto' or HOST:PORT (default: an embedded Ray on this machine)")
    parser.add_argument("--workers", type=positive_int, default=None,
                        help=f"{what} in flight at most (default: every CPU of the machine or cluster)")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fpr-sweep", description=__doc__.splitlines()[0])
    parser.add_argument("sweep_file", type=existing_file, help="sweep YAML (see fpr_sim/config/sweep_example.yaml)")
    parser.add_argument("--out", type=Path, default=None,
                        help="results folder (default: results/<name of the sweep file>)")
    parser.add_argument("--dry-run", action="store_true", help="print the cases and their count, run nothing")
    add_ray_arguments(parser, "cases")
    parser.add_argument("--retry-crashed", action="store_true",
                        help="run again the cases of the folder whose worker crashed (default: skip every case there)")
    parser.add_argument("--no-plots", action="store_true", help="tables and summary.json only")
    return parser


def print_dry_run(cases: list[dict], out: Path) -> None:
    """--dry-run: every case, marked 'done' where the results folder already holds it, and the counts."""
    done = sweep_table.ResultStore(out).done() if (out / sweep_table.JOURNAL).exists() else set()
    for case in cases:
        print(("done " if case["hash"] in done else "     ") + sweep.describe(case))
    print(f"{len(cases)} cases, {sum(c['hash'] in done for c in cases)} of them already in {out}")


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        cases = sweep.load_sweep(args.sweep_file)
    except sweep.SweepError as error:
        print(f"fpr-sweep: {error}", file=sys.stderr)
        return 2
    out = args.out or Path("results") / args.sweep_file.stem
    if args.dry_run:
        print_dry_run(cases, out)
        return 0
    store = sweep_table.ResultStore(out)
    done = store.done(redo=("crashed",) if args.retry_crashed else ())
    todo = [case for case in cases if case["hash"] not in done]
    print(f"fpr-sweep: {len(cases)} cases, {len(cases) - len(todo)} already in {out}, {len(todo)} to run"
          + (f" ({store.torn} torn journal line(s) dropped)" if store.torn else ""), file=sys.stderr)
    compiled = warm_kernels()
    if compiled:
        print(f"fpr-sweep: compiled {compiled} kernels into the cache first (sources changed since the last build)",
              file=sys.stderr)
    start, started, interrupted = time.monotonic(), False, False
    progress = Progress(len(todo))

    def on_row(row: dict) -> None:
        store.append(row)
        progress.update(row)
        store.write_tables(every_s=5.0)

    try:
        if todo:
            started, slots = connect(args.address, args.workers)
            progress.start = time.monotonic()   # time left from the cases' pace, not Ray's start-up
            run_cases(todo, on_row, slots)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        progress.close()
        if started:
            import ray
            ray.shutdown()
        if interrupted:
            store.reload()
        rows = store.latest()
        paths = store.write_tables() if rows else []
        wall = time.monotonic() - start
        summary = sweep_table.summarise(
            rows, sweep_file=str(args.sweep_file.resolve()), cases_in_sweep=len(cases), run_now=progress.done,
            interrupted=interrupted, wall_s=wall, driver_code_version=sweep.code_version(), git=git_version(),
            address=args.address or "embedded",
            cases_per_hour=3600.0 * progress.done / wall if progress.done and wall > 0 else None)
        paths.append(sweep_table.write_summary(summary, out))
        if not args.no_plots:
            paths += sweep_table.plot(rows, out)
    print_outcome(summary, len(rows), out, paths, interrupted)
    return 130 if interrupted else 0


def print_outcome(summary: dict, rows: int, out: Path, paths: list[Path], interrupted: bool) -> None:
    """The last lines on stderr: the rows and their statuses, what was written, and kernels the workers compiled."""
    statuses = ", ".join(f"{n} {s}" for s, n in summary["statuses"].items() if n)
    if summary["kernels_compiled_in_workers"]:
        print(f"fpr-sweep: warning: workers compiled {summary['kernels_compiled_in_workers']} kernels (a cold cache "
              "on a node, or sources changed during the sweep): run `make setup` on every node", file=sys.stderr)
    print(f"fpr-sweep: {'interrupted: ' if interrupted else ''}{rows} rows in {out} ({statuses or 'none'}); "
          f"wrote {', '.join(p.name for p in paths)}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())

"""Timing helper shared by the benchmark scripts (imported, not run)."""
from __future__ import annotations

import argparse
import statistics
import time


def per_call_us(function, calls: int, batches: int) -> tuple[float, float]:
    """(median, min) over `batches` of the mean time per call of `function`, in microseconds."""
    for _ in range(min(calls, 200)):           # warm-up
        function()
    times = []
    for _ in range(batches):
        start = time.perf_counter()
        for _ in range(calls):
            function()
        times.append((time.perf_counter() - start) / calls * 1e6)
    return statistics.median(times), min(times)


def timing_arguments(doc: str) -> argparse.Namespace:
    """--calls and --batches, with the calling script's first docstring line as description."""
    parser = argparse.ArgumentParser(description=doc.splitlines()[0])
    parser.add_argument("--calls", type=int, default=2000, help="calls per batch (default 2000)")
    parser.add_argument("--batches", type=int, default=7, help="batches (default 7)")
    return parser.parse_args()

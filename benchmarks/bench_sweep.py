"""Batch runs on Ray (fpr-sweep's layer): per-case overhead against the bare closed loop, 2 workers against 1, memory
per worker.

All on the paper mission, in one embedded Ray with two CPUs. First each worker runs one short
case (starting the process and loading the kernels, a cost paid once per worker, printed apart).
Then, in pairs, so that the host's load moves both sides alike:
  * bare: the cases one after the other in this process (`sweep.run_case`, no Ray);
  * 1 worker: the same cases as Ray tasks, one in flight (`sweep_runner.run_cases`, slots=1);
  * 2 workers: twice as many cases, two in flight.
Overhead per case = (1-worker wall per case) / (bare wall per case) - 1, and the same in CPU
seconds (this driver's plus the worker's, from /proc, against the bare run's), less blurred by a
loaded host (but this driver's CPU counts Ray's own threads, busy during the bare run too); speed-up = (2-worker cases
per second) / (1-worker cases per second), which only an
otherwise idle host can show (the load average is printed). Memory: the peak resident set of each worker.
"""
from __future__ import annotations

import argparse
import os
import statistics
import time

from fpr_control.common.config_files import config_path
from fpr_sim.batch import sweep
from fpr_sim.batch.sweep_runner import connect, run_cases, warm_kernels


def cases(count: int, duration: float | None, first_seed: int = 0) -> list[dict]:
    """`count` cases of the shipped parameters on the paper mission, seeds from `first_seed`."""
    spec = {"missions": ["mission_paper.yaml"], "seeds": list(range(first_seed, first_seed + count)),
            "duration": duration}
    return sweep.expand(spec, config_path("params.yaml").parent, [(None, {})], "bench")


def timed(function) -> float:
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def cpu_seconds(pids) -> float:
    """User + system CPU seconds of this process and of the processes `pids` (this machine's /proc)."""
    total = time.process_time()
    for pid in pids:
        with open(f"/proc/{pid}/stat") as stat:
            fields = stat.read().rsplit(")", 1)[1].split()
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=3, help="cases per 1-worker batch (default 3; 2 workers: twice)")
    parser.add_argument("--pairs", type=int, default=2, help="pairs of batches (default 2)")
    args = parser.parse_args()
    warm_kernels()
    started, _ = connect(None, 2)
    rows: list[dict] = []
    run_cases(cases(2, 0.05, first_seed=1000), rows.append, slots=2)  # start both workers, load their kernels
    print(
        "worker start-up (process + kernels, once per worker): "
        f"first short case {max(r['wall_s'] for r in rows):.2f} s "
        f"in the worker, of which setup {max(r['setup_s'] for r in rows):.2f} s; kernels compiled "
        f"{sum(r['kernels_compiled'] for r in rows)}"
    )
    pids = [int(r["worker"].rsplit(":", 1)[1]) for r in rows]
    bare, one, two, speedups, overheads, cpu_overheads = [], [], [], [], [], []
    for pair in range(args.pairs):
        batch = cases(args.cases, None, first_seed=10 * pair)
        cpu = time.process_time()
        bare.append(timed(lambda: [sweep.run_case(c) for c in batch]) / len(batch))
        bare_cpu = time.process_time() - cpu
        cpu = cpu_seconds(pids)
        one.append(timed(lambda: run_cases(batch, rows.append, slots=1)) / len(batch))
        cpu_overheads.append((cpu_seconds(pids) - cpu) / bare_cpu - 1)
        double = cases(2 * args.cases, None, first_seed=100 + 10 * pair)
        two.append(timed(lambda: run_cases(double, rows.append, slots=2)) / len(double))
        overheads.append(one[-1] / bare[-1] - 1)
        speedups.append(one[-1] / two[-1])
        print(f"pair {pair}: bare {bare[-1]:.3f} s/case, 1 worker {one[-1]:.3f} s/case (overhead "
              f"{100 * overheads[-1]:+.1f} %, in CPU {100 * cpu_overheads[-1]:+.1f} %), 2 workers {two[-1]:.3f} "
              f"s/case (speed-up {speedups[-1]:.2f}x); load average {os.getloadavg()[0]:.1f}")
    workers = {}
    for row in rows:
        workers[row["worker"]] = max(workers.get(row["worker"], 0.0), row["worker_rss_mb"])
    import resource
    driver_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"per-case overhead of the runner (1 worker vs bare, paper mission, {args.cases} cases x {args.pairs}): "
          f"wall median {100 * statistics.median(overheads):+.1f} %, best {100 * min(overheads):+.1f} %; CPU median "
          f"{100 * statistics.median(cpu_overheads):+.1f} %, best {100 * min(cpu_overheads):+.1f} %")
    print(f"throughput 2 workers / 1 worker: median {statistics.median(speedups):.2f}x, best {max(speedups):.2f}x")
    print(f"memory: peak RSS per worker {', '.join(f'{mb:.0f} MB' for mb in workers.values())}; this driver "
          f"{driver_mb:.0f} MB")
    per_core = 3600.0 / min(one)
    print(f"scaling: {per_core:.0f} cases per hour per core (paper mission, {os.cpu_count()} cores here); "
          f"a sweep of N cases on C cores takes about N / ({per_core:.0f} C) h. The same sweep on a cluster "
          f"(every node with this workspace set up): ray start --head --port 6379 on one node, "
          f"ray start --address HEAD:6379 on the others, then fpr-sweep SWEEP.yaml --address HEAD:6379")
    kernels = sum(r["kernels_compiled"] for r in rows)
    if kernels:
        print(f"warning: workers compiled {kernels} kernels (sources edited during the run): figures include it")
    if started:
        import ray
        ray.shutdown()


if __name__ == "__main__":
    main()

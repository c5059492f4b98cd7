"""Repeatability of the PX4-in-the-loop stack against fake PX4s (no PX4 build needed): the same seed flown several
times, one run with a CPU-bound process beside it; prints how far the trajectories and the bridge's setpoints differ.

Each run is `fpr-launch --px4` as processes (px4_simulator, controllers, MAVLink bridge) against three fake PX4s of
the tests: a HIL peer each (fpr_sim/test/fake_px4_hil.py: answers HIL_SENSOR with a levelling loop's motor outputs)
and a MAVLink autopilot each (fpr_bringup/test/px4_responder.py: records every SET_ATTITUDE_TARGET). The fakes' motor
outputs do not follow the setpoints, so the trajectory shows the plant's and the HIL lockstep's repeatability, and the
setpoints the bridge's: which command each carries (its thrust and attitude) and when it left (time_boot_ms, the
bridge's clock, counted from the first setpoint of the flight). Run from the repository root through scripts/env.sh:

    python benchmarks/bench_px4_repeatability.py --runs 2 --hog-runs 1 --steps 600
"""
from __future__ import annotations

import argparse
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "fpr_sim" / "test"), str(ROOT / "fpr_bringup" / "test")]  # the fakes, not installed

from fpr_control.common.config_files import config_path  # noqa: E402

HOVER_OUTPUT = 0.398  # the robot's hover: 23.9 N of 60 N per drone


def run_once(steps: int, seed: int, folder: Path) -> tuple[dict[int, np.ndarray], list[list[tuple]]]:
    """One flight: (step -> true q every 10 steps, per vehicle the setpoints as (time_boot_ms, thrust, q))."""
    from fake_px4_hil import FakePx4Hil
    from process_watch import wait_until, watch_stack
    from px4_responder import ResponderProcess
    from test_px4_stack import WALL_CLOCK_AUTOPILOT, Lines, Listener

    from fpr_bringup.launch_stack import Stack
    from fpr_bringup.stack import StackOptions

    first = random.randint(100, 240)
    sitl = folder / "px4_sitl.yaml"
    sitl.write_text(config_path("px4_sitl.yaml", "fpr_sim").read_text().replace("base_port: 4560",
                                                                                 f"base_port: {4560 + first}"))
    responders = [ResponderProcess(14540 + first + i, folder / f"autopilot{i}.jsonl", system_id=first + i + 1,
                                   duration_s=1200.0, extra_args=WALL_CLOCK_AUTOPILOT).start() for i in range(3)]
    options = StackOptions(backend="px4_sitl", px4_sitl_file=str(sitl), mission=str(config_path("mission_short.yaml")),
                           seed=seed, monitored=True)
    nodes = [spec if spec.label != "simulator" else
             type(spec)(**{**spec.__dict__, "parameters": spec.parameters + (("min_truth_subscribers", 1),)})
             for spec in options.nodes()]
    output = Lines()
    stack, listener, peers = Stack(nodes, output=output, announce=output), Listener(), []
    try:
        stack.start()
        watched = watch_stack(stack)
        wait_until(lambda: output.has(f"TCP {4560 + first}"), 600.0, watched, "px4_simulator listening")
        wait_until(listener.commands_matched, 600.0, watched, "the controllers' commands")
        time.sleep(0.5)
        peers += [FakePx4Hil(4560 + first + i, hover_output=HOVER_OUTPUT) for i in range(3)]
        for peer in peers:
            peer.start()
        flown = steps * 1e-3
        wait_until(lambda: (stack.monitor.sim_time or 0.0) >= flown - 1e-9, 1200.0, watched, f"{flown:g} s flown")
    finally:
        stack.stop()
        for peer in peers:
            peer.stop()
        for responder in responders:
            responder.stop()
        listener.close()
    setpoints = [[(s["time_boot_ms"], round(s["thrust"], 6), tuple(round(v, 6) for v in s["q"]))
                  for s in responder.records("setpoint")] for responder in responders]
    return {step: q for step, (q, _) in listener.truth.items() if step <= steps}, setpoints


def flight(setpoints: list[tuple]) -> list[tuple]:
    """The setpoints from the first that differs from the held state's (the plant held before the fakes answered:
    how many go out then depends on the wall clock), their times counted from it."""
    start = next((i for i, s in enumerate(setpoints) if s[1:] != setpoints[0][1:]), len(setpoints))
    flown = setpoints[start:]
    return [(s[0] - flown[0][0], *s[1:]) for s in flown]


def compare(reference, other) -> str:
    (truth_a, setpoints_a), (truth_b, setpoints_b) = reference, other
    common = sorted(set(truth_a) & set(truth_b))
    worst = max(float(np.max(np.abs(truth_a[k] - truth_b[k]))) for k in common) if common else float("nan")
    parts = [f"trajectory: {len(common)} common samples, max |dq| {worst:.3g}"]
    for index, (a, b) in enumerate(zip(setpoints_a, setpoints_b), start=1):
        a, b = flight(a), flight(b)
        n = min(len(a), len(b))
        same_content = sum(x[1:] == y[1:] for x, y in zip(a[:n], b[:n]))
        same_time = sum(x[0] == y[0] for x, y in zip(a[:n], b[:n]))
        parts.append(f"drone {index}: flight setpoints {len(a)} vs {len(b)}, of the first {n}: {same_content} carry "
                     f"the same command, {same_time} left at the same time")
    return "; ".join(parts)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=2, help="runs on an otherwise idle stack")
    parser.add_argument("--hog-runs", type=int, default=1, help="runs beside a CPU-bound process")
    parser.add_argument("--steps", type=int, default=600)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    results = []
    for run in range(args.runs + args.hog_runs):
        hog = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if run >= args.runs else None
        try:
            with tempfile.TemporaryDirectory() as folder:
                started = time.monotonic()
                results.append(run_once(args.steps, args.seed, Path(folder)))
                print(f"run {run}{' (beside a CPU-bound process)' if hog else ''}: {time.monotonic() - started:.0f} s",
                      flush=True)
        finally:
            if hog is not None:
                hog.kill()
    for run, result in enumerate(results[1:], start=1):
        print(f"run {run} vs run 0: {compare(results[0], result)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

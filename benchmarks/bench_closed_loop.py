"""In-process closed loop at 1 kHz (plant + noise + controllers, no ROS): real-time factor and microseconds per part.

The real-time factor is that of `ClosedLoop.run`, the compiled loop; the parts are timed on
`ClosedLoop.step`, which calls the same kernels one object at a time from Python (as the ROS
nodes do), so they include each call's Python overhead.
"""
from __future__ import annotations

import argparse

from fpr_control.config_files import config_path
from fpr_control.parameters import RobotParameters
from fpr_control.trajectory import Mission
from fpr_sim.closed_loop import ClosedLoop


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=10.0, help="simulated seconds per run (default 10)")
    parser.add_argument("--runs", type=int, default=3, help="runs; the best is reported with the median")
    args = parser.parse_args()
    params = RobotParameters.from_yaml(config_path("params.yaml"))
    mission = Mission.from_yaml(config_path("mission_paper.yaml"))
    factors, parts = [], []
    for _ in range(args.runs):
        loop = ClosedLoop(params, mission, seed=0)
        _, factor = loop.run(args.duration)  # untimed: the real-time factor without clock reads
        factors.append(factor)
        timed = ClosedLoop(params, mission, seed=0)
        timed.run(min(args.duration, 3.0), timed=True)
        parts.append(timed.times)
    factors.sort()
    print(f"real-time factor of ClosedLoop.run at {params.control_rate_hz:g} Hz over {args.duration:g} s: median "
          f"{factors[len(factors) // 2]:.1f}, best {factors[-1]:.1f} ({args.runs} runs), "
          f"{1e6 / params.control_rate_hz / factors[len(factors) // 2]:.1f} us per step (median)")
    print("ClosedLoop.step, the objects called one by one from Python:")
    best = min(parts, key=lambda t: t.plant + t.noise + t.passive + t.attitude)
    steps = best.steps
    for name in ("plant", "noise", "passive", "attitude"):
        print(f"  {name:<9} {getattr(best, name) / steps * 1e6:7.1f} us/step")
    print(f"  {'total':<9} {(best.plant + best.noise + best.passive + best.attitude) / steps * 1e6:7.1f} us/step "
          f"(plant includes the conversion to paper coordinates)")


if __name__ == "__main__":
    main()

"""The paper mission flown in process by N = 3, 4 and 6 drones: real-time factor, the paper's bounds, peak thrust.

Noise and drag on, the drag unknown to the controller, seed 0; the mission's three legs repeated for N legs
(`Mission.for_drones`). Each N runs once to compile, then the whole mission (or --duration seconds) is timed.
"""
from __future__ import annotations

import argparse

import numpy as np

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.trajectory import Mission
from fpr_sim.loop import report
from fpr_sim.loop.closed_loop import ClosedLoop


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the mission)")
    parser.add_argument("--drones", type=int, nargs="+", default=[3, 4, 6], help="the N to fly (default 3 4 6)")
    args = parser.parse_args()
    print(f"{'N':>2} {'RTF':>6} {'within':>7} {'passive mean':>13} {'drone mean':>11} {'peak u1 N':>10}")
    for n in args.drones:
        params = RobotParameters.from_yaml(config_path("params.yaml")).replace(drone_count=n)
        mission = Mission.from_yaml(config_path("mission_paper.yaml")).for_drones(n)
        ClosedLoop(params, mission, seed=0).run(0.01)   # compile
        record, rtf = ClosedLoop(params, mission, seed=0).run(args.duration)
        summary = report.summarise(record, 0, rtf, params)
        means = np.array(list(summary["mean_abs_error"].values()))
        print(f"{n:>2} {rtf:>6.1f} {str(report.within_paper_bounds(summary)):>7} {means[:6 + n].max():>13.2e} "
              f"{means[6 + n:].max():>11.2e} {record.thrust.max():>10.2f}")


if __name__ == "__main__":
    main()

"""`fpr-robustness`: the controllers flown on plants that differ from their model (masses, offsets, drag), over seeds.

Each case is one in-process closed loop (`ClosedLoop`) of a mission with noise and drag: the
controllers keep the shared parameters (plus a named configuration's changes), the plant takes one
override of `PLANT_CASES`. The table gives, per configuration and plant case, the worst mean
|error| over missions and seeds as a multiple of the paper's bounds (passive coordinates 7.5e-3,
drone angles 1.5e-3), the RMS of the commanded torques (chattering) and the share of steps at
which a thrust demand saturated. A run that diverges (non-finite state, a leg beyond its joint limit,
or a passive coordinate 1 m or rad off its reference) is a row saying so, not a crash.
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fpr_control.config_files import config_path
from fpr_control.parameters import (PLANT_OVERRIDE_KEYS, ParameterError, RobotParameters, check_plant_overrides,
                                    load_plant_overrides)
from fpr_control.trajectory import Mission, MissionError

from . import report

_OFFSETS_M = (0.005, 0.01, 0.02, 0.05)
LOST_TRACK = 1.0   # m or rad: a passive coordinate this far from its reference has lost the mission


def _default_plant_cases() -> dict[str, dict[str, Any]]:
    base = RobotParameters()
    cases: dict[str, dict[str, Any]] = {"nominal": {}}
    for axis, index in (("x", 0), ("z", 2)):
        for offset in _OFFSETS_M:
            vector = [0.0, 0.0, 0.0]
            vector[index] = offset
            cases[f"joint offset {axis} {offset * 1000:g} mm"] = {"drone.joint_offset": vector}
    for sign, word in ((1.1, "+10 %"), (0.9, "-10 %")):
        cases[f"drone mass {word}"] = {"drone.mass": base.drone_mass * sign}
        cases[f"platform mass {word}"] = {"platform.mass": base.platform_mass * sign}
    cases["leg inertia x2"] = {"leg.inertia": [2.0 * v for v in base.leg_inertia]}
    cases["drag x2"] = {"disturbance.drag": [2.0 * v for v in base.drag]}
    cases["mass errors together"] = {"drone.mass": base.drone_mass * 1.1, "platform.mass": base.platform_mass * 0.9,
                                     "leg.inertia": [2.0 * v for v in base.leg_inertia]}
    return cases


PLANT_CASES = _default_plant_cases()
# Controller configurations: changes to the shared parameter file (what the controllers believe and do).
CONFIGURATIONS: dict[str, dict[str, Any]] = {
    "default": {},
    "no-observers": {"control.observer_gain": 0.0, "control.attitude_observer_gain": 0.0},
    "paper": {"control.observer_gain": 0.0, "control.attitude_observer_gain": 0.0,
              "control.feedback_smoothing_s": 0.0, "control.drag_model": [0.0, 0.0, 0.0]},
}
MISSIONS = ("mission_paper.yaml", "mission_short.yaml")


@dataclass(frozen=True)
class Case:
    """One run: a controller configuration on one plant, one mission, one seed."""

    configuration: str
    controller_changes: tuple[tuple[str, Any], ...]
    plant_case: str
    plant_overrides: tuple[tuple[str, Any], ...]
    mission: str
    seed: int
    params_file: str
    duration: float | None = None


def run_case(case: Case) -> dict[str, Any]:
    """One closed-loop run; a row: status (finished / diverged / refused) with the reason, errors, torque RMS."""
    from .closed_loop import ClosedLoop
    from .plant import PlantError

    row: dict[str, Any] = {"configuration": case.configuration, "plant_case": case.plant_case,
                           "mission": Path(case.mission).name, "seed": case.seed, "reason": ""}
    started = time.perf_counter()
    try:
        flat = RobotParameters.from_yaml(case.params_file).to_flat()
        flat.update(dict(case.controller_changes))
        params = RobotParameters.from_flat(flat)
        loop = ClosedLoop(params, Mission.from_yaml(case.mission), seed=case.seed,
                          plant_overrides=dict(case.plant_overrides))
    except (ParameterError, MissionError, FileNotFoundError) as error:
        return {**row, "status": "refused", "reason": str(error)}
    try:
        record, _ = loop.run(case.duration)
        steps = len(record.time)
    except (PlantError, ValueError) as error:
        return {**row, "status": "diverged", "reason": f"at t = {loop.time:.3f} s: {error}",
                "wall_s": time.perf_counter() - started}
    legs = record.coordinates[:, 6:9]
    with np.errstate(invalid="ignore"):
        lost = np.any(np.abs(record.errors()[:, :9]) > LOST_TRACK, axis=1)
    beyond = np.flatnonzero(~np.all(np.isfinite(record.coordinates), axis=1)
                            | np.any(np.abs(legs) > params.joint_limit, axis=1) | lost)
    if beyond.size:
        return {**row, "status": "diverged", "reason": f"at t = {record.time[beyond[0]]:.3f} s: a leg beyond its "
                f"joint limit, a non-finite state or a passive coordinate {LOST_TRACK:g} m or rad off its reference",
                "wall_s": time.perf_counter() - started}
    summary = report.summarise(record, case.seed, 0.0)
    means = np.array([summary["mean_abs_error"][name] for name in report.COORDINATE_NAMES])
    row.update(status="finished", passive_ratio=float(means[:9].max() / report.PASSIVE_BOUND),
               drone_ratio=float(means[9:].max() / report.ATTITUDE_BOUND),
               worst_passive=report.COORDINATE_NAMES[int(np.argmax(means[:9]))],
               worst_drone=report.COORDINATE_NAMES[9 + int(np.argmax(means[9:]))],
               torque_rms=float(np.sqrt(np.mean(record.torque ** 2))),
               thrust_saturation=float(np.mean(record.thrust >= params.max_thrust)),
               steps=steps, wall_s=time.perf_counter() - started)
    row.update({f"mean_{name}": float(value) for name, value in zip(report.COORDINATE_NAMES, means)})
    return row


def expand(configurations: dict[str, dict[str, Any]], plant_cases: dict[str, dict[str, Any]], missions: list[str],
           seeds: list[int], params_file: str, duration: float | None = None) -> list[Case]:
    """Every (configuration, plant case, mission, seed), plant overrides checked first."""
    for name, overrides in plant_cases.items():
        check_plant_overrides(overrides, f"plant case '{name}'")
    return [Case(configuration, tuple(changes.items()), plant_case, tuple(overrides.items()), mission, seed,
                 params_file, duration)
            for configuration, changes in configurations.items()
            for plant_case, overrides in plant_cases.items() for mission in missions for seed in seeds]


def aggregate(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (configuration, plant case): worst ratios over missions and seeds, runs that diverged, mean torque RMS."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["configuration"], row["plant_case"]), []).append(row)
    table = []
    for (configuration, plant_case), members in groups.items():
        finished = [r for r in members if r["status"] == "finished"]
        failed = [r for r in members if r["status"] != "finished"]
        table.append({
            "configuration": configuration, "plant_case": plant_case, "runs": len(members),
            "diverged": len(failed),
            "passive_ratio": max((r["passive_ratio"] for r in finished), default=math.nan),
            "drone_ratio": max((r["drone_ratio"] for r in finished), default=math.nan),
            "torque_rms": float(np.mean([r["torque_rms"] for r in finished])) if finished else math.nan,
            "thrust_saturation": max((r["thrust_saturation"] for r in finished), default=math.nan),
            "first_failure": failed[0]["reason"] if failed else ""})
    return table


def markdown(table: list[dict[str, Any]]) -> str:
    lines = ["| configuration | plant | passive / bound | drone angles / bound | torque RMS (N m) | "
             "saturated steps | diverged |", "|---|---|---|---|---|---|---|"]
    for row in table:
        lines.append(f"| {row['configuration']} | {row['plant_case']} | {row['passive_ratio']:.2f} | "
                     f"{row['drone_ratio']:.2f} | {row['torque_rms']:.4f} | {row['thrust_saturation']:.1%} | "
                     f"{row['diverged']} of {row['runs']} |")
    return "\n".join(lines)


def comparison(table: list[dict[str, Any]]) -> str:
    """A row per plant case, a column per configuration: 'passive / drone angles' ratios, or the runs that diverged."""
    configurations = list(dict.fromkeys(row["configuration"] for row in table))
    cells = {(row["plant_case"], row["configuration"]): row for row in table}
    lines = ["| plant (true world) | " + " | ".join(configurations) + " |",
             "|---|" + "---|" * len(configurations)]
    for plant_case in dict.fromkeys(row["plant_case"] for row in table):
        entries = []
        for configuration in configurations:
            row = cells.get((plant_case, configuration))
            if row is None:
                entries.append("")
            elif row["diverged"]:
                entries.append(f"diverged ({row['diverged']} of {row['runs']})")
            else:
                entries.append(f"{row['passive_ratio']:.2f} / {row['drone_ratio']:.2f}")
        lines.append(f"| {plant_case} | " + " | ".join(entries) + " |")
    return "\n".join(lines)


def plot(table: list[dict[str, Any]], path: Path) -> Path:
    """Worst error against the joint offset (x and z), one line per configuration, log scale, bounds at 1."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 2, figsize=(11, 4), sharey=True)
    for axis_name, ax in zip(("x", "z"), axes):
        for configuration in dict.fromkeys(row["configuration"] for row in table):
            points = [(0.0, row) for row in table if row["configuration"] == configuration
                      and row["plant_case"] == "nominal"]
            points += [(float(row["plant_case"].split()[3]), row) for row in table
                       if row["configuration"] == configuration
                       and row["plant_case"].startswith(f"joint offset {axis_name} ")]
            points.sort(key=lambda p: p[0])
            if not points:
                continue
            offsets = [p[0] for p in points]
            worst = [max(p[1]["passive_ratio"], p[1]["drone_ratio"]) if not p[1]["diverged"] else np.nan
                     for p in points]
            ax.semilogy(offsets, worst, "o-", label=configuration)
        ax.axhline(1.0, color="k", linestyle="--", linewidth=1, label="paper's bounds")
        ax.set_xlabel(f"joint offset along {axis_name} (mm)")
        ax.set_title(f"offset along the drone's {axis_name} axis")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("worst mean |error| / paper's bound")
    axes[0].legend()
    figure.suptitle("Robustness to joint offsets (missing points diverged)")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fpr-robustness", description=__doc__.splitlines()[0])
    parser.add_argument("--configurations", nargs="+", default=["default", "paper"], choices=sorted(CONFIGURATIONS),
                        help="controller configurations to compare (default: default paper)")
    parser.add_argument("--params", type=Path, default=None,
                        help="ROS 2 parameter file of the controllers (default: fpr_bringup/config/params.yaml)")
    parser.add_argument("--plant-cases", nargs="+", default=None, metavar="NAME",
                        help=f"plant cases to run (default: all {len(PLANT_CASES)}: " + "; ".join(PLANT_CASES).replace("%", "%%") + ")")
    parser.add_argument("--plant-params", type=Path, action="append", default=[], metavar="FILE",
                        help="add a plant case from a partial parameter file (repeatable); named after the file")
    parser.add_argument("--mission", type=Path, action="append", default=None,
                        help="mission YAML (repeatable; default: the paper mission and mission_short.yaml)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4], help="noise seeds (default 0-4)")
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds (default: each mission)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="processes (default: every core)")
    parser.add_argument("--out", type=Path, default=Path("results/robustness"), help="output folder")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.workers < 1:
        parser.error("--workers must be at least 1")
    if any(seed < 0 for seed in args.seeds):
        parser.error("--seeds must be >= 0")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        parser.error("--duration must be a positive number of seconds")
    unknown = sorted(set(args.plant_cases or ()) - set(PLANT_CASES))
    if unknown:
        parser.error(f"unknown plant cases {unknown}; known: {list(PLANT_CASES)}")
    try:
        plant_cases = {name: PLANT_CASES[name] for name in (args.plant_cases or PLANT_CASES)}
        for path in args.plant_params:
            plant_cases[path.stem] = load_plant_overrides(path)
        missions = [str(m) for m in args.mission] if args.mission else [str(config_path(m)) for m in MISSIONS]
        params_file = str(args.params or config_path("params.yaml"))
        RobotParameters.from_yaml(params_file)
        for mission in missions:
            Mission.from_yaml(mission)
        cases = expand({name: CONFIGURATIONS[name] for name in args.configurations}, plant_cases, missions,
                       args.seeds, params_file, args.duration)
        args.out.mkdir(parents=True, exist_ok=True)
    except (ParameterError, MissionError, FileNotFoundError, OSError) as error:
        print(f"fpr-robustness: {error}", file=sys.stderr)
        return 2
    print(f"fpr-robustness: {len(cases)} runs ({len(args.configurations)} configurations x {len(plant_cases)} "
          f"plants x {len(missions)} missions x {len(args.seeds)} seeds) on {args.workers} processes")
    started = time.monotonic()
    rows = []
    tty = sys.stdout.isatty()
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for done, row in enumerate(pool.map(run_case, cases, chunksize=1), start=1):
            rows.append(row)
            if tty or done % max(len(cases) // 10, 1) == 0 or done == len(cases):   # a log gets ten lines
                elapsed = time.monotonic() - started
                print(("\r" if tty else "") + f"  {done}/{len(cases)} runs, "
                      f"{sum(r['status'] != 'finished' for r in rows)} diverged, {elapsed:.0f} s, "
                      f"~{elapsed / done * (len(cases) - done):.0f} s left", end="" if tty else "\n", flush=True)
    if tty:
        print()
    table = aggregate(rows)
    with open(args.out / "runs.csv", "w", newline="") as stream:
        columns = list(dict.fromkeys(key for row in rows for key in row))
        writer = csv.DictWriter(stream, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    with open(args.out / "table.csv", "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(table[0]))
        writer.writeheader()
        writer.writerows(table)
    text = markdown(table)
    (args.out / "table.md").write_text(text + "\n")
    compared = comparison(table)
    (args.out / "comparison.md").write_text(compared + "\n")
    summary = {"configurations": {name: CONFIGURATIONS[name] for name in args.configurations},
               "plant_cases": plant_cases, "missions": [Path(m).name for m in missions], "seeds": args.seeds,
               "params_file": params_file, "plant_override_keys": list(PLANT_OVERRIDE_KEYS),
               "bounds": {"passive": report.PASSIVE_BOUND, "drone_angles": report.ATTITUDE_BOUND},
               "table": table, "wall_s": time.monotonic() - started}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    plot(table, args.out / "robustness_offsets.png")
    print(compared)
    print(f"wrote {args.out}/comparison.md, table.md, table.csv, runs.csv, summary.json, robustness_offsets.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())

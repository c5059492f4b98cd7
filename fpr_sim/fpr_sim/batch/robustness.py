"""`fpr-robustness`: the controllers flown on plants that differ from their model (masses, offsets, drag), over seeds.

A preset of the one batch engine: its cases are sweep cases (`sweep.expand`), each run by
`sweep.run_case` as a Ray task (`sweep_runner`), so a row here is a sweep row. The controllers keep
the `--params` file plus a named configuration's changes; the plant takes one plant case, computed
from that same file (`plant_cases`). The table gives, per configuration and plant case, the worst
mean |error| over missions and seeds as a multiple of the paper's bounds (passive coordinates
7.5e-3, drone angles 1.5e-3), the RMS of the commanded torques (chattering) and the largest share
of steps at which the passive controller saturated some drone's thrust demand (its own flag). A run
that diverges (`sweep.divergence`) or is refused is a row saying so, not a crash.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import (PARAMETER_SCHEMA, PLANT_OVERRIDE_KEYS, ParameterError, RobotParameters,
                                    load_parameter_overlay, load_plant_overrides)
from fpr_control.maths.trajectory import Mission, MissionError

from fpr_sim.batch import monte_carlo_study, sweep_runner, sweep, sweep_table

from fpr_sim.loop import report

_OFFSETS_M = (0.005, 0.01, 0.02, 0.05)
MISSIONS = ("mission_paper.yaml", "mission_short.yaml")
# Controller configurations: changes to the --params file (what the controllers believe and do); `paper` is the
# shipped partial parameter file of the controller as published.
CONFIGURATIONS: dict[str, dict[str, Any] | str] = {
    "default": {},
    "no-observers": {"control.observer_gain": 0.0, "control.attitude_observer_gain": 0.0},
    "paper": "paper_controller.yaml",
    "drag-identification": "drag_identification.yaml",
    "real-robot": "real_robot_controller.yaml",
}


def configuration_changes(name: str) -> dict[str, Any]:
    """The parameter changes of a configuration of CONFIGURATIONS (a shipped partial file read when asked for)."""
    changes = CONFIGURATIONS[name]
    return load_parameter_overlay(config_path(changes)) if isinstance(changes, str) else dict(changes)


def plant_cases(base: RobotParameters) -> dict[str, dict[str, Any]]:
    """The plant cases, as overrides of the parameters `base` the controllers run with (so "+10 %" is of its mass)."""
    cases: dict[str, dict[str, Any]] = {"nominal": {}}
    for axis, index in (("x", 0), ("z", 2)):
        for offset in _OFFSETS_M:
            vector = [0.0, 0.0, 0.0]
            vector[index] = offset
            cases[f"joint offset {axis} {offset * 1000:g} mm"] = {"drone.joint_offset": vector}
    for factor, word in ((1.1, "+10 %"), (0.9, "-10 %")):
        cases[f"drone mass {word}"] = {"drone.mass": base.drone_mass * factor}
        cases[f"platform mass {word}"] = {"platform.mass": base.platform_mass * factor}
    cases["leg inertia x2"] = {"leg.inertia": [2.0 * v for v in base.leg_inertia]}
    cases["drag x2"] = {"disturbance.drag": [2.0 * v for v in base.drag]}
    cases["mass errors together"] = {"drone.mass": base.drone_mass * 1.1, "platform.mass": base.platform_mass * 0.9,
                                     "leg.inertia": [2.0 * v for v in base.leg_inertia]}
    return cases


PLANT_CASE_NAMES = tuple(plant_cases(RobotParameters()))   # the names do not depend on the values


def expand(configurations: dict[str, dict[str, Any]], plants: dict[str, dict[str, Any]], missions: list[str],
           seeds: list[int], params_file: str, duration: float | None = None) -> list[dict]:
    """The sweep cases of every (mission, configuration, plant case, seed); SweepError if a key may not be changed
    there (a plant case's key outside PLANT_OVERRIDE_KEYS, an unknown controller key). Missions are paths (from
    the current folder) or shipped config names."""
    spec = {"params": params_file, "missions": missions, "seeds": seeds, "duration": duration,
            "plant": [{"label": name, "set": overrides} for name, overrides in plants.items()]}
    controllers = sweep.grid([{"label": name, "set": changes} for name, changes in configurations.items()],
                             PARAMETER_SCHEMA, "the study: configuration", Path.cwd())
    return sweep.expand(spec, Path.cwd(), controllers, "the study")


def aggregate(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (configuration, plant case), in the order of the rows: worst ratios over missions and seeds, runs that
    did not finish, mean torque RMS and the largest saturated share."""
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for row in rows:
        groups.setdefault((row["controller_label"], row["plant_label"]), []).append(row)
    table = []
    for (configuration, plant_case), members in groups.items():
        finished = [r for r in members if r["status"] == "finished"]
        failed = [r for r in members if r["status"] != "finished"]
        table.append({
            "configuration": configuration, "plant_case": plant_case, "runs": len(members),
            "diverged": len(failed),
            "passive_ratio": max((r["worst_passive_mean"] / report.PASSIVE_BOUND for r in finished), default=math.nan),
            "drone_ratio": max((r["worst_attitude_mean"] / report.ATTITUDE_BOUND for r in finished), default=math.nan),
            "torque_rms": float(np.mean([r["torque_rms"] for r in finished])) if finished else math.nan,
            "saturated_share": max((r["saturated_share"] for r in finished), default=math.nan),
            "first_failure": failed[0]["reason"] if failed else ""})
    return table


def markdown(table: list[dict[str, Any]]) -> str:
    lines = ["| configuration | plant | passive / bound | drone angles / bound | torque RMS (N m) | "
             "saturated steps | diverged |", "|---|---|---|---|---|---|---|"]
    for row in table:
        lines.append(f"| {row['configuration']} | {row['plant_case']} | {row['passive_ratio']:.2f} | "
                     f"{row['drone_ratio']:.2f} | {row['torque_rms']:.4f} | {row['saturated_share']:.1%} | "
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
                        help="controller configurations to compare (default: default paper; paper: the changes of "
                             "fpr_control/config/paper_controller.yaml)")
    parser.add_argument("--params", type=Path, default=None,
                        help="ROS 2 parameter file of the controllers, which the plant cases change "
                             "(default: fpr_control/config/params.yaml)")
    parser.add_argument("--plant-cases", nargs="+", default=None, metavar="NAME",
                        help=f"plant cases to run (default: all {len(PLANT_CASE_NAMES)}: "
                             + "; ".join(PLANT_CASE_NAMES).replace("%", "%%") + ")")
    parser.add_argument("--plant-params", type=Path, action="append", default=[], metavar="FILE",
                        help="add a plant case from a partial parameter file (repeatable); named after the file")
    parser.add_argument("--mission", type=Path, action="append", default=None,
                        help="mission YAML (repeatable; default: the paper mission and mission_short.yaml)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4], help="noise seeds (default 0-4)")
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds (default: each mission)")
    sweep_runner.add_ray_arguments(parser, "runs")
    monte_carlo_study.add_arguments(parser)
    parser.add_argument("--out", type=Path, default=Path("results/robustness"), help="output folder")
    return parser


def check_arguments(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """What argparse's types cannot check: the seeds, the duration and the plant cases' names (exit 2 if wrong)."""
    if any(seed < 0 for seed in args.seeds):
        parser.error("--seeds must be >= 0")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        parser.error("--duration must be a positive number of seconds")
    unknown = sorted(set(args.plant_cases or ()) - set(PLANT_CASE_NAMES))
    if unknown:
        parser.error(f"unknown plant cases {unknown}; known: {list(PLANT_CASE_NAMES)}")


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    check_arguments(parser, args)
    if args.monte_carlo is not None:
        return monte_carlo_study.study(args, configuration_changes)
    names = list(dict.fromkeys(args.configurations))
    try:
        params_file = str(args.params or config_path("params.yaml"))
        every_plant_case = plant_cases(RobotParameters.from_yaml(params_file))
        plants = {name: every_plant_case[name] for name in (args.plant_cases or PLANT_CASE_NAMES)}
        for path in args.plant_params:
            plants[path.stem] = load_plant_overrides(path)
        configurations = {name: configuration_changes(name) for name in names}
        missions = [str(m) for m in args.mission] if args.mission else list(MISSIONS)
        cases = expand(configurations, plants, missions, args.seeds, params_file, args.duration)
        for spec in {case["mission"]: case["mission_spec"] for case in cases}.values():
            Mission.from_dict(spec)
        args.out.mkdir(parents=True, exist_ok=True)
    except (ParameterError, MissionError, sweep.SweepError, OSError) as error:
        print(f"fpr-robustness: {error}", file=sys.stderr)
        return 2
    started_at = time.monotonic()
    print(f"fpr-robustness: {len(cases)} runs ({len(names)} configurations x {len(plants)} plants x "
          f"{len(missions)} missions x {len(args.seeds)} seeds)")
    rows, _ = sweep_runner.run_all(cases, args.address, args.workers)
    table = aggregate(rows)
    sweep_table.write_table(rows, args.out / "runs")
    sweep_table.write_table(table, args.out / "table")
    (args.out / "table.md").write_text(markdown(table) + "\n")
    compared = comparison(table)
    (args.out / "comparison.md").write_text(compared + "\n")
    summary = {"configurations": configurations, "plant_cases": plants, "missions": missions, "seeds": args.seeds,
               "params_file": params_file, "plant_override_keys": list(PLANT_OVERRIDE_KEYS),
               "bounds": {"passive": report.PASSIVE_BOUND, "drone_angles": report.ATTITUDE_BOUND},
               "table": table, "wall_s": time.monotonic() - started_at}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    plot(table, args.out / "robustness_offsets.png")
    print(compared)
    print(f"wrote {args.out}/comparison.md, table.md, table.csv, table.parquet, runs.csv, runs.parquet, "
          "summary.json, robustness_offsets.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())

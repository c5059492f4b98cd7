"""`fpr-robustness --monte-carlo N`: plants drawn from a tolerance file, flown as sweep cases on Ray, certified.

Run i draws its plant override and measurement-noise seed from (--seed, i) (monte_carlo.draw_plant) and flies
the one mission under every named controller configuration, each run a sweep case run by `sweep.run_case` as a
Ray task (the one batch engine: the same rows and divergence rule as fpr-sweep). The output folder holds
runs.csv/.parquet (the sweep's rows), summary.json, certificate.md (per configuration: success rate, P50/P95/P99
of the worst ratios), worst_ratios.png (their CDF, the bound marked) and worst/: the worst runs' plant override
files, each opening with the fpr-paper-sim command that replays it exactly.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from fpr_control.common import cli_types
from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import (PARAMETER_SCHEMA, ParameterError, RobotParameters, plant_parameters)
from fpr_control.maths.trajectory import Mission, MissionError

from fpr_sim.batch import monte_carlo, sweep, sweep_runner, sweep_table, tune
from fpr_sim.loop import report

TOLERANCE = "tolerance_real_robot.yaml"
WORST_CASES = 5


def add_arguments(parser: argparse.ArgumentParser) -> None:
    group = parser.add_argument_group("Monte Carlo")
    group.add_argument("--monte-carlo", type=sweep_runner.positive_int, default=None, metavar="N",
                       help="instead of the plant cases, fly N plants drawn from --tolerance on the one mission "
                            "(--mission, default the paper's) for each configuration; --seeds and --plant-* unused")
    group.add_argument("--tolerance", type=Path, default=None, metavar="FILE",
                       help=f"tolerance file of the draws (default: fpr_sim/config/{TOLERANCE})")
    group.add_argument("--seed", type=cli_types.seed, default=0,
                       help="seed of the draws: run i depends on (seed, i) only (default 0)")


def load_tolerance(path: str | Path) -> dict[str, dict[str, Any]]:
    """The checked distributions of a tolerance file (monte_carlo.parse_tolerance); ToleranceError if malformed."""
    try:
        section, _ = sweep.read_section(path, "tolerance")
    except sweep.SweepError as error:
        raise monte_carlo.ToleranceError(str(error)) from None
    return monte_carlo.parse_tolerance(section, str(path))


def study_cases(configurations: Mapping[str, dict[str, Any]], tolerance: Mapping[str, Mapping[str, Any]],
                runs: int, seed: int, params_file: str, mission: str, duration: float | None) -> list[dict]:
    """The sweep cases of runs x configurations, run-major (run i's cases are i * len(configurations) on); each
    draw is checked against the schema first, so a tolerance beyond a parameter's range stops the study here."""
    base = RobotParameters.from_yaml(params_file)
    controllers = sweep.grid([{"label": name, "set": changes} for name, changes in configurations.items()],
                             PARAMETER_SCHEMA, "the study: configuration", Path.cwd())
    cases: list[dict] = []
    for index in range(runs):
        plant, noise_seed = monte_carlo.draw_plant(tolerance, base.to_flat(), seed, index)
        try:
            plant_parameters(base, plant)
        except ParameterError as error:
            raise ParameterError(f"Monte-Carlo run {index} drew a plant outside the schema: {error}") from None
        spec = {"params": params_file, "missions": [mission], "seeds": [noise_seed], "duration": duration,
                "plant": [{"label": f"run {index}", "set": plant}]}
        for case in sweep.expand(spec, Path.cwd(), controllers, "the study"):
            cases.append({**case, "index": len(cases)})
    return cases


def study(args: argparse.Namespace, configuration_changes: Callable[[str], dict[str, Any]]) -> int:
    """fpr-robustness's Monte-Carlo mode (args from its parser): the cases, their rows on Ray, the certificate."""
    if args.mission and len(args.mission) > 1:
        print("fpr-robustness: --monte-carlo flies one mission; give at most one --mission", file=sys.stderr)
        return 2
    try:
        params_file = str(args.params or config_path("params.yaml"))
        mission = str(args.mission[0] if args.mission else config_path("mission_paper.yaml"))
        Mission.from_yaml(mission)
        tolerance_file = str(args.tolerance or config_path(TOLERANCE, "fpr_sim"))
        tolerance = load_tolerance(tolerance_file)
        configurations = {name: configuration_changes(name) for name in dict.fromkeys(args.configurations)}
        cases = study_cases(configurations, tolerance, args.monte_carlo, args.seed, params_file, mission,
                            args.duration)
        args.out.mkdir(parents=True, exist_ok=True)
    except (ParameterError, MissionError, monte_carlo.ToleranceError, sweep.SweepError, OSError) as error:
        print(f"fpr-robustness: {error}", file=sys.stderr)
        return 2
    print(f"fpr-robustness: Monte Carlo, {args.monte_carlo} plants from {tolerance_file} (seed {args.seed}) x "
          f"{len(configurations)} configurations = {len(cases)} runs")
    started_at = time.monotonic()
    rows, flying_s = sweep_runner.run_all(cases, args.address, args.workers)
    setting = {"runs": args.monte_carlo, "seed": args.seed, "tolerance_file": tolerance_file,
               "tolerance": tolerance, "params_file": params_file, "mission": mission, "duration": args.duration,
               "configurations": configurations}
    summary = write_certificate(args.out, rows, cases, setting, flying_s, time.monotonic() - started_at)
    print(summary["markdown"])
    print(f"wrote {args.out}/certificate.md, summary.json, runs.csv, runs.parquet, worst_ratios.png, worst/")
    return 0


def write_certificate(out: Path, rows: list[dict], cases: Sequence[Mapping[str, Any]], setting: Mapping[str, Any],
                      flying_s: float, wall_s: float) -> dict[str, Any]:
    """runs.*, the worst cases' files, certificate.md, worst_ratios.png and summary.json; returns the summary."""
    sweep_table.write_table(rows, out / "runs")
    by_configuration: dict[str, list[dict]] = {}
    for row in rows:
        by_configuration.setdefault(row["controller_label"], []).append(row)
    certificates = {}
    for name, members in by_configuration.items():
        controller_file = controller_overlay(out, name, setting["configurations"][name])
        worst = [save_worst_case(out / "worst", rank, row, cases[row["case_index"]], setting, controller_file)
                 for rank, row in enumerate(monte_carlo.worst_rows(members, WORST_CASES), start=1)]
        certificates[name] = {**monte_carlo.statistics(members), "worst_cases": worst}
    per_hour = 3600.0 * len(rows) / flying_s if rows and flying_s > 0 else math.nan
    summary = {**setting, "bounds": {"passive": report.PASSIVE_BOUND, "drone_angles": report.ATTITUDE_BOUND},
               "success_rule": "finished (sweep.divergence) and every mean |error| within its bound "
                               "(report.within_paper_bounds)",
               "certificates": certificates, "wall_s": wall_s, "flying_s": flying_s, "runs_per_hour": per_hour,
               "hours_per_1000_runs": 1000.0 / per_hour if per_hour > 0 else math.nan}
    summary["markdown"] = markdown(certificates, per_hour)
    (out / "certificate.md").write_text(summary["markdown"] + "\n")
    (out / "summary.json").write_text(json.dumps(summary, indent=2, default=float) + "\n")
    plot(by_configuration, out / "worst_ratios.png")
    return summary


def controller_overlay(out: Path, name: str, changes: Mapping[str, Any]) -> Path | None:
    """A partial parameter file of a configuration's changes, for the replay commands (None: no changes)."""
    if not changes:
        return None
    return tune.write_parameter_file(changes, out / f"controller_{name}.yaml",
                                     f"the changes of the controller configuration {name}")


def save_worst_case(folder: Path, rank: int, row: Mapping[str, Any], case: Mapping[str, Any],
                    setting: Mapping[str, Any], controller_file: Path | None) -> dict[str, Any]:
    """The run's plant override file, its first lines the outcome and the fpr-paper-sim command that replays it."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{row['controller_label']}_{rank}_run_{row['plant_label'].split()[-1]}.yaml"
    passive, drone = monte_carlo.worst_ratios(row)
    command = " ".join(["fpr-paper-sim", "--params", setting["params_file"],
                        *(["--params", str(controller_file)] if controller_file else []),
                        "--plant-params", str(path), "--seed", str(case["seed"]), "--mission", setting["mission"],
                        *(["--duration", repr(case["duration"])] if case["duration"] is not None else [])])
    outcome = (f"{row['status']}: {row['reason']}" if row["status"] != "finished"
               else f"passive {passive:.4f} / drone angles {drone:.4f} of the paper's bounds")
    tune.write_parameter_file(case["plant"], path, f"Monte-Carlo {row['plant_label']} of seed {setting['seed']}, "
                              f"configuration {row['controller_label']}: {outcome}\n# replay: {command}")
    return {"file": str(path), "run": row["plant_label"], "noise_seed": case["seed"], "status": row["status"],
            "reason": row["reason"], "passive_ratio": passive, "drone_ratio": drone, "replay": command}


def markdown(certificates: Mapping[str, Mapping[str, Any]], runs_per_hour: float) -> str:
    """A row per configuration: success rate, runs that did not finish, P50/P95/P99 'passive / drone angles'."""
    lines = ["| configuration | runs | within the bounds | not finished | P50 | P95 | P99 |",
             "|---|---|---|---|---|---|---|"]
    for name, certificate in certificates.items():
        cells = [" / ".join(_ratio(certificate["percentiles"][kind][f"P{p}"]) for kind in ("passive", "drone_angles"))
                 for p in monte_carlo.PERCENTILES]
        lines.append(f"| {name} | {certificate['runs']} | {certificate['success_rate']:.1%} "
                     f"[{certificate['success_lower_bound']:.1%}, {certificate['success_upper_bound']:.1%}] | "
                     f"{certificate['not_finished']} | " + " | ".join(cells) + " |")
    lines.append(f"\nWithin the bounds: the share of runs [its one-sided {monte_carlo.CONFIDENCE:.0%} Clopper-Pearson "
                 "lower and upper bounds]; P50/P95/P99: worst mean |error| / the paper's bound, passive / drone angles "
                 f"(a run that did not finish counts as infinite); {runs_per_hour:.0f} runs per hour.")
    return "\n".join(lines)


def _ratio(value: float) -> str:
    return f"{value:.2f}" if math.isfinite(value) else "not finished"


def plot(by_configuration: Mapping[str, Sequence[Mapping[str, Any]]], path: Path) -> Path:
    """The empirical CDF of each run's larger worst ratio, one line per configuration, log scale, bound at 1;
    the runs that did not finish are the share the curve never reaches."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, ax = plt.subplots(figsize=(7, 4.5))
    for name, rows in by_configuration.items():
        worst = np.sort([max(monte_carlo.worst_ratios(row)) for row in rows])
        finite = worst[np.isfinite(worst)]
        shares = np.arange(1, finite.size + 1) / worst.size
        ax.step(finite, shares, where="post", label=f"{name} ({worst.size - finite.size} of {worst.size} "
                                                    "not finished)")
    ax.axvline(1.0, color="k", linestyle="--", linewidth=1, label="paper's bounds")
    ax.set_xscale("log")
    ax.set_ylim(0.0, 1.0)
    ax.set_xlabel("worst mean |error| / paper's bound (the larger of passive and drone angles)")
    ax.set_ylabel("share of runs at or below")
    ax.set_title("Monte Carlo over the tolerance file")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper left")
    figure.tight_layout()
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path

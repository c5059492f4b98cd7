"""`fpr-tune`: controller gains by Ray Tune, the smallest worst-case objective over missions, seeds and true worlds, in
a trial budget.

A tune file is YAML with a top-level `tune:` mapping: the keys a sweep file shares (params,
missions, seeds, duration, noise, drag, plant; `sweep` says what they mean) and

    space:                      the controller parameters searched (control.*), each one of
      control.kp: {loguniform: [1, 20]}       {uniform: [low, high]}, {loguniform: [low, high]},
      control.smc_eps: {choice: [0.5, 1, 2]}  {choice: [values]}
    trials: 20                  the trial budget; the first trial is the base parameter file itself
    search_seed: 0              seed of the random search (default 0)

A trial runs every case (missions x plant grid x seeds) with its gains, one after the other
(`sweep.run_case`), and scores their worst case (`sweep.worst_case` of `sweep.objective`, the number
`fpr-sweep` reports): a trial whose thrust saturates or whose case fails scores inf. The output
folder gets `best_params.yaml` (a complete parameter file, valid for `--params`), `trials.parquet`
and `trials.csv` (a row per trial), `summary.json` and `tuning.png`.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path
from typing import Any, Mapping, Sequence

import yaml

from fpr_control.common.cli_types import existing_file
from fpr_control.common.parameters import PARAMETER_SCHEMA

from fpr_sim.batch import sweep, sweep_table
from fpr_sim.batch.sweep_runner import Progress, add_ray_arguments, connect, positive_int, warm_kernels

os.environ.setdefault("TUNE_DISABLE_AUTO_CALLBACK_LOGGERS", "1")   # the trials table is ours
os.environ.setdefault("RAY_AIR_NEW_OUTPUT", "0")                   # with verbose=0: no tables on stdout
DISTRIBUTIONS = ("uniform", "loguniform", "choice")
_TUNE_KEYS = sweep.COMMON_KEYS + ("space", "trials", "search_seed")


def load_tune(path: str | Path) -> tuple[list[dict], dict[str, tuple[str, list]], int, int]:
    """(the cases of one trial with the base gains, the search space {key: (distribution, arguments)},
    the trial budget, the search seed); SweepError (one line) if the file is malformed."""
    spec, base_dir = sweep.read_section(path, "tune")
    sweep.check_keys(spec, _TUNE_KEYS, f"{path}: tune")
    space = search_space(spec.get("space"), f"{path}: space")
    trials, search_seed = spec.get("trials", 20), spec.get("search_seed", 0)
    for name, value in (("trials", trials), ("search_seed", search_seed)):
        if not (sweep.is_int(value) and value >= (1 if name == "trials" else 0)):
            raise sweep.SweepError(
                f"{path}: {name} = {value!r} must be a {'positive' if name == 'trials' else 'non-negative'} integer"
            )
    return sweep.expand(spec, base_dir, [(None, {})], str(path)), space, trials, search_seed


def search_space(value: Any, where: str) -> dict[str, tuple[str, list]]:
    """{control.* key: (distribution, arguments)}, each checked against the parameter's accepted range."""
    if not isinstance(value, Mapping) or not value:
        raise sweep.SweepError(f"{where}: expected a mapping of control.* parameters to distributions")
    space = {}
    for key, distribution in value.items():
        spec = PARAMETER_SCHEMA.get(key)
        if spec is None or not key.startswith("control.") or spec.length:
            raise sweep.SweepError(f"{where}: {key} is not a scalar controller parameter (control.*)")
        if not (isinstance(distribution, Mapping) and len(distribution) == 1
                and next(iter(distribution)) in DISTRIBUTIONS):
            raise sweep.SweepError(f"{where}: {key}: expected one of {', '.join(DISTRIBUTIONS)}, e.g. "
                                   f"{{loguniform: [1, 20]}}, got {distribution!r}")
        (kind, arguments), = distribution.items()
        values = arguments if isinstance(arguments, list) else []
        if not values or not all(sweep.is_number(v) for v in values) or (kind != "choice" and (
                len(values) != 2 or not values[0] < values[1] or (kind == "loguniform" and values[0] <= 0))):
            raise sweep.SweepError(f"{where}: {key}: {kind} takes " + (
                "[values]" if kind == "choice" else "[low, high] with low < high" +
                (", low > 0" if kind == "loguniform" else "")) + f", got {arguments!r}")
        outside = [v for v in values if not (spec.low <= v <= spec.high) or (v == spec.low and not spec.low_inclusive)]
        if outside:
            raise sweep.SweepError(f"{where}: {key}: {outside[0]} is outside the accepted range; {spec.accepted()}")
        space[key] = (kind, [float(v) for v in values])
    return space


def trial_cases(base_cases: list[dict], config: Mapping[str, float], label: str) -> list[dict]:
    """The cases of one trial: the base cases with the trial's gains as their controller values."""
    cases = []
    for base in base_cases:
        case = {**base, "controller": {key: float(value) for key, value in config.items()},
                "controller_label": label}
        case["hash"] = sweep.case_hash(case)
        cases.append(case)
    return cases


def trial_metrics(rows: Sequence[Mapping[str, Any]]) -> dict:
    """What a trial reports: the objective (its worst case) and what explains it."""
    finished = [row for row in rows if row.get("status") == "finished"]
    failures = [row for row in rows if row.get("status") != "finished"]
    return {"objective": sweep.worst_case(rows),
            "worst_passive_mean": max((row["worst_passive_mean"] for row in finished), default=math.nan),
            "worst_attitude_mean": max((row["worst_attitude_mean"] for row in finished), default=math.nan),
            "peak_thrust": max((row["peak_thrust"] for row in finished), default=math.nan),
            "saturated": any(row.get("saturated") for row in finished), "cases": len(rows),
            "failed": len(failures), "failure": failures[0]["reason"] if failures else "",
            "kernels_compiled": sum(row.get("kernels_compiled") or 0 for row in rows),
            "code_version": ",".join(sorted({row["code_version"] for row in rows if row.get("code_version")})),
            "case_wall_s": sum(row.get("wall_s") or 0.0 for row in rows)}


def _trial(config: dict, base_cases: list[dict]) -> None:
    """A Ray Tune function trainable: run the trial's cases, report the metrics once."""
    from ray import tune

    label = f"trial {tune.get_context().get_trial_id()}"
    tune.report(trial_metrics([sweep.run_case(case) for case in trial_cases(base_cases, config, label)]))


def write_parameter_file(flat: Mapping[str, Any], path: Path, comment: str) -> Path:
    """A ROS 2 parameter file of `flat` (`/**: ros__parameters:` with the dotted names nested), `comment` on top."""
    tree: dict[str, Any] = {}
    for name, value in flat.items():
        *groups, leaf = name.split(".")
        node = tree
        for group in groups:
            node = node.setdefault(group, {})
        node[leaf] = value
    path.write_text(f"# {comment}\n" + yaml.safe_dump({"/**": {"ros__parameters": tree}}, sort_keys=False))
    return path


def tune(base_cases: list[dict], space: Mapping[str, tuple[str, list]], trials: int, search_seed: int,
         out: Path, slots: int) -> list[dict]:
    """Run the search on the connected Ray; returns a row per trial (config, metrics), the base gains first."""
    from ray import tune as ray_tune
    from ray.tune.search.basic_variant import BasicVariantGenerator

    distributions = {key: getattr(ray_tune, kind)(*arguments) if kind != "choice" else ray_tune.choice(arguments)
                     for key, (kind, arguments) in space.items()}
    base = {key: base_cases[0]["params"][key] for key in space}
    progress = Progress(trials)

    class _Progress(ray_tune.Callback):
        def on_trial_complete(self, iteration, trials, trial, **info):
            progress.update({"status": "finished" if math.isfinite(trial.last_result.get("objective", math.inf))
                             else "failed"})

        def on_trial_error(self, iteration, trials, trial, **info):
            progress.update({"status": "crashed"})

    tuner = ray_tune.Tuner(
        ray_tune.with_resources(ray_tune.with_parameters(_trial, base_cases=base_cases), {"cpu": 1}),
        param_space=distributions,
        tune_config=ray_tune.TuneConfig(
            metric="objective", mode="min", num_samples=trials,
            search_alg=BasicVariantGenerator(points_to_evaluate=[base], random_state=search_seed,
                                             max_concurrent=slots)),
        run_config=ray_tune.RunConfig(storage_path=str((out / "ray_tune").resolve()), name="fpr-tune", verbose=0,
                                      callbacks=[_Progress()]))
    results = tuner.fit()
    progress.close()
    rows: list[dict[str, Any]] = []
    for result in sorted(list(results), key=lambda result: result.path):   # trial order: the base gains first
        metrics, error = result.metrics or {}, result.error
        rows.append({"trial": len(rows), **{key: result.config.get(key) for key in space},
                     **{k: metrics.get(k) for k in trial_metrics([])},
                     **({"objective": math.inf, "failed": len(base_cases), "failure": f"trial crashed: {error}"[:500]}
                        if error else {})})
    return rows


def plot(rows: Sequence[Mapping[str, Any]], keys: list[str], folder: Path) -> Path:
    """tuning.png: the objective of each trial and the best so far, then the objective against each gain (log)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(1, 1 + len(keys), figsize=(4 * (1 + len(keys)), 4), squeeze=False)
    axes = axes[0]
    scores = [row["objective"] if math.isfinite(row["objective"]) else math.nan for row in rows]
    best = [min((s for s in scores[:n + 1] if math.isfinite(s)), default=math.nan) for n in range(len(scores))]
    axes[0].plot(range(len(rows)), scores, "o", label="trial")
    axes[0].step(range(len(rows)), best, where="post", label="best so far")
    axes[0].set_xlabel("trial (0: the base parameters)")
    axes[0].set_title("objective (worst error / paper's bound)")
    for ax, key in zip(axes[1:], keys):
        ax.plot([row[key] for row in rows], scores, "o")
        ax.set_xscale("log")
        ax.set_xlabel(key)
    for ax in axes:
        ax.set_yscale("log")
        ax.axhline(1.0, color="k", linestyle="--", linewidth=1)
    axes[0].legend(fontsize=8)
    figure.tight_layout()
    path = Path(folder) / "tuning.png"
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="fpr-tune", description=__doc__.splitlines()[0])
    parser.add_argument("tune_file", type=existing_file, help="tune YAML (see fpr_sim/config/tune_example.yaml)")
    parser.add_argument("--out", type=Path, default=None, help="output folder (default: results/<tune file name>)")
    parser.add_argument("--trials", type=positive_int, default=None, help="trial budget (default: the file's `trials`)")
    add_ray_arguments(parser, "trials")
    parser.add_argument("--no-plots", action="store_true", help="no tuning.png")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        base_cases, space, trials, search_seed = load_tune(args.tune_file)
    except sweep.SweepError as error:
        print(f"fpr-tune: {error}", file=sys.stderr)
        return 2
    trials = args.trials or trials
    out = args.out or Path("results") / args.tune_file.stem
    out.mkdir(parents=True, exist_ok=True)
    print(f"fpr-tune: {trials} trials of {len(base_cases)} cases each over {', '.join(space)}", file=sys.stderr)
    warm_kernels()
    start = time.monotonic()
    started, slots = connect(args.address, args.workers)
    try:
        rows = tune(base_cases, space, trials, search_seed, out, slots)
    finally:
        if started:
            import ray
            ray.shutdown()
    paths = sweep_table.write_table(rows, out / "trials")
    best = min(rows, key=lambda row: row["objective"])
    feasible = math.isfinite(best["objective"])
    if feasible:
        flat = {**base_cases[0]["params"], **{key: best[key] for key in space}}
        best_path = write_parameter_file(
            flat, out / "best_params.yaml", f"fpr-tune {args.tune_file}: best of {len(rows)} trials, objective "
            f"{best['objective']:.4g} (base parameters: {rows[0]['objective']:.4g})")
        paths.append(best_path)
    summary = {"tune_file": str(args.tune_file.resolve()), "space": {k: list(v) for k, v in space.items()},
               "trials": len(rows), "cases_per_trial": len(base_cases), "search_seed": search_seed,
               "best": {key: best[key] for key in list(space) + ["objective", "trial"]} if feasible else None,
               "base_objective": rows[0]["objective"], "wall_s": time.monotonic() - start,
               "driver_code_version": sweep.code_version(),
               "objective": "worst over the trial's cases of sweep.objective (worst mean |error| / the paper's bound; "
                            "inf: saturated or not finished)"}
    paths.append(sweep_table.write_summary(summary, out))
    if not args.no_plots:
        paths.append(plot(rows, list(space), out))
    print(f"fpr-tune: best objective {best['objective']:.4g} (trial {best['trial']}; base {rows[0]['objective']:.4g}); "
          f"wrote {', '.join(p.name for p in paths)} in {out}", file=sys.stderr)
    if not feasible:
        print("fpr-tune: no trial finished without saturation or failure; no best_params.yaml", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

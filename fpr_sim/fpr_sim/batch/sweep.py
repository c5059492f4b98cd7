"""Batch runs without Ray: a sweep file expanded into cases, each case's hash, the objective, and `run_case` (one run ->
one row).

A sweep file is YAML with a top-level `sweep:` mapping:

    params: params.yaml        base parameter file (a path relative to the sweep file, else a shipped config name)
    missions: [mission_short.yaml]     the same lookup
    seeds: [0, 1, 2]           or {range: [first, stop]}
    duration: 2.0              simulated seconds per case (optional; default: each whole mission)
    noise: true                measurement noise (default true)
    drag: true                 drag on the plant (default true)
    plant: <grid>              the true world: keys of fpr_control.common.parameters.PLANT_OVERRIDE_KEYS
    controller: <grid>         what the controllers read: any key of the parameter file (the plant takes it too
                               unless the plant grid overrides it)

A grid is one block or a list of blocks (their union). A block is a mapping of
    product: {key: [values]}   every combination,
    zip: {key: [values]}       lists of one length advanced together (crossed with the product),
    set: {key: value}          fixed in every case of the block (or the name of a partial parameter file,
                               `/**: ros__parameters:`, that holds them: e.g. paper_controller.yaml),
    label: name                recorded with each case (e.g. `paper` for the controller as published).
A list of values may also be written {linspace: [first, last, count]} or {geomspace: [first, last, count]}.
The cases are missions x controller x plant x seeds. A case is a plain dict holding the values themselves
(parameters and mission, not file names), so a worker anywhere runs it from the dict alone; its hash names it
in the results. Keys are checked when the file is read; values only when a case runs, so a bad value is that
case's row (`refused`), not the end of the sweep.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import resource
import socket
import sys
import time
from pathlib import Path
from typing import Any, Iterable, Mapping

import numpy as np
import yaml

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import (PARAMETER_SCHEMA, PLANT_OVERRIDE_KEYS, ParameterError, RobotParameters,
                                    load_parameter_overlay)
from fpr_control.maths.trajectory import Mission, MissionError

from fpr_sim.loop import report

STATUSES = ("finished", "diverged", "refused", "crashed")
LOST_TRACK = 1.0   # m or rad: a passive coordinate this far from its reference has lost the mission
COMMON_KEYS = ("params", "missions", "seeds", "duration", "noise", "drag", "plant")
_BLOCK_KEYS = ("product", "zip", "set", "label")
_NOT_HASHED = ("hash", "index")


class SweepError(ValueError):
    """A sweep (or tune) file is malformed: unknown key, wrong shape, a file that cannot be read."""


# --- the objective: one function, reported by fpr-sweep and minimised by fpr-tune -------------------------------
def objective(mean_abs_error: Mapping[str, float], saturated: bool) -> float:
    """The worst mean |error| over the 18 coordinates, each divided by the paper's bound for it (passive coordinates
    report.PASSIVE_BOUND, drone angles report.ATTITUDE_BOUND): below 1 means within the paper's bounds. A run in
    which the passive controller saturated a thrust demand scores inf, as does a non-finite error."""
    if saturated:
        return math.inf
    ratios = [mean_abs_error[name] / (report.PASSIVE_BOUND if index < 9 else report.ATTITUDE_BOUND)
              for index, name in enumerate(report.COORDINATE_NAMES)]
    worst = max(ratios)
    return worst if math.isfinite(worst) else math.inf


def worst_case(rows: Iterable[Mapping[str, Any]]) -> float:
    """The objective of a configuration over its cases (missions x seeds x plants): the largest row objective;
    inf if a case did not finish cleanly or there is none."""
    values = [row.get("objective", math.inf) for row in rows]
    return max(values) if values else math.inf


# --- reading a sweep file -----------------------------------------------------------------------------------------
def read_section(path: str | Path, section: str) -> tuple[Mapping[str, Any], Path]:
    """The `section:` mapping of a YAML file and the folder its relative paths start from."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise SweepError(f"cannot read {path}: {error}") from error
    if not isinstance(document, Mapping) or not isinstance(document.get(section), Mapping):
        raise SweepError(f"{path}: expected a top-level '{section}:' mapping")
    return document[section], path.resolve().parent


def load_sweep(path: str | Path) -> list[dict]:
    """The cases of a sweep file, in order; SweepError (one line) if the file is malformed."""
    spec, base_dir = read_section(path, "sweep")
    check_keys(spec, COMMON_KEYS + ("controller",), f"{path}: sweep")
    controller = grid(spec.get("controller"), PARAMETER_SCHEMA, f"{path}: controller", base_dir)
    return expand(spec, base_dir, controller, str(path))


def expand(spec: Mapping[str, Any], base_dir: Path, controllers: list[tuple[str | None, dict]],
           source: str) -> list[dict]:
    """Cases of missions x controllers x plant grid x seeds from the common keys of a sweep or tune section."""
    params_file = _resolve(spec.get("params", "params.yaml"), base_dir, f"{source}: params")
    try:
        base = RobotParameters.from_yaml(params_file).to_flat()
    except ParameterError as error:
        raise SweepError(f"{source}: base parameter file: {error}") from error
    missions = [(str(name), _mission_spec(_resolve(name, base_dir, f"{source}: missions")))
                for name in _list(spec.get("missions", ["mission_paper.yaml"]), f"{source}: missions")]
    seeds = _seeds(spec.get("seeds", [0]), f"{source}: seeds")
    duration = spec.get("duration")
    if duration is not None and not (is_number(duration) and math.isfinite(duration) and duration > 0):
        raise SweepError(f"{source}: duration = {duration!r} must be a positive number of seconds (or absent)")
    flags = {}
    for flag in ("noise", "drag"):
        flags[flag] = spec.get(flag, True)
        if not isinstance(flags[flag], bool):
            raise SweepError(f"{source}: {flag} = {flags[flag]!r} must be true or false")
    plants = grid(spec.get("plant"), PLANT_OVERRIDE_KEYS, f"{source}: plant", base_dir)
    cases: list[dict[str, Any]] = []
    seen: dict[str, int] = {}
    for (mission, mission_spec), (c_label, c_values), (p_label, p_values), seed in itertools.product(
            missions, controllers, plants, seeds):
        case = {"index": len(cases), "mission": mission, "mission_spec": mission_spec, "params": base,
                "controller": c_values, "controller_label": c_label, "plant": p_values, "plant_label": p_label,
                "seed": seed, "duration": None if duration is None else float(duration), **flags}
        case["hash"] = case_hash(case)
        if case["hash"] in seen:
            raise SweepError(f"{source}: cases {seen[case['hash']]} and {case['index']} are the same case "
                             f"(a value repeated in a grid?)")
        seen[case["hash"]] = case["index"]
        cases.append(case)
    return cases


def grid(value: Any, allowed: Iterable[str], where: str, base_dir: Path) -> list[tuple[str | None, dict]]:
    """(label, {dotted key: value}) for every combination of a grid (one block or a list of blocks); a file named
    by `set` is looked for as the sweep's other files (`base_dir`, then the shipped config files)."""
    if value is None:
        return [(None, {})]
    blocks = value if isinstance(value, list) else [value]
    if not blocks:
        raise SweepError(f"{where}: an empty list of blocks gives no case; leave the grid out instead")
    allowed = set(allowed)
    combinations = []
    for number, block in enumerate(blocks, start=1):
        here = f"{where} block {number}" if isinstance(value, list) else where
        if not isinstance(block, Mapping):
            raise SweepError(f"{here}: expected a mapping of {', '.join(_BLOCK_KEYS)}, got {block!r}")
        check_keys(block, _BLOCK_KEYS, here)
        parts = {part: block.get(part) or {} for part in ("product", "zip", "set")}
        if isinstance(parts["set"], str):
            parts["set"] = _parameter_overlay(parts["set"], base_dir, f"{here}: set")
        for part, mapping in parts.items():
            if not isinstance(mapping, Mapping):
                raise SweepError(f"{here}: {part} must map parameter names to values, got {mapping!r}")
            unknown = sorted(set(mapping) - allowed)
            if unknown:
                raise SweepError(f"{here}: {', '.join(map(str, unknown))} cannot be swept here; accepted: "
                                 f"{', '.join(sorted(allowed))}")
        repeated = sorted(set(parts["product"]) & set(parts["zip"]) | (set(parts["product"]) | set(parts["zip"]))
                          & set(parts["set"]))
        if repeated:
            raise SweepError(f"{here}: {', '.join(repeated)} given twice (product, zip, set)")
        product_axes = [[(key, v) for v in _values(values, f"{here}: product {key}")]
                        for key, values in parts["product"].items()]
        zipped = {key: _values(values, f"{here}: zip {key}") for key, values in parts["zip"].items()}
        if len({len(values) for values in zipped.values()}) > 1:
            raise SweepError(f"{here}: zip lists differ in length: "
                             f"{', '.join(f'{k} {len(v)}' for k, v in zipped.items())}")
        zip_rows = [dict(zip(zipped, row)) for row in zip(*zipped.values())] if zipped else [{}]
        label = block.get("label")
        if label is not None and not isinstance(label, str):
            raise SweepError(f"{here}: label must be a string, got {label!r}")
        fixed = {key: _normal(v) for key, v in parts["set"].items()}
        for axes in itertools.product(*product_axes):
            for zip_row in zip_rows:
                combinations.append((label, {**fixed, **dict(axes), **zip_row}))
    return combinations


def case_hash(case: Mapping[str, Any]) -> str:
    """16 hex digits of the SHA-256 of the case's canonical JSON (its position in a sweep left out)."""
    canonical = json.dumps({k: v for k, v in case.items() if k not in _NOT_HASHED}, sort_keys=True,
                           separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def describe(case: Mapping[str, Any]) -> str:
    """One line naming a case: index, hash, mission, seed, labels and swept values."""
    parts = [f"{case['index']:5d} {case['hash']} {case['mission']} seed={case['seed']}"]
    for kind in ("controller", "plant"):
        if case[f"{kind}_label"]:
            parts.append(f"{kind}={case[f'{kind}_label']}")
        parts += [f"{key}={value}" for key, value in case[kind].items()]
    return " ".join(parts)


def _resolve(name: Any, base_dir: Path, where: str) -> Path:
    if not isinstance(name, str) or not name:
        raise SweepError(f"{where}: expected a file name, got {name!r}")
    path = Path(name).expanduser()
    candidate = path if path.is_absolute() else base_dir / path
    if candidate.is_file():
        return candidate
    try:
        return config_path(name, "fpr_sim", "fpr_control")
    except FileNotFoundError:
        raise SweepError(f"{where}: {name} is neither a file ({candidate}) nor a shipped config file") from None


def _parameter_overlay(name: str, base_dir: Path, where: str) -> dict:
    try:
        return load_parameter_overlay(_resolve(name, base_dir, where))
    except ParameterError as error:
        raise SweepError(f"{where}: {error}") from error


def _mission_spec(path: Path) -> dict:
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as error:
        raise SweepError(f"cannot read mission file {path}: {error}") from error
    if not isinstance(document, Mapping) or not isinstance(document.get("mission"), Mapping):
        raise SweepError(f"{path}: expected a top-level 'mission:' mapping")
    return json.loads(json.dumps(document["mission"]))  # plain JSON types: hashable and sendable as they are


def check_keys(mapping: Mapping[str, Any], accepted: tuple[str, ...], where: str) -> None:
    unknown = sorted(map(str, set(mapping) - set(accepted)))
    if unknown:
        raise SweepError(f"{where}: unknown key(s) {', '.join(unknown)}; accepted: {', '.join(accepted)}")


def _list(value: Any, where: str) -> list:
    if not isinstance(value, list) or not value:
        raise SweepError(f"{where}: expected a non-empty list, got {value!r}")
    return value


def _seeds(value: Any, where: str) -> list[int]:
    if isinstance(value, Mapping) and set(value) == {"range"}:
        bounds = value["range"]
        if not (isinstance(bounds, list) and len(bounds) == 2 and all(is_int(b) for b in bounds)):
            raise SweepError(f"{where}: range takes [first, stop] integers, got {bounds!r}")
        value = list(range(*bounds))
    seeds = _list(value, where)
    if not all(is_int(s) and s >= 0 for s in seeds):
        raise SweepError(f"{where}: seeds are non-negative integers, got {seeds!r}")
    return [int(s) for s in seeds]


def _values(value: Any, where: str) -> list:
    if isinstance(value, Mapping) and len(value) == 1 and next(iter(value)) in ("linspace", "geomspace"):
        (kind, arguments), = value.items()
        if not (isinstance(arguments, list) and len(arguments) == 3 and all(map(is_number, arguments[:2]))
                and is_int(arguments[2]) and arguments[2] >= 1):
            raise SweepError(f"{where}: {kind} takes [first, last, count], got {arguments!r}")
        try:
            return getattr(np, kind)(arguments[0], arguments[1], int(arguments[2])).tolist()
        except ValueError as error:  # geomspace through zero
            raise SweepError(f"{where}: {kind} {arguments}: {error}") from error
    return [_normal(v) for v in _list(value, where)]


def _normal(value: Any) -> Any:
    """Numbers as floats (4 and 4.0 are one case), lists element-wise; anything else as given (refused at run)."""
    if is_number(value):
        return float(value)
    if isinstance(value, (list, tuple)):
        return [_normal(v) for v in value]
    return value


def is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


# --- running one case ---------------------------------------------------------------------------------------------
def run_case(case: Mapping[str, Any]) -> dict:
    """Run one case in this process (a `ClosedLoop` of fpr_sim) and return its row; never raises for the case's
    sake: a refused parameter or mission, a divergence or an unexpected error is the row's status and reason."""
    start = time.perf_counter()
    compiled_before = compiled_kernel_count()
    outcome, setup_s = _outcome(case, start)
    outcome.update(setup_s=setup_s, wall_s=time.perf_counter() - start,
                   kernels_compiled=compiled_kernel_count() - compiled_before, **worker_info())
    return outcome


def _outcome(case: Mapping[str, Any], start: float) -> tuple[dict, float]:
    """(row, seconds spent building the loop): refused while building, diverged or crashed while running."""
    from fpr_sim.loop.closed_loop import ClosedLoop
    from fpr_sim.plant.plant import PlantError

    try:
        params = RobotParameters.from_flat({**case["params"], **case["controller"]})
        loop = ClosedLoop(params, Mission.from_dict(case["mission_spec"]), seed=case["seed"], noise=case["noise"],
                          drag=case["drag"], plant_overrides=case["plant"] or None)
    except (ParameterError, MissionError) as error:
        return failure(case, "refused", str(error)), math.nan
    except Exception as error:  # noqa: BLE001 - whatever goes wrong in one case is that case's row
        return failure(case, "crashed", f"{type(error).__name__}: {error}"), math.nan
    setup_s = time.perf_counter() - start
    try:
        record, real_time_factor = loop.run(case["duration"])
    except (PlantError, ValueError) as error:
        return failure(case, "diverged", f"at t = {loop.time:.3f} s: {type(error).__name__}: {error}"), setup_s
    except Exception as error:  # noqa: BLE001
        return failure(case, "crashed", f"{type(error).__name__}: {error}"), setup_s
    return result_row(case, record, real_time_factor, params), setup_s


def case_columns(case: Mapping[str, Any]) -> dict:
    """The columns that name a case: hash, position, mission, seed, flags, labels and each swept value (a vector
    value as one column per component, `key[i]`)."""
    row = {"case_hash": case["hash"], "case_index": case["index"], "mission": case["mission"], "seed": case["seed"],
           "duration": case["duration"], "noise": case["noise"], "drag": case["drag"],
           "controller_label": case["controller_label"], "plant_label": case["plant_label"]}
    for kind in ("controller", "plant"):
        for key, value in case[kind].items():
            if isinstance(value, list):
                row.update({f"{kind}.{key}[{i}]": v for i, v in enumerate(value)})
            else:
                row[f"{kind}.{key}"] = value
    return row


def failure(case: Mapping[str, Any], status: str, reason: str) -> dict:
    """The row of a case that did not run to the end (status one of STATUSES but `finished`)."""
    return {**case_columns(case), "status": status, "reason": reason, "objective": math.inf}


def result_row(case: Mapping[str, Any], record, real_time_factor: float, params: RobotParameters) -> dict:
    """The row of a case that ran to the end: errors (report.summarise), objective, peak thrust, the share of steps
    at which the passive controller saturated some drone's thrust demand, torque RMS (chattering), divergence."""
    summary = report.summarise(record, case["seed"], real_time_factor)
    peak_thrust = float(np.max(record.thrust)) if len(record.thrust) else 0.0
    saturated_share = float(np.mean(np.any(record.saturated, axis=1))) if len(record.time) else 0.0
    reason = divergence(record, params)
    means, peaks = summary["mean_abs_error"], summary["max_abs_error"]
    names = report.COORDINATE_NAMES
    return {**case_columns(case), "status": "diverged" if reason else "finished", "reason": reason or "",
            "objective": math.inf if reason else objective(means, saturated_share > 0.0),
            "worst_passive_mean": max(means[n] for n in names[:9]),
            "worst_attitude_mean": max(means[n] for n in names[9:]),
            "peak_thrust": peak_thrust, "saturated": saturated_share > 0.0, "saturated_share": saturated_share,
            "torque_rms": float(np.sqrt(np.mean(record.torque ** 2))) if len(record.time) else 0.0,
            **{f"mean.{n}": means[n] for n in names}, **{f"max.{n}": peaks[n] for n in names},
            "simulated_s": summary["duration_s"], "rtf": summary["real_time_factor"]}


def divergence(record, params: RobotParameters) -> str | None:
    """Why a finished run counts as diverged, else None: 'at t = ... s: what' of the first step with a non-finite
    coordinate, a leg beyond the joint limit or a passive coordinate more than LOST_TRACK off its reference."""
    coordinates = record.coordinates
    legs = np.abs(coordinates[:, 6:9])
    with np.errstate(invalid="ignore"):   # a NaN compares False here: `non_finite` names those steps
        off_track = np.abs(record.errors()[:, :9])
        non_finite = ~np.all(np.isfinite(coordinates), axis=1)
        beyond = np.any(legs > params.joint_limit, axis=1)
        lost = np.any(off_track > LOST_TRACK, axis=1)
    bad = non_finite | beyond | lost
    if not bad.any():
        return None
    step = int(np.argmax(bad))
    if non_finite[step]:
        what = "non-finite state"
    elif beyond[step]:
        what = (f"leg {np.argmax(legs[step]) + 1} at |q| = {legs[step].max():.4f} rad beyond the joint limit "
                f"{params.joint_limit:.4f}")
    else:
        what = (f"{report.COORDINATE_NAMES[np.argmax(off_track[step])]} {off_track[step].max():.3f} m or rad off its "
                f"reference (the mission is lost beyond {LOST_TRACK:g})")
    return f"at t = {record.time[step]:.3f} s: {what}"


def compiled_kernel_count(packages: tuple[str, ...] = ("fpr_control", "fpr_sim")) -> int:
    """How many kernel signatures this process has compiled instead of loading them from numba's disk cache,
    over the loaded modules of `packages` (numba's dispatcher statistics: a cache miss is a compilation)."""
    from numba.core.dispatcher import Dispatcher

    dispatchers: dict[int, Dispatcher] = {}
    for name, module in list(sys.modules.items()):
        if module is not None and name.split(".")[0] in packages:
            dispatchers.update((id(v), v) for v in list(vars(module).values()) if isinstance(v, Dispatcher))
    return sum(int(sum(d.stats.cache_misses.values())) for d in dispatchers.values())


def code_version() -> str:
    """The digest of the fpr sources this process runs, as the kernel cache folder is named
    (fpr_control.common.compiled)."""
    import numba

    from fpr_control.common import compiled# noqa: F401 - sets numba.config.CACHE_DIR to the digest's folder

    return os.path.basename(numba.config.CACHE_DIR).removeprefix("numba-")


def worker_info() -> dict:
    """Which process ran a case and how much memory it has held at most (MB)."""
    return {"code_version": code_version(), "worker": f"{socket.gethostname()}:{os.getpid()}",
            "worker_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}

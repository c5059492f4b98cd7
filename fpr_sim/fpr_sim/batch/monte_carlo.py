"""Monte-Carlo plants: a tolerance file read and checked, plants drawn from it by seed, the certificate's statistics.

A tolerance file is YAML with a top-level `tolerance:` mapping of dotted plant-side keys
(fpr_control.common.parameters.PLANT_OVERRIDE_KEYS; anything else is refused, an unknown key named with the
closest known one) to a distribution:

    drone.mass: {relative: 0.1}            uniform in the base value x (1 -/+ 0.1), per component for a vector
    geometry.leg_length: {plus_minus: 0.005}   uniform in the base value -/+ 0.005, per component for a vector
    actuator.time_constant: {uniform: [0.02, 0.04]}   uniform in [low, high] (each component for a vector), or
                                           for a vector one [low, high] per component: [[l, h], [l, h], [l, h]]
    sensing.rate_hz: {choice: [120.0, 240.0]}   one of the values, equally likely
    drone.joint_offset: {norm: [0.0, 0.01]}    vectors only: the base value plus a vector in a uniformly random
                                           direction whose norm is uniform in [low, high] (a number: that norm);
                                           `axes: [0, 1]` keeps the direction in those components (e.g. horizontal)
    drone.joint_offset_per_drone: {norm: [0.0, 0.01], block: 3}   the same per block of 3 consecutive components
                                           (one vector per drone), each its own direction and norm; axes index a block
    wind.turbulence_intensity: [0.39, 0.39, 0.2]   a bare value: fixed in every draw

The base values are those of the parameter file the controllers run. Run i of a study with seed S draws from
SeedSequence(S, spawn_key=(i,)) (what SeedSequence(S).spawn(n)[i] is for every n > i), so its plant and its
measurement-noise seed depend on (S, i) only: a subset of a study, a longer one or a resumed one draws the
same plants. Keys are drawn in the schema's order whatever the file's.
"""
from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from fpr_control.common.parameters import PARAMETER_SCHEMA, PLANT_OVERRIDE_KEYS, ParameterError, check_plant_overrides

from fpr_sim.loop import report

DISTRIBUTIONS = ("uniform", "relative", "plus_minus", "choice", "norm")
PERCENTILES = (50, 95, 99)
CONFIDENCE = 0.95   # of the success rate's lower bound


class ToleranceError(ValueError):
    """A tolerance file is malformed: a key that is not plant-side, an unknown distribution, a bad range."""


def parse_tolerance(section: Mapping[str, Any], where: str) -> dict[str, dict[str, Any]]:
    """The checked distributions of a `tolerance:` section, {key: {'kind': ..., 'argument': ..., 'axes': ...}},
    in the schema's order; ToleranceError (one line) naming the first fault."""
    try:
        check_plant_overrides(dict.fromkeys(section), f"{where}: tolerance")
    except ParameterError as error:
        raise ToleranceError(str(error)) from None
    return {key: _distribution(section[key], PARAMETER_SCHEMA[key].length, f"{where}: {key}")
            for key in PLANT_OVERRIDE_KEYS if key in section}


def _distribution(value: Any, length: int | None, where: str) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        return {"kind": "fixed", "argument": _checked_value(value, length, where), "axes": None, "block": None}
    kinds = [name for name in value if name in DISTRIBUTIONS]
    extra = sorted(set(value) - set(DISTRIBUTIONS) - ({"axes", "block"} if kinds == ["norm"] else set()))
    if len(kinds) != 1 or extra:
        raise ToleranceError(f"{where}: expected one of {', '.join(DISTRIBUTIONS)} (and `axes`, `block` with norm), "
                             f"got {dict(value)!r}")
    kind = kinds[0]
    argument = value[kind]
    if kind == "choice":
        if not isinstance(argument, list) or not argument:
            raise ToleranceError(f"{where}: choice takes a non-empty list of values, got {argument!r}")
        argument = [_checked_value(v, length, where) for v in argument]
    elif kind in ("relative", "plus_minus"):
        if not (_is_number(argument) and 0.0 <= argument and (kind == "plus_minus" or argument < 1.0)):
            raise ToleranceError(f"{where}: {kind} takes a number >= 0{' and < 1' * (kind == 'relative')}, "
                                 f"got {argument!r}")
        argument = float(argument)
    elif kind == "uniform":
        argument = _uniform_ranges(argument, length, where)
    else:
        return _norm(value, length, where)
    return {"kind": kind, "argument": argument, "axes": None, "block": None}


def _uniform_ranges(argument: Any, length: int | None, where: str) -> list[list[float]]:
    """[[low, high]] per component (one for a scalar), each low <= high."""
    if length and isinstance(argument, list) and argument and all(isinstance(r, list) for r in argument):
        if len(argument) != length:
            raise ToleranceError(f"{where}: uniform takes {length} ranges, one per component, got {argument!r}")
        ranges = argument
    else:
        ranges = [argument] * (length or 1)
    for bounds in ranges:
        if not (isinstance(bounds, list) and len(bounds) == 2 and all(map(_is_number, bounds))
                and bounds[0] <= bounds[1]):
            raise ToleranceError(f"{where}: uniform takes [low, high] with low <= high, got {bounds!r}")
    return [[float(low), float(high)] for low, high in ranges]


def _norm(value: Mapping[str, Any], length: int | None, where: str) -> dict[str, Any]:
    if not length:
        raise ToleranceError(f"{where}: norm is for vectors; a scalar takes plus_minus or uniform")
    bounds = value["norm"] if isinstance(value["norm"], list) else [value["norm"], value["norm"]]
    if not (len(bounds) == 2 and all(map(_is_number, bounds)) and 0.0 <= bounds[0] <= bounds[1]):
        raise ToleranceError(f"{where}: norm takes a number >= 0 or [low, high], 0 <= low <= high, "
                             f"got {value['norm']!r}")
    block = value.get("block", length)
    if not (isinstance(block, int) and not isinstance(block, bool) and 0 < block and length % block == 0):
        raise ToleranceError(f"{where}: block takes a whole divisor of the key's {length} components, got {block!r}")
    axes = value.get("axes", list(range(block)))
    if not (isinstance(axes, list) and axes and len(set(axes)) == len(axes)
            and all(isinstance(a, int) and not isinstance(a, bool) and 0 <= a < block for a in axes)):
        raise ToleranceError(f"{where}: axes takes distinct component indices in [0, {block}), got {axes!r}")
    return {"kind": "norm", "argument": [float(b) for b in bounds], "axes": sorted(axes), "block": block}


def _checked_value(value: Any, length: int | None, where: str) -> Any:
    """A fixed value or a choice: a number, or a list of `length` numbers for a vector key; as floats."""
    if length:
        if isinstance(value, list) and len(value) == length and all(map(_is_number, value)):
            return [float(v) for v in value]
        raise ToleranceError(f"{where}: expected {length} numbers, got {value!r}")
    if _is_number(value):
        return float(value)
    raise ToleranceError(f"{where}: expected a number, got {value!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def run_streams(seed: int, index: int) -> tuple[np.random.Generator, int]:
    """Run `index`'s plant generator and measurement-noise seed: two children of SeedSequence(seed, spawn_key=
    (index,)), that run's child of SeedSequence(seed).spawn(n) for any n."""
    plant, noise = np.random.SeedSequence(seed, spawn_key=(index,)).spawn(2)
    return np.random.default_rng(plant), int(noise.generate_state(1)[0])


def draw_plant(tolerance: Mapping[str, Mapping[str, Any]], base: Mapping[str, Any], seed: int,
               index: int) -> tuple[dict[str, Any], int]:
    """Run `index`'s plant override (plain floats and lists, as a plant override file holds them) and its
    measurement-noise seed; `base` is the flat parameter set the controllers run (the centre of relative,
    plus_minus and norm)."""
    rng, noise_seed = run_streams(seed, index)
    return {key: _draw(rng, distribution, base[key]) for key, distribution in tolerance.items()}, noise_seed


def _draw(rng: np.random.Generator, distribution: Mapping[str, Any], centre: Any) -> Any:
    kind, argument = distribution["kind"], distribution["argument"]
    vector = isinstance(centre, (list, tuple))
    centre = np.atleast_1d(np.asarray(centre, dtype=float))
    if kind == "fixed":
        return argument
    if kind == "choice":
        return argument[int(rng.integers(len(argument)))]
    if kind == "relative":
        value = centre * rng.uniform(1.0 - argument, 1.0 + argument, centre.size)
    elif kind == "plus_minus":
        value = centre + rng.uniform(-argument, argument, centre.size)
    elif kind == "uniform":
        value = np.array([rng.uniform(low, high) for low, high in argument])
    else:
        block = distribution["block"]
        offset = np.zeros((centre.size // block, block))
        for row in offset:   # one direction and norm per block, drawn in that order
            direction = rng.standard_normal(len(distribution["axes"]))
            row[distribution["axes"]] = direction / np.linalg.norm(direction) * rng.uniform(*argument)
        value = centre + offset.ravel()
    return value.tolist() if vector else float(value[0])


# --- the certificate's statistics on the sweep's rows -------------------------------------------------------------
def worst_ratios(row: Mapping[str, Any]) -> tuple[float, float]:
    """(worst passive, worst drone angle) mean |error| over the paper's bound; inf for a run that did not finish."""
    if row["status"] != "finished":
        return math.inf, math.inf
    return row["worst_passive_mean"] / report.PASSIVE_BOUND, row["worst_attitude_mean"] / report.ATTITUDE_BOUND


def succeeded(row: Mapping[str, Any]) -> bool:
    """The mission completed within the paper's bounds: the run finished (no divergence) and every mean |error|
    is within its bound by the rule of report.within_paper_bounds."""
    means = {name: row[f"mean.{name}"] for name in report.COORDINATE_NAMES} if row["status"] == "finished" else None
    return means is not None and report.within_paper_bounds({"mean_abs_error": means})


def statistics(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Success rate and P50/P95/P99 of the worst ratios (passive, drone angles, the larger of both) of one
    configuration's runs; a run that did not finish counts as an infinite ratio (the percentiles are samples,
    numpy's inverted_cdf, so an infinite one reads inf rather than an interpolation)."""
    ratios = np.array([worst_ratios(row) for row in rows], dtype=float).reshape(-1, 2)
    columns = {"passive": ratios[:, 0], "drone_angles": ratios[:, 1], "worst": ratios.max(axis=1)}
    successes = sum(map(succeeded, rows))
    return {"runs": len(rows), "successes": successes, "success_rate": successes / len(rows) if rows else math.nan,
            "success_lower_bound": success_lower_bound(successes, len(rows)),
            "success_upper_bound": 1.0 - success_lower_bound(len(rows) - successes, len(rows)) if rows else math.nan,
            "not_finished": sum(row["status"] != "finished" for row in rows),
            "saturated": sum(bool(row.get("saturated")) for row in rows),
            "percentiles": {name: {f"P{p}": float(np.percentile(values, p, method="inverted_cdf"))
                                   for p in PERCENTILES} for name, values in columns.items()} if rows else {}}


def success_lower_bound(successes: int, runs: int, confidence: float = CONFIDENCE) -> float:
    """The one-sided Clopper-Pearson lower bound of the success probability: the p at which `successes` or more
    successes of `runs` have probability 1 - confidence (the true rate is above it with that confidence); 0 for
    no success, (1 - confidence)^(1 / runs) for all. The upper bound is 1 - this bound of the failures."""
    if successes <= 0 or runs <= 0:
        return 0.0
    alpha = 1.0 - confidence
    if successes >= runs:
        return alpha ** (1.0 / runs)

    def tail(p: float) -> float:   # P(X >= successes), X ~ Binomial(runs, p), by log terms (no overflow)
        terms = (math.exp(math.lgamma(runs + 1) - math.lgamma(k + 1) - math.lgamma(runs - k + 1)
                          + k * math.log(p) + (runs - k) * math.log1p(-p)) for k in range(successes))
        return 1.0 - sum(terms)

    low, high = 0.0, 1.0   # tail rises with p: bisection to below 1e-12
    for _ in range(45):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if tail(middle) < alpha else (low, middle)
    return 0.5 * (low + high)


def worst_rows(rows: Sequence[Mapping[str, Any]], count: int) -> list[Mapping[str, Any]]:
    """The `count` worst runs: those that did not finish first (the earliest divergence first), then by the larger
    of the two worst ratios; ties by run order."""
    def badness(row: Mapping[str, Any]) -> tuple[float, float]:
        if row["status"] != "finished":
            return math.inf, -_failure_time(row["reason"])
        return max(worst_ratios(row)), 0.0

    return sorted(rows, key=badness, reverse=True)[:count]


def _failure_time(reason: str) -> float:
    """The t of a divergence's 'at t = ... s:' (0 for a run refused or crashed before it started)."""
    head = reason.removeprefix("at t = ").split(" s:", 1)[0]
    try:
        return float(head) if reason.startswith("at t = ") else 0.0
    except ValueError:
        return 0.0

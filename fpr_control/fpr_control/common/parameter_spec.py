"""The one way the suite describes, ranges and checks a key of a parameter file (shared, MAVLink bridge, PX4 SITL).

A schema is a dict of dotted key -> `ParameterSpec`, in the order of its YAML file: the shared file's
(`fpr_control.common.parameters.PARAMETER_SCHEMA`), the bridge's (`fpr_bringup.mavlink.parameters`) and the
PX4 SITL file's (`fpr_sim.px4.hil_config.PX4_SITL_SCHEMA`). `ParameterSpec.check` turns one value into its
kind or raises a ParameterError naming the key and what it accepts; `check_parameters` checks every
key of a schema after refusing the keys the schema does not know, each named with the closest known
one, so that a typo never leaves a default in force without a word. ROS-free: the nodes, the in-process
tools and docs/parameters.md (scripts/gen_parameters_doc.py) read the same specs.
"""
from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

KINDS = ("number", "numbers", "integer", "boolean", "string", "name", "choice")
# name: a non-empty string; numbers: a list of at most `length` numbers (any count, e.g. one per drone)


class ParameterError(ValueError):
    """A parameter is missing, unknown, of the wrong type or out of its accepted range."""


@dataclass(frozen=True)
class ParameterSpec:
    """One key of a parameter file: the field it sets, what it means, its kind, its accepted values, its default."""

    attribute: str  # the field of the configuration object the key sets
    description: str
    length: int = 0  # kind "number": 0 for a scalar, n for a list of n numbers
    low: float = -math.inf
    high: float = math.inf
    low_inclusive: bool = True
    tunable: bool = False  # may change while the controllers run (a gain or filter, not the model)
    default: Any = None  # None: none (check_parameters then requires the key)
    kind: str = "number"
    choices: tuple[str, ...] = ()  # kind "choice": the accepted words

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"kind {self.kind!r} of '{self.attribute}': expected one of {', '.join(KINDS)}")
        if self.length and self.kind not in ("number", "numbers"):
            raise ValueError(f"'{self.attribute}': only a number may be a list (length {self.length})")

    def accepted(self) -> str:
        """What the key accepts, in the words of the refusals."""
        if self.kind == "boolean":
            return "true or false"
        if self.kind == "choice":
            return "one of " + ", ".join(self.choices)
        if self.kind == "string":
            return "a string"
        if self.kind == "name":
            return "a non-empty string"
        left = "[" if self.low_inclusive else "("
        if self.kind == "integer":
            return f"an integer in {left}{self.low:.0f}, {self.high:.0f}]"
        if self.kind == "numbers":
            kind = f"a list of at most {self.length} numbers, each"
        else:
            kind = "a number" if self.length == 0 else f"a list of {self.length} numbers, each"
        return f"{kind} in {left}{self.low}, {self.high}]"

    def check(self, name: str, value: Any) -> Any:
        """`value` as its kind (float, tuple of `length` floats, int, bool, str), else ParameterError naming `name`.

        None is a missing value: the caller passes the default itself when the key has one."""
        if value is None:
            raise ParameterError(f"parameter '{name}' is missing; expected {self.accepted()} ({self.description})")
        if self.kind == "boolean":
            if not isinstance(value, bool):
                raise self._refusal(name, value, "has the wrong type")
            return value
        if self.kind in ("string", "name", "choice"):
            if not isinstance(value, str):
                raise self._refusal(name, value, "has the wrong type")
            if (self.kind == "name" and not value) or (self.kind == "choice" and value not in self.choices):
                raise self._refusal(name, value, "is not accepted")
            return value
        if self.kind == "numbers":
            if not isinstance(value, (list, tuple, np.ndarray)) or len(value) > self.length:
                raise self._refusal(name, value, "has the wrong type")
            if not all(_is_number(number) for number in value):
                raise self._refusal(name, value, "has the wrong type")
            if not all(self._within_range(float(number)) for number in value):
                raise self._refusal(name, value, "is out of range")
            return tuple(float(number) for number in value)
        if self.length and (not isinstance(value, (list, tuple, np.ndarray)) or len(value) != self.length):
            raise self._refusal(name, value, "has the wrong type")
        numbers = tuple(value) if self.length else (value,)
        if not all(_is_number(number) for number in numbers) or (
                self.kind == "integer" and not float(value).is_integer()):
            raise self._refusal(name, value, "has the wrong type")
        if not all(self._within_range(float(number)) for number in numbers):
            raise self._refusal(name, value, "is out of range")
        if self.kind == "integer":
            return int(value)
        return tuple(float(number) for number in numbers) if self.length else float(value)

    def _refusal(self, name: str, value: Any, reason: str) -> ParameterError:
        # Built only on a refusal: a valid file is checked without formatting any message.
        return ParameterError(f"parameter '{name}' = {value!r} {reason}; expected {self.accepted()}")

    def _within_range(self, number: float) -> bool:
        above_low = number > self.low or (number == self.low and self.low_inclusive)
        return math.isfinite(number) and above_low and number <= self.high


def number_spec(attribute: str, description: str, low: float, high: float, default: float | None = None,
                low_inclusive: bool = True) -> ParameterSpec:
    """A scalar number in [low, high] (or (low, high])."""
    return ParameterSpec(attribute, description, low=low, high=high, low_inclusive=low_inclusive, default=default)


def integer_spec(attribute: str, description: str, low: int, high: int, default: int | None = None) -> ParameterSpec:
    """An integer in [low, high]."""
    return ParameterSpec(attribute, description, low=low, high=high, default=default, kind="integer")


def check_parameters(values: Mapping[str, Any], schema: Mapping[str, ParameterSpec], where: str) -> dict[str, Any]:
    """Every key of `schema` checked (an absent key takes its default; without one it is missing), in the
    schema's order, after refusing every key of `values` that `schema` does not know."""
    refuse_unknown_keys(values, schema, where)
    return {name: spec.check(name, values.get(name, spec.default)) for name, spec in schema.items()}


def refuse_unknown_keys(names: Iterable[str], known: Iterable[str], where: str) -> None:
    """ParameterError naming every name not in `known`, each with the closest known one (a typo must never pass)."""
    known = list(known)
    unknown = sorted(set(names) - set(known))
    if unknown:
        raise ParameterError(f"unknown parameter{'s' if len(unknown) > 1 else ''} in the {where}: "
                             + ", ".join(f"'{name}'{closest_hint(name, known)}" for name in unknown))


def closest_hint(name: str, known: Iterable[str]) -> str:
    """' (did you mean 'x'?)' for the closest known name, '' if none is close."""
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def read_yaml_file(path: str | Path, what: str) -> Any:
    """The YAML document of the file at `path`, or a ParameterError 'cannot read <what> <path>: <why>'."""
    try:
        return yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as error:
        raise ParameterError(f"cannot read {what} {path}: {error}") from error


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """A YAML tree as dotted names ({'drone': {'mass': 1.5}} -> {'drone.mass': 1.5}), as ROS names parameters."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)

"""Missions: chained rest-to-rest 9th-degree polynomial motions of the nine passive coordinates, and their check.

Each segment moves q_p from one waypoint to the next as q(t) = a + (b - a) s(t / T) with
s(u) = 126 u^5 - 420 u^6 + 540 u^7 - 315 u^8 + 70 u^9, the unique 9th-degree polynomial with
s(0) = 0, s(1) = 1 and zero velocity, acceleration, jerk and snap at both ends (section V).

What can be flown is bounded before any work: at least one segment (in a file or a goal), each at
least one control step long, at most MAX_SEGMENTS of them and MAX_MISSION_DURATION_S in all. The
bound keeps what a mission costs finite: its check samples it in chunks of CHECK_CHUNK_SAMPLES,
and the passive controller's feedforward table grows with the duration (about 0.15 MB and 40 ms
of CPU per mission second here, so 10 minutes cost about 90 MB and 25 s to tabulate).
"""
from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

from fpr_control.common.compiled import kernel
from fpr_control.maths.kinematics import singularity_measure
from fpr_control.common.cli_types import MAX_MISSION_DURATION_S
from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.reduced_model import PASSIVE_COORDINATE_NAMES

# s(u) coefficients of u^5..u^9, and those of its first four derivatives (each row: powers 5-k .. 9-k).
_BLEND = np.array([126.0, -420.0, 540.0, -315.0, 70.0])
_POWERS = np.arange(5, 10)  # numba freezes these module arrays into the kernels

MAX_SEGMENTS = 10_000
CHECK_CHUNK_SAMPLES = 20_000


class MissionError(ValueError):
    """A mission that cannot be flown: malformed, out of the joint limits or through a singularity."""


@kernel
def blend_into(u: float, order: int, out) -> None:
    """s(u) and its derivatives d^k s / du^k for k = 0..order at one u, clipped to [0, 1], into out (order + 1,)."""
    u = min(max(u, 0.0), 1.0)
    for k in range(order + 1):
        value = 0.0
        for j in range(len(_BLEND)):
            power = _POWERS[j]
            if power >= k:
                factor = _BLEND[j]
                for m in range(k):  # d^k/du^k u^p = p (p - 1) ... (p - k + 1) u^(p - k)
                    factor *= power - m
                value += factor * u ** (power - k)
        out[k] = value


@kernel
def reference_into(t: float, mission, order: int, out) -> None:
    """q_p^d and its time derivatives up to `order` at time t into out (order + 1, 6 + N); held after the end.

    mission: its `MissionTables`. A mission without segments holds its start."""
    start, ends, durations, origins, deltas = mission
    if len(durations) == 0:
        out[:] = 0.0
        out[0] = start
        return
    index = min(max(np.searchsorted(ends, t, side="right") - 1, 0), len(durations) - 1)
    duration = durations[index]
    shape = np.empty(order + 1)
    blend_into((t - ends[index]) / duration, order, shape)
    scale = 1.0
    for k in range(order + 1):  # d^k/dt^k = T^-k d^k/du^k
        for j in range(out.shape[1]):
            out[k, j] = (shape[k] * scale) * deltas[index, j]
        scale /= duration
    for j in range(out.shape[1]):
        out[0, j] += origins[index, j]


@kernel
def _references(times, mission, order, out):
    sample = np.empty((order + 1, out.shape[2]))
    for n in range(len(times)):
        reference_into(times[n], mission, order, sample)
        out[:, n, :] = sample


@kernel
def _blends(u, order, out):
    sample = np.empty(order + 1)
    for n in range(len(u)):
        blend_into(u[n], order, sample)
        out[:, n] = sample


def blend(u: np.ndarray, order: int) -> np.ndarray:
    """s(u) and its derivatives d^k s / du^k for k = 0..order, u clipped to [0, 1]; shape (order + 1, *u.shape)."""
    u = np.asarray(u, dtype=float)
    out = np.empty((order + 1, u.size))
    _blends(np.ascontiguousarray(u.ravel()), int(order), out)
    return out.reshape((order + 1,) + u.shape)


# A mission as compiled kernels read it: start (9,), segment end times (N + 1,) from 0, durations (N,), each
# segment's origin (N, 9) and waypoint minus origin (N, 9).
MissionTables = namedtuple("MissionTables", "start ends durations origins deltas")


@dataclass(frozen=True)
class Mission:
    """A start configuration and a chain of (waypoint, duration) segments; holds the last waypoint afterwards."""

    start: np.ndarray  # (6 + N,): N leg angles, 3 in a mission file (the paper's)
    waypoints: np.ndarray  # (segments, 6 + N)
    durations: np.ndarray  # (N,)
    # derived in __post_init__: the segments' end times (N + 1,), origins, waypoint deltas and the kernels' tables
    _ends: np.ndarray = field(init=False, repr=False, compare=False)
    _origins: np.ndarray = field(init=False, repr=False, compare=False)
    _deltas: np.ndarray = field(init=False, repr=False, compare=False)
    tables: MissionTables = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        start = np.asarray(self.start, dtype=float)
        if start.ndim != 1 or not 9 <= start.size <= 14:
            raise MissionError(f"mission start must have 6 + N coordinates (N from 3 to 8), got shape {start.shape}")
        size = start.size
        waypoints = np.asarray(self.waypoints, dtype=float).reshape(-1, size) if np.size(self.waypoints) else \
            np.zeros((0, size))
        durations = np.asarray(self.durations, dtype=float).ravel()
        if len(waypoints) != len(durations):
            raise MissionError(f"mission has {len(waypoints)} waypoints but {len(durations)} durations")
        if not (np.all(np.isfinite(start)) and np.all(np.isfinite(waypoints)) and np.all(np.isfinite(durations))):
            raise MissionError("mission contains NaN or infinite values")
        bad = np.nonzero(durations <= 0.0)[0]
        if len(bad):
            raise MissionError(f"segment {bad[0] + 1}: duration {durations[bad[0]]} s must be positive")
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "waypoints", waypoints)
        object.__setattr__(self, "durations", durations)
        object.__setattr__(self, "_ends", np.concatenate([[0.0], np.cumsum(durations)]))
        origins = np.vstack([start, waypoints[:-1]]) if len(waypoints) else start[None, :]
        object.__setattr__(self, "_origins", origins)
        deltas = np.ascontiguousarray(waypoints - origins[:len(waypoints)]).reshape(-1, size)
        object.__setattr__(self, "_deltas", deltas)
        object.__setattr__(self, "tables", MissionTables(start, self._ends, durations, origins, self._deltas))

    @property
    def duration(self) -> float:
        return float(self._ends[-1])

    def segment_index(self, t: np.ndarray) -> np.ndarray:
        """0-based segment active at time t (the last one after the end; -1 only for an empty mission)."""
        return np.clip(np.searchsorted(self._ends, t, side="right") - 1, 0, len(self.durations) - 1)

    def evaluate(self, t: float | np.ndarray, order: int = 2) -> np.ndarray:
        """q_p^d and its time derivatives up to `order` at time(s) t: shape (order + 1, 6 + N) or (order + 1, len(t),
        6 + N)."""
        if not (isinstance(order, (int, np.integer)) and order >= 0):
            raise ValueError(f"order must be an integer >= 0, got {order!r}")
        size = self.start.size
        if np.ndim(t) == 0:
            return self.reference_into(float(t), np.empty((order + 1, size)))
        times = np.ascontiguousarray(np.asarray(t, dtype=float).ravel())
        out = np.empty((order + 1, len(times), size))
        _references(times, self.tables, int(order), out)
        return out

    def reference_into(self, t: float, out: np.ndarray) -> np.ndarray:
        """`evaluate` at one time into out (order + 1, 6 + N), the order given by out's shape: the per-step path."""
        size = self.start.size
        if not (isinstance(out, np.ndarray) and out.dtype == np.float64 and out.ndim == 2 and out.shape[0] >= 1
                and out.shape[1] == size):
            raise ValueError(f"out must be a float array of shape (order + 1, {size}), got "
                             f"{getattr(out, 'shape', out)!r}")
        reference_into(t, self.tables, out.shape[0] - 1, out)
        return out

    def for_drones(self, count: int) -> "Mission":
        """This mission flown by `count` legs: leg i follows leg ((i - 1) mod L) + 1 of its L legs (for the paper's
        three: legs 1, 2, 3, 1, 2, 3 at N = 6), the platform's motion unchanged; itself when L = count."""
        legs = self.start.size - 6
        if count == legs:
            return self
        columns = list(range(6)) + [6 + i % legs for i in range(count)]
        return Mission(self.start[columns], self.waypoints.reshape(-1, legs + 6)[:, columns], self.durations)

    @classmethod
    def from_dict(cls, document: Mapping[str, Any]) -> "Mission":
        """{'start': 9 numbers or {name: value}, 'segments': [{'to': 9 numbers or {name: value}, 'duration': s}]}.

        A waypoint given as a mapping changes only the named coordinates of the previous waypoint.
        """
        try:
            start = _coordinates(document["start"], np.zeros(9), "start")
            waypoints, durations, previous = [], [], start
            for number, segment in enumerate(document.get("segments") or [], start=1):
                previous = _coordinates(segment["to"], previous, f"segment {number}")
                waypoints.append(previous)
                durations.append(float(segment["duration"]))
        except (KeyError, TypeError, ValueError) as error:
            raise MissionError(f"malformed mission: {error!r}") from error
        mission = cls(start, np.array(waypoints).reshape(-1, 9), np.array(durations))
        _check_segment_count(len(durations))
        return mission

    @classmethod
    def from_yaml(cls, path: str | Path) -> "Mission":
        try:
            document = yaml.safe_load(Path(path).read_text())
        except (OSError, yaml.YAMLError) as error:
            raise MissionError(f"cannot read mission file {path}: {error}") from error
        if not isinstance(document, Mapping) or "mission" not in document:
            raise MissionError(f"{path}: expected a top-level 'mission:' mapping")
        return cls.from_dict(document["mission"])


def _coordinates(value: Any, previous: np.ndarray, where: str) -> np.ndarray:
    if isinstance(value, Mapping):
        out = previous.copy()
        for name, number in value.items():
            if name not in PASSIVE_COORDINATE_NAMES:
                raise MissionError(f"{where}: unknown coordinate '{name}' (expected one of "
                                   f"{', '.join(PASSIVE_COORDINATE_NAMES)})")
            out[PASSIVE_COORDINATE_NAMES.index(name)] = float(number)
        return out
    out = np.asarray(value, dtype=float)
    if out.shape != (9,):
        raise MissionError(f"{where}: expected 9 coordinates {PASSIVE_COORDINATE_NAMES}, got {value!r}")
    return out


def _check_segment_count(count: int) -> None:
    """A mission given by a user (file or goal) has 1..MAX_SEGMENTS segments; refused before any array is built."""
    if count == 0:
        raise MissionError("mission has no segments: give at least one waypoint and its duration")
    if count > MAX_SEGMENTS:
        raise MissionError(f"mission has {count} segments, more than the {MAX_SEGMENTS} accepted")


def check_mission(mission: Mission, params: RobotParameters, sample_rate_hz: float = 200.0) -> None:
    """Refuse a mission that is too long, has a segment shorter than one control step, leaves |q_i| <= joint_limit
    or comes closer than the threshold to a singularity.

    A mission without segments (a hold) passes. The whole path is sampled (segment ends included),
    CHECK_CHUNK_SAMPLES at a time; the error names the segment, time and value.
    """
    if mission.start.shape[-1] != 6 + params.drone_count:
        raise MissionError(f"the mission prescribes {mission.start.shape[-1] - 6} leg angles but "
                           f"geometry.drone_count = {params.drone_count}; missions carry one leg angle per drone "
                           "(Mission.for_drones adapts a three-leg mission)")
    if len(mission.durations):  # a hold (no segment) passes
        _check_segment_count(len(mission.durations))
    if mission.duration > MAX_MISSION_DURATION_S:
        raise MissionError(f"mission lasts {mission.duration:g} s, longer than the {MAX_MISSION_DURATION_S:g} s "
                           "accepted")
    short = np.nonzero(mission.durations < params.dt * (1.0 - 1e-9))[0]
    if len(short):
        raise MissionError(f"segment {short[0] + 1}: duration {mission.durations[short[0]]:g} s is shorter than one "
                           f"control step ({params.dt:g} s)")
    count = max(int(np.ceil(mission.duration * sample_rate_hz)), 1) + 1
    times = np.union1d(np.linspace(0.0, mission.duration, count), mission._ends)
    for first in range(0, len(times), CHECK_CHUNK_SAMPLES):
        _check_samples(mission, params, times[first:first + CHECK_CHUNK_SAMPLES])


def _check_samples(mission: Mission, params: RobotParameters, times: np.ndarray) -> None:
    legs = mission.evaluate(times, order=0)[0][:, 6:6 + params.drone_count]
    segments = mission.segment_index(times) + 1

    over = np.abs(legs) > params.joint_limit + 1e-12
    if np.any(over):
        k, leg = np.argwhere(over)[0]
        raise MissionError(f"segment {segments[k]} at t = {times[k]:.3f} s: |q{leg + 1}| = {abs(legs[k, leg]):.4f} "
                           f"rad exceeds the joint limit {params.joint_limit:.4f} rad")
    margin = singularity_measure(legs, params)
    low = np.nonzero(margin < params.singularity_threshold)[0]
    if len(low):
        k = low[0]
        measure = "|det A|" if params.drone_count == 3 else "the smallest singular value of K"
        raise MissionError(f"segment {segments[k]} at t = {times[k]:.3f} s: {measure} = {margin[k]:.3e} is below the "
                           f"singularity threshold {params.singularity_threshold:.3e} (leg angles "
                           f"{np.round(legs[k], 4).tolist()} rad)")


def concatenate_segments(start: Sequence[float], waypoints: Sequence[float], durations: Sequence[float]) -> Mission:
    """A mission from flat arrays as the RunMission action carries them (waypoints flattened N x 9)."""
    flat = np.asarray(waypoints, dtype=float)
    if flat.size % 9:
        raise MissionError(f"waypoints must hold a multiple of 9 numbers, got {flat.size}")
    mission = Mission(np.asarray(start, dtype=float), flat.reshape(-1, 9), np.asarray(durations, dtype=float))
    _check_segment_count(len(mission.durations))
    return mission

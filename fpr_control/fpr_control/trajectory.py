"""Missions: chained rest-to-rest 9th-degree polynomial motions of the nine passive coordinates, and their check.

Each segment moves q_p from one waypoint to the next as q(t) = a + (b - a) s(t / T) with
s(u) = 126 u^5 - 420 u^6 + 540 u^7 - 315 u^8 + 70 u^9, the unique 9th-degree polynomial with
s(0) = 0, s(1) = 1 and zero velocity, acceleration, jerk and snap at both ends (section V).
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

from .kinematics import singularity_measure
from .parameters import RobotParameters
from .reduced_model import PASSIVE_COORDINATE_NAMES

# s(u) coefficients of u^5..u^9, and those of its first four derivatives (each row: powers 5-k .. 9-k).
_BLEND = np.array([126.0, -420.0, 540.0, -315.0, 70.0])
_POWERS = np.arange(5, 10)


class MissionError(ValueError):
    """A mission that cannot be flown: malformed, out of the joint limits or through a singularity."""


def blend(u: np.ndarray, order: int) -> np.ndarray:
    """s(u) and its derivatives d^k s / du^k for k = 0..order, u clipped to [0, 1]; shape (order + 1, *u.shape)."""
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    out = np.empty((order + 1,) + u.shape)
    coefficients, powers = _BLEND.copy(), _POWERS.copy()
    for k in range(order + 1):
        out[k] = np.sum(coefficients[:, None] * u.ravel()[None, :] ** np.maximum(powers, 0)[:, None],
                        axis=0).reshape(u.shape)
        coefficients, powers = coefficients * powers, powers - 1
    return out


@dataclass(frozen=True)
class Mission:
    """A start configuration and a chain of (waypoint, duration) segments; holds the last waypoint afterwards."""

    start: np.ndarray  # (9,)
    waypoints: np.ndarray  # (N, 9)
    durations: np.ndarray  # (N,)

    def __post_init__(self) -> None:
        start = np.asarray(self.start, dtype=float)
        waypoints = np.asarray(self.waypoints, dtype=float).reshape(-1, 9) if np.size(self.waypoints) else \
            np.zeros((0, 9))
        durations = np.asarray(self.durations, dtype=float).ravel()
        if start.shape != (9,):
            raise MissionError(f"mission start must have 9 coordinates, got shape {start.shape}")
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
        object.__setattr__(self, "_end_list", self._ends.tolist())
        object.__setattr__(self, "_duration_list", durations.tolist())
        object.__setattr__(self, "_origins", np.vstack([start, waypoints[:-1]]) if len(waypoints) else
                           start[None, :])

    @property
    def duration(self) -> float:
        return float(self._ends[-1])

    def segment_index(self, t: np.ndarray) -> np.ndarray:
        """0-based segment active at time t (the last one after the end; -1 only for an empty mission)."""
        return np.clip(np.searchsorted(self._ends, t, side="right") - 1, 0, len(self.durations) - 1)

    def evaluate(self, t: float | np.ndarray, order: int = 2) -> np.ndarray:
        """q_p^d and its time derivatives up to `order` at time(s) t: shape (order + 1, 9) or (order + 1, len(t), 9)."""
        if np.ndim(t) == 0 and len(self.durations):
            return self._evaluate_at(float(t), order)
        t = np.asarray(t, dtype=float)
        scalar = t.ndim == 0
        times = np.atleast_1d(t)
        if not len(self.durations):
            out = np.zeros((order + 1, len(times), 9))
            out[0] = self.start
            return out[:, 0] if scalar else out
        index = self.segment_index(times)
        duration = self.durations[index]
        u = (times - self._ends[index]) / duration
        shape = blend(u, order)  # (order + 1, n)
        delta = self.waypoints[index] - self._origins[index]  # (n, 9)
        scale = duration[None, :] ** -np.arange(order + 1)[:, None]  # d^k/dt^k = T^-k d^k/du^k
        out = (shape * scale)[:, :, None] * delta[None]
        out[0] += self._origins[index]
        return out[:, 0] if scalar else out

    def _evaluate_at(self, t: float, order: int) -> np.ndarray:
        """`evaluate` for one time: Horner's rule on Python floats, the controller's per-step path."""
        index = min(max(bisect.bisect_right(self._end_list, t) - 1, 0), len(self._end_list) - 2)
        duration = self._duration_list[index]
        u = min(max((t - self._end_list[index]) / duration, 0.0), 1.0)
        out = np.empty((order + 1, 9))
        delta = self.waypoints[index] - self._origins[index]
        coefficients, powers, scale = _BLEND.tolist(), _POWERS.tolist(), 1.0
        for k in range(order + 1):
            value = 0.0
            for coefficient, power in zip(coefficients, powers):
                value += coefficient * u ** power if power > 0 else (coefficient if power == 0 else 0.0)
            out[k] = (value * scale) * delta
            coefficients = [c * p for c, p in zip(coefficients, powers)]
            powers = [p - 1 for p in powers]
            scale /= duration
        out[0] += self._origins[index]
        return out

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
        return cls(start, np.array(waypoints).reshape(-1, 9), np.array(durations))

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


def check_mission(mission: Mission, params: RobotParameters, sample_rate_hz: float = 200.0) -> None:
    """Refuse a mission that leaves |q_i| <= joint_limit or comes closer than the threshold to a singularity.

    The whole path is sampled (segment ends included); the error names the segment, time and value.
    """
    count = max(int(np.ceil(mission.duration * sample_rate_hz)), 1) + 1
    times = np.union1d(np.linspace(0.0, mission.duration, count), mission._ends)
    legs = mission.evaluate(times, order=0)[0][:, 6:9]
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
        raise MissionError(f"segment {segments[k]} at t = {times[k]:.3f} s: |det A| = {margin[k]:.3e} is below the "
                           f"singularity threshold {params.singularity_threshold:.3e} (q1, q2, q3 = "
                           f"{np.round(legs[k], 4).tolist()} rad)")


def concatenate_segments(start: Sequence[float], waypoints: Sequence[float], durations: Sequence[float]) -> Mission:
    """A mission from flat arrays as the RunMission action carries them (waypoints flattened N x 9)."""
    waypoints = np.asarray(waypoints, dtype=float)
    if waypoints.size % 9:
        raise MissionError(f"waypoints must hold a multiple of 9 numbers, got {waypoints.size}")
    return Mission(np.asarray(start, dtype=float), waypoints.reshape(-1, 9), np.asarray(durations, dtype=float))

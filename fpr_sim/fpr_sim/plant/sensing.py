"""What reaches the controllers of the measured state: sensor rates, latency, dropped frames and outliers.

Two measurements, each at its own rate and latency (parameters sensing.*, the plant's only):
the platform and legs (coordinates and rates 0-8; e.g. motion capture) and the drones' attitudes
and rates (9-17; their own estimators). Per measurement, at control step k:

- a frame is taken at the first step at or after each of its instants n / rate (every step when
  the rate is 0 or at least the control rate), of the (noisy) state of that step; between frames the
  last one is held (zero-order hold);
- a frame is lost with probability sensing.drop_probability (the last one stays held, and the loss
  is counted), or is an outlier with probability sensing.outlier_probability: each of its coordinates
  (not the rates) then carries an offset of sensing.outlier_size of random sign;
- the controllers get at step k what was held at step k - L, L = round(latency / dt) (a delay
  line; before the first step the robot stood still in the state of its first frame).

The draws come from the run's seed (`step_draws`, the sensing stream), one row per step whether or
not a frame is due, so a run is reproducible and a frame's fate does not depend on the other's rate.
With the defaults the measurement passes unchanged and the loops skip the kernel (`active`).
"""
from __future__ import annotations

import math
from collections import namedtuple

import numpy as np

from fpr_control.common.compiled import kernel
from fpr_control.common.parameters import RobotParameters

from fpr_sim.plant.step_draws import SENSING_STREAM, StepDraws, purpose_generator

__all__ = ["Sensing", "SensingKernel", "sense_into", "MEASUREMENTS"]

MEASUREMENTS = ("platform and legs", "drones")
_SIZE = 9                   # coordinates per measurement (and as many rates)
_DRAWS = 2 + _SIZE          # per measurement and step: loss, outlier, one sign per coordinate
FRAMES, DROPPED, OUTLIERS = range(3)   # the columns of `counts`

# What a compiled loop reads: per measurement its rate (Hz, 0: every step) and latency (steps), the control rate,
# (drop probability, outlier probability, outlier size), the held frames (2, 18: coordinates then rates), the delay
# lines (2, L + 1, 19: a frame and whether it was new), counts (2, 3) and whether it holds a frame (started[0]).
SensingKernel = namedtuple("SensingKernel", "rate latency control_rate faults held lines counts started")


class Sensing:
    """The two measurements of the module docstring; `measure(step, q, q_dot)` once per control step.

    params: the plant's parameters (sensing.*, control.rate_hz); seed: the run's seed (int, or None for
    fresh entropy).
    """

    def __init__(self, params: RobotParameters, seed: int | None = 0) -> None:
        dt = params.dt
        rate = np.array([params.sensing_rate, params.sensing_drone_rate])
        latency = np.array([round(params.sensing_latency / dt), round(params.sensing_drone_latency / dt)])
        faults = np.array([params.sensing_drop_probability, params.sensing_outlier_probability,
                           params.sensing_outlier_size])
        self.active = bool(np.any(rate) or np.any(latency) or faults[0] > 0.0 or faults[1] * faults[2] > 0.0)
        self._record = SensingKernel(rate, latency, np.array([params.control_rate_hz]), faults,
                                     np.zeros((2, 2 * _SIZE)), np.zeros((2, int(latency.max()) + 1, 2 * _SIZE + 1)),
                                     np.zeros((2, 3), dtype=np.int64), np.zeros(1, dtype=np.bool_))
        generator = purpose_generator(seed, SENSING_STREAM)
        self.draws = StepDraws(lambda count: generator.random((count, 2 * _DRAWS)))
        self.latest: tuple[np.ndarray, np.ndarray] | None = None   # what the controllers hold, as of the last step
        self._last_step: int | None = None

    def measure(self, step: int, q, q_dot) -> tuple[np.ndarray, np.ndarray] | None:
        """What the controllers get at `step` (the step after the last one measured, or the first) of the measured
        (noisy) coordinates and rates q, q_dot (18,): fresh (q, q_dot), or None when no frame of either measurement
        arrives at this step (the controllers keep `latest`)."""
        if self._last_step is not None and step != self._last_step + 1:
            raise ValueError(f"sensing: step {step} after step {self._last_step}; it measures one step at a time")
        measured_q, measured_rate = np.array(q, dtype=float), np.array(q_dot, dtype=float)
        if measured_q.shape != (18,) or measured_rate.shape != (18,):
            raise ValueError(f"q and q_dot must have shape (18,), got {measured_q.shape} and {measured_rate.shape}")
        fresh = True
        if self.active:
            fresh = sense_into(self._record, step, self.draws.row(step), measured_q, measured_rate)
        self._last_step = step
        self.latest = (measured_q, measured_rate)
        return (measured_q.copy(), measured_rate.copy()) if fresh else None

    def counts(self) -> dict[str, dict[str, int]]:
        """Per measurement, the frames taken, lost and outliers so far."""
        counts = self._record.counts
        return {name: {"frames": int(counts[g, FRAMES]), "dropped": int(counts[g, DROPPED]),
                       "outliers": int(counts[g, OUTLIERS])} for g, name in enumerate(MEASUREMENTS)}

    def kernel_record(self) -> SensingKernel:
        """The measurements as `sense_into` reads them (their state changes in place)."""
        return self._record


@kernel
def _frame_due(step, rate, control_rate) -> bool:
    """Whether step `step` is the first at or after an instant n / rate (every step at rate 0 or >= control_rate)."""
    if rate <= 0.0 or rate >= control_rate or step == 0:
        return True
    return math.floor(step * rate / control_rate) > math.floor((step - 1) * rate / control_rate)


@kernel
def sense_into(sensing, step, draws, q, q_dot) -> bool:
    """One step of the measurements (a `SensingKernel`) on the measured q, q_dot (18,), replaced in place by what
    the controllers get; draws: the step's row (2 * 11 uniforms in [0, 1)). True if some measurement's frame
    arriving now is new."""
    drop, outlier, size = sensing.faults[0], sensing.faults[1], sensing.faults[2]
    started = sensing.started[0]
    fresh = not started
    for g in range(2):
        first, row = _SIZE * g, _DRAWS * g
        held = sensing.held[g]
        new = not started or _frame_due(step, sensing.rate[g], sensing.control_rate[0])
        if new and started and draws[row] < drop:
            sensing.counts[g, DROPPED] += 1
            new = False
        if new:
            sensing.counts[g, FRAMES] += 1
            spike = draws[row + 1] < outlier
            if spike:
                sensing.counts[g, OUTLIERS] += 1
            for j in range(_SIZE):
                offset = (size if draws[row + 2 + j] < 0.5 else -size) if spike else 0.0
                held[j] = q[first + j] + offset
                held[_SIZE + j] = q_dot[first + j]
        length = sensing.latency[g] + 1
        lines = sensing.lines[g]
        if not started:
            for slot in range(length):
                lines[slot, :2 * _SIZE] = held
                lines[slot, 2 * _SIZE] = 0.0
        lines[step % length, :2 * _SIZE] = held
        lines[step % length, 2 * _SIZE] = 1.0 if new else 0.0
        arriving = lines[(step + 1) % length]   # the slot of step - latency
        for j in range(_SIZE):
            q[first + j] = arriving[j]
            q_dot[first + j] = arriving[_SIZE + j]
        fresh = fresh or arriving[2 * _SIZE] != 0.0
    sensing.started[0] = True
    return fresh

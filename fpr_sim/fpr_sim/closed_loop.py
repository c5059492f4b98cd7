"""The whole robot in one process: plant, measurement noise, passive and attitude controllers at the control rate.

This is the loop of section V without ROS; the ROS stack runs the same objects in separate
nodes and must end in the same state (the determinism test holds it to that). `step()` composes
the objects' public methods; `run()` runs the same kernels in one compiled loop (`_run_steps`),
with no Python between steps, and falls back to `step()` where that loop stops (a body about to
change chart, the platform out of its flight chart); a test holds the two bit-identical.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from fpr_control.attitude_controller import AttitudeController, attitude_control_into
from fpr_control.compiled import kernel
from fpr_control.parameters import RobotParameters, plant_parameters
from fpr_control.passive_controller import PassiveController, hover_setpoint, passive_step
from fpr_control.reduced_model import ReducedModel
from fpr_control.trajectory import Mission, check_mission

from .noise import MeasurementNoise
from .plant import (STATE_SIZE, Plant, PlantError, flying_in_loaded_charts, input_wrenches_into, rk4_into,
                    to_paper_into)
from .report import RunRecord


def initial_coordinates(params: RobotParameters, mission: Mission) -> tuple[np.ndarray, np.ndarray]:
    """The robot at rest at the mission's start, drones tilted to their hover thrust directions."""
    hover = hover_setpoint(params, ReducedModel(params), mission.start)
    return np.concatenate([mission.start, hover.ravel()]), np.zeros(18)


@dataclass
class StepTimes:
    """Wall-clock seconds spent per part of the loop, summed over the steps run."""

    plant: float = 0.0
    noise: float = 0.0
    passive: float = 0.0
    attitude: float = 0.0
    steps: int = 0
    total: float = field(default=0.0)


class ClosedLoop:
    """Plant + noise + controllers; `step()` advances one control period, `run()` a whole mission.

    params: the controllers' parameters (what they believe); plant_overrides: the true world where it
    differs (`fpr_control.parameters.PLANT_OVERRIDE_KEYS`, dotted names), for the plant and the
    measurement noise only; `plant_params` is the result. drag=False: the plant has no drag.
    """

    def __init__(self, params: RobotParameters, mission: Mission, seed: int = 0, noise: bool = True,
                 drag: bool = True, plant_overrides: dict | None = None) -> None:
        check_mission(mission, params)
        plant_params = plant_parameters(params, plant_overrides)
        self.params, self.plant_params, self.mission, self.seed, self.drag = params, plant_params, mission, seed, drag
        self.plant = Plant(plant_params)
        self.noise = MeasurementNoise(plant_params, seed) if noise else None
        self.passive = PassiveController(params, mission)
        self.attitude = AttitudeController(params)
        q0, qdot0 = initial_coordinates(plant_params, mission)   # at rest in the world, as the simulator node starts
        self.state = self.plant.to_internal(q0, qdot0)
        self.step_index = 0
        self.times = StepTimes()

    @property
    def time(self) -> float:
        return self.step_index * self.params.dt

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """Ground-truth paper coordinates (q, q_dot) of the current state."""
        return self.plant.to_paper(self.state)

    def step(self, record: RunRecord | None = None, timed: bool = False, row: int | None = None) -> None:
        """One control period; with `record`, its row `row` (default: the step index) is written."""
        clock = time.perf_counter if timed else _no_clock
        t0 = clock()
        q, q_dot = self.plant.to_paper(self.state)
        t1 = clock()
        measured_q, measured_rate = self.noise.apply(q, q_dot) if self.noise else (q, q_dot)
        t2 = clock()
        setpoint = self.passive.update(self.step_index * self.params.dt, measured_q, measured_rate)
        t3 = clock()
        thrust, torque = self.attitude.update_stacked(measured_q[9:].reshape(3, 3), measured_rate[9:].reshape(3, 3),
                                                      setpoint.buffer)
        t4 = clock()
        if record is not None:
            row = self.step_index if row is None else row
            _check_rows(record, row, 1)
            _record_step(row, self.step_index, self.params.dt, q, setpoint.reference, setpoint.eta, thrust, torque,
                         *_record_arrays(record))
        self.plant.step(self.state, thrust, torque, drag=self.drag, out=self.state)
        t5 = clock()
        self.step_index += 1
        if timed:
            times = self.times
            times.plant += (t1 - t0) + (t5 - t4)
            times.noise += t2 - t1
            times.passive += t3 - t2
            times.attitude += t4 - t3
            times.steps += 1

    def run(self, duration: float | None = None, progress: Callable[[float], None] | None = None,
            timed: bool = False) -> tuple[RunRecord, float]:
        """Run `duration` seconds (default: the mission plus its last hold); returns the record and the RTF.

        timed: take `step()` every period and sum the time of each part into `times`."""
        duration = self.mission.duration if duration is None else duration
        steps = int(round(duration / self.params.dt))
        record = RunRecord.allocate(steps)
        start = time.perf_counter()
        report_every = max(steps // 20, 1)
        done = 0
        while done < steps:
            chunk = min(steps - done, report_every - done % report_every)
            ran = 0 if timed else self._run_compiled(record, done, chunk)
            if ran == 0:  # where the compiled loop stops: one step the composed way
                self.step(record, timed, row=done)
                ran = 1
            done += ran
            if progress and done % report_every == 0:
                progress(done / steps)
        wall = time.perf_counter() - start
        self.times.total += wall
        return record, (duration / wall if wall > 0 else float("inf"))

    def _run_compiled(self, record: RunRecord, row: int, count: int) -> int:
        """Up to `count` steps in `_run_steps`, recorded from `row`; returns how many ran.

        A step that fails is accounted for as `step()` leaves it (its noise draw and the controller's
        smoothing consumed, the step index not advanced) before the error is raised."""
        _check_rows(record, row, count)
        if not (self.state.flags.c_contiguous and self.state.shape == (STATE_SIZE,) and self.state.dtype == float):
            self.state = np.ascontiguousarray(self.state, dtype=float).reshape(STATE_SIZE)   # the C++ step's layout
        noise_rows = self.noise.next_rows(count) if self.noise else _NO_NOISE
        if self.noise:
            count = len(noise_rows)
        attitude = self.attitude
        ran, status, margin = _run_steps(
            self.step_index, row, count, self.params.dt, self.state, noise_rows, self.noise is not None,
            *self.plant.kernel_arguments(), bool(self.drag), *self.passive.kernel_arguments(),
            self.passive.setpoints.reference, self.passive.setpoints.tracking_error, self.passive.setpoints.buffer,
            self.passive.setpoints.saturated, attitude.inertia, attitude.gains, attitude.observer, attitude.started,
            *_record_arrays(record))
        attempted = ran if status == _CHART_CHANGE else ran + (status != _RAN)   # steps whose controllers ran
        if self.noise and attempted < count:
            self.noise.unread(count - attempted)
        self.step_index += ran
        if attempted:
            self.passive.step_taken(margin)
            attitude.started = True
        if status == _BAD_INPUT:
            raise ValueError("the controllers produced a non-finite or negative thrust or torque")
        if status == _BAD_STEP:
            raise PlantError("the RK4 step produced a non-finite or huge state; the state was not advanced")
        return ran


def _no_clock() -> float:
    return 0.0


def _check_rows(record: RunRecord, row: int, count: int) -> None:
    """The compiled writers check no bounds: rows row .. row + count - 1 must exist in every array of `record`."""
    steps = len(record.time)
    shapes = [(steps, 18), (steps, 9), (steps, 9), (steps, 3), (steps, 3, 3)]
    arrays = _record_arrays(record)
    if not (0 <= row and row + count <= steps and all(a.shape == s for a, s in zip(arrays[1:], shapes))
            and all(a.dtype == np.float64 for a in arrays)):
        raise ValueError(f"record rows {row}..{row + count - 1} do not exist in a record of {steps} steps "
                         f"(arrays {[a.shape for a in arrays]})")


def _record_arrays(record: RunRecord) -> tuple[np.ndarray, ...]:
    return record.time, record.coordinates, record.reference, record.attitude_setpoint, record.thrust, record.torque


@kernel
def _record_step(row, k, dt, q, reference, eta, thrust, torque, time_log, coordinates_log, reference_log,
                 setpoint_log, thrust_log, torque_log):
    """Row `row` of a RunRecord for step k in one compiled call (six numpy row writes cost more than the maths)."""
    time_log[row] = k * dt
    coordinates_log[row] = q
    reference_log[row] = reference[0]
    setpoint_log[row] = eta.ravel()
    thrust_log[row] = thrust
    torque_log[row] = torque


_NO_NOISE = np.zeros((0, 36))
_RAN, _CHART_CHANGE, _BAD_INPUT, _BAD_STEP = range(4)


@kernel
def _run_steps(first_step, first_row, count, dt, state, noise_rows, noisy,
               plant_address, input_map, wrenches, drag_map_t, new, rotations, velocities, no_near, loaded_charts, drag,
               passive_address, start, ends, durations, origins, deltas, settings, radial, tables, smoothed, observer,
               started, reference, tracking_error, setpoints, saturated, inertia, gains, attitude_observer,
               attitude_started, time_log, coordinates_log, reference_log, setpoint_log, thrust_log, torque_log):
    """`ClosedLoop.step` `count` times in one compiled call, the same kernels in the same order.

    Returns (steps run, status, the last |det A|): it stops before a step whose state needs a chart
    change (_CHART_CHANGE, nothing of that step done) or at a bad input or step (_BAD_INPUT, _BAD_STEP).
    """
    q, q_dot = np.empty(18), np.empty(18)
    measured_q, measured_rate = np.empty(18), np.empty(18)
    thrust, torque = np.empty(3), np.empty((3, 3))
    margin = 0.0
    for n in range(count):
        if not flying_in_loaded_charts(state, loaded_charts):
            return n, _CHART_CHANGE, margin
        k = first_step + n
        to_paper_into(plant_address, state, no_near, False, rotations, velocities, q, q_dot)
        for j in range(18):
            measured_q[j] = q[j] + noise_rows[n, j] if noisy else q[j]
            measured_rate[j] = q_dot[j] + noise_rows[n, 18 + j] if noisy else q_dot[j]
        margin = passive_step(k * dt, measured_q, measured_rate, passive_address, start, ends, durations, origins,
                              deltas, settings, radial, tables, smoothed, observer, started or n > 0, reference,
                              tracking_error, setpoints, saturated)
        attitude_control_into(measured_q[9:].reshape(3, 3), measured_rate[9:].reshape(3, 3), setpoints, inertia,
                              gains, attitude_observer, attitude_started or n > 0, thrust, torque)
        _record_step(first_row + n, k, dt, q, reference, setpoints[1], thrust, torque, time_log, coordinates_log,
                     reference_log, setpoint_log, thrust_log, torque_log)
        if input_wrenches_into(thrust, torque, input_map, wrenches) != 0:
            return n, _BAD_INPUT, margin
        if not math.isfinite(rk4_into(plant_address, state, wrenches, drag_map_t, drag, dt, new)):
            return n, _BAD_STEP, margin
        for j in range(36):
            state[j] = new[j // 18, j % 18]
    return count, _RAN, margin

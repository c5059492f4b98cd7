"""The whole robot in one process: plant, measurement, passive and attitude controllers at the control rate.

This is the loop of section V without ROS; the ROS stack runs the same objects in separate
nodes and must end in the same state (the determinism test holds it to that). Both `step()` and
`run()` run one compiled loop (`_run_steps`) over the objects' records (`kernel_record()`: the same
kernels the objects' public methods call, in the order the nodes call them), with no Python between
steps; where a body is due to change chart the loop stops, the plant re-charts the state and the
loop goes on. A test holds it bit-identical to the objects composed one call at a time.

The true world's parts (`fpr_sim.plant`: the rotors, the sensing, the wind; off by default) sit
between plant and controllers as a simulator would place them: at step k, the truth plus noise goes
through `Sensing.measure` to the controllers, their commands through `Actuators.apply` to the plant,
which steps with `Wind.velocity(k)`. Each is built from the plant's parameters, never shown to a
controller, and skipped by the compiled loop while it is off (its defaults change nothing).
"""
from __future__ import annotations

import math
import time
from collections import namedtuple
from typing import Callable

import numpy as np

from fpr_control.controllers.attitude_controller import AttitudeController, attitude_control_into
from fpr_control.controllers.contact_mission import ContactSchedule, check_contact_schedule
from fpr_control.common.compiled import kernel
from fpr_control.common.parameters import ParameterError, RobotParameters, plant_parameters
from fpr_control.controllers.passive_controller import PassiveController, hover_setpoint, passive_step
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.trajectory import Mission, check_mission

from fpr_sim.plant.actuators import Actuators, actuate_into
from fpr_sim.plant.noise import MeasurementNoise
from fpr_sim.plant.plant import Plant, PlantError
from fpr_sim.plant.plant_kernels import (add_wind_wrenches, contact_wrench_into, in_loaded_charts,
                                         input_wrenches_into, rk4_into, to_paper_into)
from fpr_sim.plant.scene import Scene
from fpr_sim.plant.sensing import Sensing, sense_into
from fpr_sim.plant.wind import Wind
from fpr_sim.loop.report import RunRecord


def initial_coordinates(params: RobotParameters, mission: Mission) -> tuple[np.ndarray, np.ndarray]:
    """The robot at rest at the mission's start, drones tilted to their hover thrust directions."""
    hover = hover_setpoint(params, ReducedModel(params), mission.start)
    return np.concatenate([mission.start, hover.ravel()]), np.zeros(6 + 4 * params.drone_count)


class ClosedLoop:
    """Plant + measurement + controllers; `step()` advances one control period, `run()` a whole mission.

    params: the controllers' parameters (what they believe); plant_overrides: the true world where it
    differs (`fpr_control.common.parameters.PLANT_OVERRIDE_KEYS`, dotted names), for the plant, the
    measurement (noise, sensing), the rotors and the wind only; `plant_params` is the result. drag=False:
    the plant has no drag (and so no wind). scene: what the tool touches (`fpr_sim.plant.scene`; none by
    default), the plant's alone, moved by the plant's `scene.offset`. contact: the mission's contact phases
    (`fpr_control.controllers.contact_mission.ContactSchedule`; none by default), the controllers' alone.
    """

    def __init__(self, params: RobotParameters, mission: Mission, seed: int = 0, noise: bool = True,
                 drag: bool = True, plant_overrides: dict | None = None, scene: Scene | None = None,
                 contact: ContactSchedule | None = None) -> None:
        check_mission(mission, params)
        if contact is not None:
            check_contact_schedule(mission, contact, params)
        plant_params = plant_parameters(params, plant_overrides)
        self.params, self.plant_params, self.mission, self.seed, self.drag = params, plant_params, mission, seed, drag
        self.plant = Plant(plant_params, scene)
        self.noise = MeasurementNoise(plant_params, seed) if noise else None
        self.sensing = Sensing(plant_params, seed)
        self.actuators = Actuators(plant_params)
        self.wind = Wind(plant_params, seed)
        if plant_params.drone_count != 3 and (self.sensing.active or self.actuators.active):
            raise ParameterError(f"geometry.drone_count = {plant_params.drone_count}: the rotors (actuator.*) and the "
                                 "sensing (sensing.*) model three drones only for now (docs/n_drones.md)")
        self.passive = PassiveController(params, mission, contact=contact)
        self.attitude = AttitudeController(params)
        q0, qdot0 = initial_coordinates(plant_params, mission)   # at rest in the world, as the simulator node starts
        self.state = self.plant.to_internal(q0, qdot0)
        self.step_index = 0
        self._scratch = RunRecord.allocate(1, params.drone_count)   # the row of a step() without a record

    @property
    def time(self) -> float:
        return self.step_index * self.params.dt

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """Ground-truth paper coordinates (q, q_dot) of the current state."""
        return self.plant.to_paper(self.state)

    def step(self, record: RunRecord | None = None, row: int | None = None) -> None:
        """One control period; with `record`, its row `row` (default: the step index) is written."""
        if record is None:
            record, row = self._scratch, 0
        self._run_compiled(record, self.step_index if row is None else row, 1)

    def run(self, duration: float | None = None,
            progress: Callable[[float], None] | None = None) -> tuple[RunRecord, float]:
        """Run `duration` seconds (default: the mission plus its last hold); returns the record and the RTF."""
        duration = self.mission.duration if duration is None else duration
        steps = int(round(duration / self.params.dt))
        record = RunRecord.allocate(steps, self.params.drone_count)
        start = time.perf_counter()
        report_every = max(steps // 20, 1)
        done = 0
        while done < steps:
            done += self._run_compiled(record, done, min(steps - done, report_every - done % report_every))
            if progress and done % report_every == 0:
                progress(done / steps)
        wall = time.perf_counter() - start
        return record, (duration / wall if wall > 0 else float("inf"))

    def _run_compiled(self, record: RunRecord, row: int, count: int) -> int:
        """`count` steps in `_run_steps`, recorded from `row`; returns `count`.

        A step that fails is accounted for as the nodes leave it (its noise draw and the controller's
        smoothing consumed, the step index not advanced) before the error is raised."""
        _check_rows(record, row, count, self.params.drone_count)
        log = RunLog(*_record_arrays(record))
        plant, passive, attitude, noise = self.plant, self.passive, self.attitude, self.noise
        sensing, actuators, wind = self.sensing, self.actuators, self.wind
        windy = wind.active and bool(self.drag)
        done, size = 0, plant.state_size
        while done < count:
            if not (self.state.flags.c_contiguous and self.state.shape == (size,) and self.state.dtype == float):
                self.state = np.ascontiguousarray(self.state, dtype=float).reshape(size)   # the C++ step's layout
            todo = count - done
            noise_rows = noise.next_rows(todo) if noise else _NO_NOISE
            sensing_rows = sensing.draws.rows(self.step_index, todo) if sensing.active else _NO_SENSING_DRAWS
            wind_rows = wind.draws.rows(self.step_index, todo) if windy else _NO_WIND
            drawn = ((noise_rows, noise is not None), (sensing_rows, sensing.active), (wind_rows, windy))
            todo = min([todo] + [len(rows) for rows, used in drawn if used])   # the steps every source has rows for
            ran, status, margin = _run_steps(
                self.step_index, row + done, todo, self.params.dt, self.state, noise_rows, noise is not None,
                sensing.kernel_record(), sensing.active, sensing_rows, plant.kernel_record(), bool(self.drag),
                actuators.kernel_record(), actuators.active, wind_rows, windy, passive.kernel_record(),
                passive.started, passive.setpoints.arrays, attitude.kernel_record(), attitude.started, log)
            attempted = ran if status == _CHART_CHANGE else ran + (status != _RAN)   # steps whose controllers ran
            if noise and attempted < len(noise_rows):
                noise.unread(len(noise_rows) - attempted)
            self.step_index += ran
            done += ran
            if attempted:
                passive.step_taken(margin)
                attitude.started = True
            if status == _CHART_CHANGE:   # a body near its chart singularity: the plant re-charts, the loop goes on
                self.state = plant.rechart(self.state)
            elif status == _BAD_INPUT:
                raise ValueError("the controllers produced a non-finite or negative thrust or torque")
            elif status == _BAD_STEP:
                raise PlantError("the RK4 step produced a non-finite or huge state; the state was not advanced")
        return done


def _check_rows(record: RunRecord, row: int, count: int, drones: int) -> None:
    """The compiled writers check no bounds: rows row .. row + count - 1 must exist in every array of `record`."""
    steps, n = len(record.time), drones
    shapes = [(steps, 6 + 4 * n), (steps, 6 + n), (steps, 3 * n), (steps, n), (steps, n, 3), (steps, n), (steps, 6),
              (steps, 6)]
    arrays = _record_arrays(record)
    dtypes = [np.float64] * 6 + [np.bool_, np.float64, np.float64]
    if not (0 <= row and row + count <= steps and all(a.shape == s for a, s in zip(arrays[1:], shapes))
            and all(a.dtype == d for a, d in zip(arrays, dtypes))):
        raise ValueError(f"record rows {row}..{row + count - 1} do not exist in a record of {steps} steps "
                         f"(arrays {[a.shape for a in arrays]})")


def _record_arrays(record: RunRecord) -> tuple[np.ndarray, ...]:
    return (record.time, record.coordinates, record.reference, record.attitude_setpoint, record.thrust, record.torque,
            record.saturated, record.contact_wrench, record.contact_estimate)


# A RunRecord's arrays as `_run_steps` writes them, one row per step.
RunLog = namedtuple("RunLog", "time coordinates reference attitude_setpoint thrust torque saturated contact_wrench "
                    "contact_estimate")


@kernel
def _record_step(row, k, dt, q, setpoints, thrust, torque, log):
    """Row `row` of a RunLog for step k (setpoints: the passive controller's `SetpointArrays` of that step)."""
    log.time[row] = k * dt
    log.coordinates[row] = q
    log.reference[row] = setpoints.reference[0]
    log.attitude_setpoint[row] = setpoints.setpoints[1].ravel()
    log.thrust[row] = thrust
    log.torque[row] = torque
    log.saturated[row] = setpoints.saturated


_NO_NOISE, _NO_SENSING_DRAWS, _NO_WIND = np.zeros((0, 36)), np.zeros((0, 22)), np.zeros((0, 3))
_RAN, _CHART_CHANGE, _BAD_INPUT, _BAD_STEP = range(4)


@kernel
def _run_steps(first_step, first_row, count, dt, state, noise_rows, noisy, sensing, sensing_on, sensing_rows, plant,
               drag, rotors, rotors_on, wind_rows, windy, passive, passive_started, setpoints, attitude,
               attitude_started, log):
    """`count` control periods in one compiled call: what the nodes do, the same kernels in the same order.

    sensing, plant, rotors, passive, attitude: the objects' `kernel_record()`s (sensing and rotors used only when
    *_on; *_rows: the rows of draws of the steps, wind_rows the air's velocity, used when windy); setpoints: the
    passive controller's `SetpointArrays`; log: the `RunLog` written from row first_row. Returns (steps run,
    status, the last |det A|): it stops before a step whose state needs a chart change (_CHART_CHANGE, nothing of
    that step done) or at a bad input or step (_BAD_INPUT, _BAD_STEP).
    """
    new = plant.new
    nq, drones = new.shape[1], plant.wrenches.shape[0]   # 6 + 4N coordinates, N drones
    passive_size = 6 + drones
    q, q_dot = np.empty(nq), np.empty(nq)
    measured_q, measured_rate = np.empty(nq), np.empty(nq)
    thrust, torque = np.empty(drones), np.empty((drones, 3))
    applied_thrust, applied_torque = np.empty(drones), np.empty((drones, 3))
    margin = 0.0
    for n in range(count):
        if not in_loaded_charts(state, plant.loaded_charts):
            return n, _CHART_CHANGE, margin
        k = first_step + n
        to_paper_into(plant.address, state, plant.no_near, False, plant.rotations, plant.velocities, q, q_dot)
        for j in range(nq):
            measured_q[j] = q[j] + noise_rows[n, j] if noisy else q[j]
            measured_rate[j] = q_dot[j] + noise_rows[n, nq + j] if noisy else q_dot[j]
        if sensing_on:
            sense_into(sensing, k, sensing_rows[n], measured_q, measured_rate)
        margin = passive_step(k * dt, dt, measured_q, measured_rate, passive, passive_started or n > 0, setpoints)
        attitude_control_into(measured_q[passive_size:].reshape(drones, 3),
                              measured_rate[passive_size:].reshape(drones, 3), setpoints.setpoints,
                              attitude, dt, attitude_started or n > 0, thrust, torque)
        _record_step(first_row + n, k, dt, q, setpoints, thrust, torque, log)
        log.contact_estimate[first_row + n] = passive.interaction.state[2]
        if rotors_on:
            actuate_into(rotors, thrust, torque, applied_thrust, applied_torque)
            problem = input_wrenches_into(applied_thrust, applied_torque, plant.input_map, plant.wrenches)
        else:
            problem = input_wrenches_into(thrust, torque, plant.input_map, plant.wrenches)
        if problem != 0:
            return n, _BAD_INPUT, margin
        if windy:   # the frames of this step's state, from to_paper_into
            add_wind_wrenches(plant.rotations, wind_rows[n], plant.wind_map, plant.wrenches)
        if not math.isfinite(rk4_into(plant.address, state, plant.wrenches, plant.drag_map_t, drag, dt, new)):
            return n, _BAD_STEP, margin
        for j in range(2 * nq):
            state[j] = new[j // nq, j % nq]
        contact_wrench_into(plant.address, log.contact_wrench[first_row + n])
    return count, _RAN, margin

"""The whole robot in one process: plant, measurement noise, passive and attitude controllers at the control rate.

This is the loop of section V without ROS; the ROS stack runs the same objects in separate
nodes and must end in the same state (the determinism test holds it to that).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from fpr_control.attitude_controller import AttitudeController
from fpr_control.compiled import kernel
from fpr_control.parameters import RobotParameters
from fpr_control.passive_controller import PassiveController, hover_setpoint
from fpr_control.reduced_model import ReducedModel
from fpr_control.trajectory import Mission, check_mission

from .noise import MeasurementNoise
from .plant import Plant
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
    """Plant + noise + controllers; `step()` advances one control period, `run()` a whole mission."""

    def __init__(self, params: RobotParameters, mission: Mission, seed: int = 0, noise: bool = True,
                 drag: bool = True) -> None:
        check_mission(mission, params)
        if not drag:  # no drag at all: the controllers' drag model (A) is zero too
            params = params.replace(drag=(0.0, 0.0, 0.0))
        self.params, self.mission, self.seed, self.drag = params, mission, seed, drag
        self.plant = Plant(params)
        self.noise = MeasurementNoise(params, seed) if noise else None
        self.passive = PassiveController(params, mission)
        self.attitude = AttitudeController(params)
        q0, qdot0 = initial_coordinates(params, mission)
        self.state = self.plant.to_internal(q0, qdot0)
        self.step_index = 0
        self.times = StepTimes()

    @property
    def time(self) -> float:
        return self.step_index * self.params.dt

    def coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        """Ground-truth paper coordinates (q, q_dot) of the current state."""
        return self.plant.to_paper(self.state)

    def step(self, record: RunRecord | None = None, timed: bool = False) -> None:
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
            _record_step(self.step_index, self.params.dt, q, setpoint.reference, setpoint.eta, thrust, torque,
                         record.time, record.coordinates, record.reference, record.attitude_setpoint, record.thrust,
                         record.torque)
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
        """Run `duration` seconds (default: the mission plus its last hold); returns the record and the RTF."""
        duration = self.mission.duration if duration is None else duration
        steps = int(round(duration / self.params.dt))
        record = RunRecord.allocate(steps)
        start = time.perf_counter()
        report_every = max(steps // 20, 1)
        for k in range(steps):
            self.step(record, timed)
            if progress and (k + 1) % report_every == 0:
                progress((k + 1) / steps)
        wall = time.perf_counter() - start
        self.times.total += wall
        return record, (duration / wall if wall > 0 else float("inf"))


def _no_clock() -> float:
    return 0.0


@kernel
def _record_step(k, dt, q, reference, eta, thrust, torque, time_log, coordinates_log, reference_log, setpoint_log,
                 thrust_log, torque_log):
    """Row k of a RunRecord in one compiled call (six numpy row writes cost more than the controllers' maths)."""
    time_log[k] = k * dt
    coordinates_log[k] = q
    reference_log[k] = reference[0]
    setpoint_log[k] = eta.ravel()
    thrust_log[k] = thrust
    torque_log[k] = torque

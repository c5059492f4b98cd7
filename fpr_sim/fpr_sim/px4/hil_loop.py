"""The plant as the physics of three PX4 SITL instances: rotor models in, sensor models out, in lockstep with PX4's
clock.

One call of `step` is one plant step (params.dt). The rotor thrusts are held over the step (zero-order
hold, as the plant holds every input), the plant integrates, the rotors follow their command (the
motor lag), and when an IMU sample is due (every dt_imu = 1 / imu_rate_hz, a whole number of plant
steps) every instance gets the sensors of the new state stamped with the HIL clock, mag, baro, GPS and
HIL_STATE_QUATERNION (the noise-free ground truth) at their own rates, and the loop waits until all
three have answered (fpr_sim.px4.hil_link.HilLockstep); their motor outputs are the rotors' next command.

Hold: a PX4 flies only once armed, and the robot starts in the air (the mission's first pose). Until
every instance reports itself armed (MAV_MODE_FLAG_SAFETY_ARMED in HIL_ACTUATOR_CONTROLS.mode) the
plant is held at its state (a test stand): the HIL clock and the exchanges go on, the sensors read
the held state, the rotors follow PX4's outputs; the first step after all three are armed integrates.
Sensor times start at 1 s (PX4 treats a zero timestamp as "never").
"""
from __future__ import annotations

import numpy as np

from fpr_control.common.parameters import RobotParameters

from fpr_sim.px4.hil_config import HilConfig
from fpr_sim.px4.hil_link import HilLockstep
from fpr_sim.plant.plant import Plant
from fpr_sim.px4.rotor_model import QuadXRotors
from fpr_sim.px4.sensor_models import DroneSensors

__all__ = ["Px4Loop", "START_TIME_US"]

START_TIME_US = 1_000_000


def _due(previous_us: int, now_us: int, rate_hz: float) -> bool:
    """Whether a sample of a rate_hz stream falls in (previous_us, now_us]."""
    return rate_hz > 0.0 and int(now_us * rate_hz // 1e6) > int(previous_us * rate_hz // 1e6)


class Px4Loop:
    def __init__(self, plant: Plant, params: RobotParameters, config: HilConfig, lockstep: HilLockstep) -> None:
        self.plant = plant
        self.config = config
        self.lockstep = lockstep
        self.dt_us = int(round(params.dt * 1e6))
        imu_us = 1e6 / config.sensors.imu_rate_hz
        self.steps_per_sample = int(round(imu_us / self.dt_us))
        if self.steps_per_sample < 1 or abs(self.steps_per_sample * self.dt_us - imu_us) > 1e-6 * imu_us:
            raise ValueError(f"sensors.imu_rate_hz {config.sensors.imu_rate_hz:g} must divide the control rate "
                             f"{params.control_rate_hz:g} Hz (a whole number of plant steps per IMU sample)")
        self.sample_interval_s = self.steps_per_sample * self.dt_us * 1e-6
        count = len(lockstep.links)
        self.rotors = [QuadXRotors(config.rotor) for _ in range(count)]
        self.sensors = [DroneSensors(config.sensors, config.home, i, params.gravity) for i in range(count)]
        self.time_us = START_TIME_US
        self.steps = 0
        self.bad_outputs = 0  # answers whose outputs the rotor model refused (counted, previous command kept)

    @property
    def holding(self) -> bool:
        return not all(answer is not None and answer.armed for answer in self.lockstep.latest)

    def wrench(self) -> tuple[np.ndarray, np.ndarray]:
        """(u1 (3,), tau (3, 3)) of the current rotor thrusts."""
        parts = [rotors.wrench() for rotors in self.rotors]
        return np.array([u1 for u1, _ in parts]), np.array([tau for _, tau in parts])

    def step(self, state: np.ndarray, out: np.ndarray) -> bool:
        """One plant step into `out` (or `state` copied there while holding); returns whether the plant moved.

        Raises PlantError/ValueError from the plant (nothing written) and HilPeerError from the links."""
        moved = not self.holding
        if moved:
            u1, tau = self.wrench()
            self.plant.step(state, u1, tau, out=out)
        else:
            out[:] = state
        for rotors in self.rotors:
            rotors.advance(self.dt_us * 1e-6)
        self.time_us += self.dt_us
        self.steps += 1
        if self.steps % self.steps_per_sample == 0:
            self.exchange(out)
        return moved

    def exchange(self, state: np.ndarray) -> None:
        """Send the sensors of `state` at self.time_us and take the answers."""
        truth = self.plant.ground_truth(state)
        rates = self.config.sensors
        now = self.time_us
        last_sample = now - self.steps_per_sample * self.dt_us
        for i, (link, sensors) in enumerate(zip(self.lockstep.links, self.sensors)):
            rotation, position = truth.drone_rotations[i], truth.drone_positions[i]
            velocity, omega = truth.drone_velocities[i], truth.drone_angular_velocities[i]
            imu = sensors.imu(rotation, velocity, omega, self.sample_interval_s)
            mag = sensors.magnetometer(rotation) if _due(last_sample, now, rates.mag_rate_hz) else None
            baro = sensors.barometer(position) if _due(last_sample, now, rates.baro_rate_hz) else None
            link.send_sensor(now, imu.accel_frd, imu.gyro_frd, mag, baro)
            if _due(last_sample, now, rates.gps_rate_hz):
                link.send_gps(now, sensors.gps(position, velocity))
            if _due(last_sample, now, rates.state_rate_hz):
                link.send_state(now, sensors.true_state(rotation, position, velocity, imu))
            if _due(last_sample, now, 1.0):
                link.send_heartbeat()
        for rotors, answer in zip(self.rotors, self.lockstep.exchange(now)):
            if answer is None:
                continue
            try:
                rotors.command(answer.controls[:4])
            except ValueError:
                self.bad_outputs += 1

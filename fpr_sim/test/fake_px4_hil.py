"""A fake PX4 SITL instance on the simulator MAVLink API, for tests: connects over TCP, answers HIL_SENSOR with
HIL_ACTUATOR_CONTROLS.

It behaves as PX4's simulator_mavlink does (fpr_sim.px4.hil_link's docstring): heartbeat first, each
answer stamped with the time_usec of the HIL_SENSOR it answers. Its controller is a small quad
attitude + rate loop: the attitude integrated from the gyro (FRD, from level), a proportional
attitude loop to level and a proportional rate loop, mixed to the four outputs around
`hover_output` by PX4's own control allocation (px4_control_allocation: written from PX4's
geometry, not with the plant's rotor model, so that a sign error of the plant's mixer shows).
Misbehaviours, one per test: `delay_s` (slow), `boot_silence` (ignores its first N sensors, as PX4
while booting), `drop_after` (answers N sensors, then never),
`disconnect_after` (closes the link after N sensors), `lie` ("ahead": an answer stamped ahead of
the sensors first, "nan": non-finite controls first, "stale": the previous step's stamp first;
each followed by the true answer), `garbage` (junk bytes before each answer).
"""
from __future__ import annotations

import socket
import threading
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fpr_sim.px4.hil_config import RotorParameters

from px4_control_allocation import Px4QuadXAllocation

ROTOR = RotorParameters(arm_length=0.25, max_rotor_thrust=15.0, thrust_curve=0.0, drag_torque_coefficient=0.05,
                        motor_time_constant=0.02)


class FakePx4Hil(threading.Thread):
    def __init__(self, port: int, *, hover_output: float = 0.4, armed: bool = True, delay_s: float = 0.0,
                 boot_silence: int = 0, drop_after: int | None = None, disconnect_after: int | None = None,
                 lie: str = "", garbage: bool = False, attitude_gain: float = 6.0, rate_gain: float = 0.15) -> None:
        super().__init__(daemon=True)
        self.port = port
        self.hover_output = hover_output
        self.armed = armed
        self.delay_s = delay_s
        self.boot_silence = boot_silence
        self.drop_after = drop_after
        self.disconnect_after = disconnect_after
        self.lie = lie
        self.garbage = garbage
        self.attitude_gain = attitude_gain
        self.rate_gain = rate_gain
        self.received: list = []  # every message from the simulator
        self.sensors = 0
        self.error: BaseException | None = None
        self._halt = threading.Event()
        self._mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
        self._allocation = Px4QuadXAllocation(ROTOR)
        self._tilt = np.zeros(3)  # small-angle attitude (FRD roll, pitch, yaw) integrated from the gyro
        self._last_time_usec: int | None = None

    def stop(self) -> None:
        self._halt.set()

    def controls(self, sensor) -> list[float]:
        """Attitude + rate loop on the gyro: level the body, outputs around hover (16 channels, motors 0..3)."""
        gyro_frd = np.array([sensor.xgyro, sensor.ygyro, sensor.zgyro])
        if self._last_time_usec is not None:
            self._tilt += gyro_frd * (sensor.time_usec - self._last_time_usec) * 1e-6
        self._last_time_usec = sensor.time_usec
        rate_setpoint = -self.attitude_gain * self._tilt
        torque_frd = self.rate_gain * (rate_setpoint - gyro_frd)
        hover_thrust = 4.0 * ROTOR.max_rotor_thrust * self.hover_output
        motors = self._allocation.outputs(hover_thrust, torque_frd) if self.armed else np.zeros(4)
        return list(motors) + [0.0] * 12

    def _answer(self, sock: socket.socket, time_usec: int, controls) -> None:
        mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        sock.sendall(mavlink.MAVLink_hil_actuator_controls_message(time_usec, controls, mode, 1).pack(self._mav))

    def run(self) -> None:
        try:
            with socket.create_connection(("127.0.0.1", self.port), timeout=5.0) as sock:
                sock.settimeout(0.05)
                sock.sendall(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
                                                               0, 0, mavlink.MAV_STATE_STANDBY, 3).pack(self._mav))
                previous_stamp = 0
                while not self._halt.is_set():
                    try:
                        data = sock.recv(65536)
                    except socket.timeout:
                        continue
                    if not data:
                        return
                    for message in self._mav.parse_buffer(data) or []:
                        self.received.append(message)
                        if message.get_type() != "HIL_SENSOR":
                            continue
                        self.sensors += 1
                        if self.disconnect_after is not None and self.sensors > self.disconnect_after:
                            return
                        controls = self.controls(message)
                        if self.sensors <= self.boot_silence or (self.drop_after is not None
                                                                 and self.sensors > self.drop_after):
                            continue
                        if self.delay_s:
                            time.sleep(self.delay_s)
                        if self.garbage:
                            sock.sendall(b"\x00junk\x01\x02")  # no frame start: a bogus header would swallow the answer
                        if self.lie == "ahead":
                            self._answer(sock, message.time_usec + 4000, controls)
                        elif self.lie == "nan":
                            self._answer(sock, message.time_usec, [float("nan")] * 16)
                        elif self.lie == "stale":
                            self._answer(sock, previous_stamp, controls)
                        self._answer(sock, message.time_usec, controls)
                        previous_stamp = message.time_usec
        except BaseException as error:  # surfaced by the tests
            self.error = error

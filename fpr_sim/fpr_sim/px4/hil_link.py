"""PX4's simulator MAVLink API over TCP (one link per PX4 SITL instance) and the lockstep over three of them.

PX4's side (PX4-Autopilot src/modules/simulation/simulator_mavlink/SimulatorMavlink.cpp):
- The simulator is the TCP server on port 4560 + i; PX4 instance i connects to it (`simulator_mavlink
  start -c <port>`, ROMFS init.d-posix/px4-rc.mavlinksim) and sends a HEARTBEAT first.
- HIL_SENSOR (#107) drives PX4's clock: for id 0, PX4 sets CLOCK_MONOTONIC to its time_usec
  (`handle_message_hil_sensor`: px4_clock_settime) and lets its lockstep scheduler run the modules up
  to that time. Units: accel m/s^2 and gyro rad/s in FRD, mag gauss, abs_pressure hPa (PX4 multiplies
  by 100), pressure_alt m, temperature deg C; fields_updated says which groups are new (PX4's
  SensorSource: ACCEL 0b111, GYRO 0b111000, MAG 0b111000000, BARO 0b1101000000000).
- HIL_GPS (#113): lat/lon degE7, alt mm MSL, eph/epv cm, vel/vn/ve/vd cm/s, cog cdeg (65535: unknown).
- HIL_STATE_QUATERNION (#115, optional, PX4 asks for it with MAV_CMD_SET_MESSAGE_INTERVAL): ground truth,
  noise-free (PX4 takes it as ground truth, its *_groundtruth topics for the logs, not as a measurement).
- HIL_ACTUATOR_CONTROLS (#93) comes back whenever PX4's actuator outputs change (its sender thread
  polls actuator_outputs_sim, waits for the lockstep components, `send_controls`); time_usec is
  PX4's clock, i.e. the time_usec of the last HIL_SENSOR it has taken, controls[i] the output of
  motor i + 1 (zero while disarmed), mode has MAV_MODE_FLAG_SAFETY_ARMED (128) when armed, flags bit 0
  = lockstep.

Lockstep here (what jMAVSim and Gazebo Classic do, on PX4's timestamps): the simulator sends the
sensors stamped t and waits until every instance has answered with a HIL_ACTUATOR_CONTROLS stamped
>= t before it advances; an answer stamped ahead of the newest sensor time (PX4's clock cannot be
ahead of the simulator's) or with non-finite or out-of-range controls is a lie: counted, ignored.
Until an instance has answered once it is "booting" (PX4's start-up scripts sleep on its lockstep
clock, so waiting for it would deadlock): the coordinator then waits for it at most `boot_wait_s`
per exchange. An instance that closes the connection, or does not answer within `answer_timeout_s`,
raises HilPeerError naming it; an answer slower than `late_after_s` counts as late.
"""
from __future__ import annotations

import math
import select
import socket
import time
from dataclasses import dataclass, field

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

__all__ = ["HilPeerError", "HilLink", "HilLockstep", "LinkStats", "Answer",
           "ACCEL_FIELDS", "GYRO_FIELDS", "MAG_FIELDS", "BARO_FIELDS", "ARMED_FLAG"]

ACCEL_FIELDS = 0b111
GYRO_FIELDS = 0b111000
MAG_FIELDS = 0b111000000
BARO_FIELDS = 0b1101000000000
ARMED_FLAG = mavlink.MAV_MODE_FLAG_SAFETY_ARMED
SIM_SYSTEM, SIM_COMPONENT = 1, 51
_RECEIVE_BYTES = 65536


class HilPeerError(RuntimeError):
    """A PX4 instance is gone, silent or too slow: the message names it."""


@dataclass
class LinkStats:
    """Counters of one link (what diagnostics show)."""

    answers: int = 0
    late_answers: int = 0
    stale_answers: int = 0      # stamped before the sensors they would answer (an older step's)
    lies: int = 0               # stamped ahead of the simulator's time, non-finite or out-of-range controls
    garbage_bytes: int = 0
    heartbeats: int = 0
    worst_wait_s: float = 0.0


@dataclass(frozen=True)
class Answer:
    """One instance's HIL_ACTUATOR_CONTROLS for a step."""

    time_usec: int
    controls: np.ndarray = field(repr=False)  # (16,)
    armed: bool
    lockstep: bool
    wait_s: float


class HilLink:
    """The simulator's end of one PX4 instance's TCP link: listens, accepts PX4, sends sensors, reads actuators."""

    def __init__(self, name: str, port: int, host: str = "127.0.0.1") -> None:
        self.name = name
        self.port = int(port)
        self.stats = LinkStats()
        self._server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._server.bind((host, self.port))
        except OSError as error:
            self._server.close()
            raise HilPeerError(f"{self.name}: cannot listen on TCP {host}:{self.port}: {error}") from error
        self._server.listen(1)
        self.port = self._server.getsockname()[1]
        self._socket: socket.socket | None = None
        self._mav = mavlink.MAVLink(None, srcSystem=SIM_SYSTEM, srcComponent=SIM_COMPONENT)
        self._mav.robust_parsing = True
        self.sent_time_usec = -1  # newest sensor time sent
        self.answered_once = False
        self._pending: list[Answer] = []

    def __str__(self) -> str:
        return f"{self.name} (TCP {self.port})"

    @property
    def connected(self) -> bool:
        return self._socket is not None

    def accept(self, timeout_s: float) -> None:
        """Wait for PX4 to connect; HilPeerError naming the instance after timeout_s."""
        self._server.settimeout(timeout_s)
        try:
            connection, _ = self._server.accept()
        except socket.timeout as error:
            raise HilPeerError(f"{self}: PX4 did not connect within {timeout_s:.3g} s") from error
        connection.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        connection.setblocking(False)
        self._socket = connection

    def fileno(self) -> int:
        if self._socket is None:
            raise HilPeerError(f"{self}: not connected")
        return self._socket.fileno()

    # ------------------------------------------------------------ sending
    def _send(self, message) -> None:
        if self._socket is None:
            raise HilPeerError(f"{self}: not connected")
        data = message.pack(self._mav)
        deadline = time.monotonic() + 5.0
        while data:
            try:
                sent = self._socket.send(data)
            except BlockingIOError:
                if time.monotonic() > deadline:
                    raise HilPeerError(f"{self}: PX4 does not read its link (send blocked 5 s)") from None
                select.select([], [self._socket], [], 0.5)
                continue
            except OSError as error:
                raise HilPeerError(f"{self}: connection lost while sending: {error}") from error
            data = data[sent:]

    def send_heartbeat(self) -> None:
        self._send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GENERIC, mavlink.MAV_AUTOPILOT_INVALID, 0, 0,
                                                     mavlink.MAV_STATE_ACTIVE, 3))

    def send_sensor(self, time_usec: int, accel_frd, gyro_frd, mag_frd=None, baro=None) -> None:
        """HIL_SENSOR id 0 (the lockstep IMU); mag and baro fields flagged only when given. Units: module docstring."""
        fields = ACCEL_FIELDS | GYRO_FIELDS
        mag = (0.0, 0.0, 0.0) if mag_frd is None else mag_frd
        if mag_frd is not None:
            fields |= MAG_FIELDS
        pressure_hpa, altitude, temperature = (0.0, 0.0, 0.0) if baro is None else (
            baro.pressure_pa / 100.0, baro.altitude_m, baro.temperature_c)
        if baro is not None:
            fields |= BARO_FIELDS
        self._send(mavlink.MAVLink_hil_sensor_message(
            int(time_usec), *map(float, accel_frd), *map(float, gyro_frd), *map(float, mag), pressure_hpa, 0.0,
            altitude, temperature, fields, 0))
        self.sent_time_usec = max(self.sent_time_usec, int(time_usec))

    def send_gps(self, time_usec: int, gps) -> None:
        vn, ve, vd = (float(v) for v in gps.velocity_ned)
        ground = math.hypot(vn, ve)
        cog = int(round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0)) % 36000 if ground > 0.1 else 65535
        self._send(mavlink.MAVLink_hil_gps_message(
            int(time_usec), 3, int(round(gps.latitude_deg * 1e7)), int(round(gps.longitude_deg * 1e7)),
            int(round(gps.altitude_m * 1000.0)), 30, 40, int(round(ground * 100.0)), int(round(vn * 100.0)),
            int(round(ve * 100.0)), int(round(vd * 100.0)), cog, 12, 0, 0))

    def send_state(self, time_usec: int, state) -> None:
        """HIL_STATE_QUATERNION of a sensor_models.TrueState (the noise-free ground truth); MAVLink's integer
        fields rounded: lat/lon degE7, alt mm, velocity cm/s NED, acceleration (the specific force, FRD) mG."""
        vn, ve, vd = (float(v) for v in state.velocity_ned)
        mg = [int(round(a / 9.80665 * 1000.0)) for a in state.accel_frd]
        self._send(mavlink.MAVLink_hil_state_quaternion_message(
            int(time_usec), [float(q) for q in state.quaternion_ned_frd], *map(float, state.rates_frd),
            int(round(state.latitude_deg * 1e7)), int(round(state.longitude_deg * 1e7)),
            int(round(state.altitude_m * 1e3)), int(round(vn * 100)), int(round(ve * 100)), int(round(vd * 100)),
            0, 0, *mg))

    # ------------------------------------------------------------ receiving
    def read(self) -> None:
        """Parse what has arrived; keep the valid actuator answers. HilPeerError when PX4 closed the link."""
        if self._socket is None:
            raise HilPeerError(f"{self}: not connected")
        while True:
            try:
                data = self._socket.recv(_RECEIVE_BYTES)
            except BlockingIOError:
                return
            except OSError as error:
                raise HilPeerError(f"{self}: connection lost: {error}") from error
            if not data:
                raise HilPeerError(f"{self}: PX4 closed the connection")
            for message in self._parse(data):
                self._take(message)

    def _parse(self, data: bytes) -> list:
        try:
            messages = self._mav.parse_buffer(data) or []
        except mavlink.MAVError:
            self.stats.garbage_bytes += len(data)
            return []
        good = []
        for message in messages:
            if message.get_type() == "BAD_DATA":
                self.stats.garbage_bytes += len(message.get_msgbuf())
            else:
                good.append(message)
        return good

    def _take(self, message) -> None:
        kind = message.get_type()
        if kind == "HEARTBEAT":
            self.stats.heartbeats += 1
        elif kind == "HIL_ACTUATOR_CONTROLS":
            controls = np.array(message.controls, dtype=float)
            if (message.time_usec > self.sent_time_usec or not np.all(np.isfinite(controls))
                    or np.any(np.abs(controls) > 1.0)):
                self.stats.lies += 1
                return
            self._pending.append(Answer(int(message.time_usec), controls, bool(message.mode & ARMED_FLAG),
                                        bool(message.flags & 1), 0.0))

    def answer_for(self, time_usec: int) -> Answer | None:
        """The newest pending answer stamped >= time_usec (older ones are counted stale and dropped)."""
        found = None
        for answer in self._pending:
            if answer.time_usec >= time_usec:
                found = answer
            else:
                self.stats.stale_answers += 1
        self._pending.clear()
        return found

    def close(self) -> None:
        for sock in (self._socket, self._server):
            if sock is not None:
                sock.close()
        self._socket = None


class HilLockstep:
    """Three (or N) links in lockstep: `exchange(t)` returns only once every instance has answered the sensors stamped
    t."""

    def __init__(self, links: list[HilLink], answer_timeout_s: float, late_after_s: float,
                 boot_wait_s: float = 0.004) -> None:
        self.links = links
        self.answer_timeout_s = float(answer_timeout_s)
        self.late_after_s = float(late_after_s)
        self.boot_wait_s = float(boot_wait_s)
        self.exchanges = 0
        self.late_exchanges = 0      # exchanges at which at least one instance answered late
        self.latest: list[Answer | None] = [None] * len(links)

    def connect(self, timeout_s: float) -> None:
        """Accept every instance (in order), then send each a heartbeat."""
        deadline = time.monotonic() + timeout_s
        for link in self.links:
            link.accept(max(0.001, deadline - time.monotonic()))
            link.send_heartbeat()

    @property
    def booted(self) -> bool:
        return all(link.answered_once for link in self.links)

    def exchange(self, time_usec: int) -> list[Answer | None]:
        """Wait for the answers to the sensors stamped time_usec (already sent on every link).

        Returns one Answer per link (None for a booting instance that has not answered yet); raises
        HilPeerError naming every instance that closed its link or stayed silent past answer_timeout_s."""
        start = time.monotonic()
        answers: list[Answer | None] = [None] * len(self.links)
        waiting = set(range(len(self.links)))
        while waiting:
            now = time.monotonic()
            elapsed = now - start
            booting = {i for i in waiting if not self.links[i].answered_once}
            if booting == waiting and elapsed >= self.boot_wait_s:
                break  # only booting instances left: PX4's start-up needs the clock to move on
            if elapsed >= self.answer_timeout_s:
                names = ", ".join(str(self.links[i]) for i in sorted(waiting - booting))
                raise HilPeerError(f"{names}: no HIL_ACTUATOR_CONTROLS for the sensors at t = {time_usec} us "
                                   f"within {self.answer_timeout_s:g} s (dead or too slow)")
            limit = self.boot_wait_s if booting == waiting else self.answer_timeout_s
            ready, _, _ = select.select([self.links[i] for i in waiting], [], [], max(0.0, limit - elapsed))
            for link in ready:
                link.read()  # raises for a closed link, naming it
            for i in list(waiting):
                answer = self.links[i].answer_for(time_usec)
                if answer is not None:
                    wait = time.monotonic() - start
                    answers[i] = Answer(answer.time_usec, answer.controls, answer.armed, answer.lockstep, wait)
                    stats = self.links[i].stats
                    stats.answers += 1
                    stats.worst_wait_s = max(stats.worst_wait_s, wait)
                    stats.late_answers += wait > self.late_after_s
                    self.links[i].answered_once = True
                    waiting.discard(i)
        self.exchanges += 1
        self.late_exchanges += any(a is not None and a.wait_s > self.late_after_s for a in answers)
        self.latest = [a if a is not None else previous for a, previous in zip(answers, self.latest)]
        return answers

    @property
    def late_share(self) -> float:
        return self.late_exchanges / self.exchanges if self.exchanges else 0.0

    def close(self) -> None:
        for link in self.links:
            link.close()

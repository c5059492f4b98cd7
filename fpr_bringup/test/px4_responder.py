"""A fake PX4 autopilot speaking MAVLink 2 over UDP, for the bridge's tests and benchmark.

A test-support module, not installed: run it as ``python fpr_bringup/test/px4_responder.py --connect
udpout:127.0.0.1:PORT --record F.jsonl`` (see --help), or from a test through `ResponderProcess`
(importable as `px4_responder`: the root conftest.py puts fpr_bringup/test on sys.path). It is built
on pymavlink's mavutil, not on the bridge's own link code, so a bug there cannot hide behind the same bug here.

What it does, modelled on PX4 (see fpr_bringup.mavlink's modules for the sources):
- HEARTBEAT (MAV_TYPE_QUADROTOR, MAV_AUTOPILOT_PX4) with base_mode CUSTOM_MODE_ENABLED and
  SAFETY_ARMED when armed, custom_mode = its PX4 main/sub mode; it starts in AUTO_LOITER.
- COMMAND_LONG addressed to its system id answered with COMMAND_ACK: ARM_DISARM (400),
  DO_SET_MODE (176; OFFBOARD only if setpoints arrived within the last 0.5 s and have streamed
  for more than 1 s, else MAV_RESULT_TEMPORARILY_REJECTED like PX4's commander), NAV_LAND (21,
  goes to AUTO_LAND), SET_MESSAGE_INTERVAL (511, below); anything else MAV_RESULT_UNSUPPORTED.
  Fault injection: --deny NAME answers --deny-result (MAV_RESULT_DENIED by default), only the
  first --deny-count times if given, with a STATUSTEXT --deny-reason (with PX4's trailing tab) if
  given: before the COMMAND_ACK, or --deny-reason-delay seconds after it; --drop-ack NAME never
  answers; --delay-ack NAME answers --ack-delay seconds late. NAME message_interval is
  SET_MESSAGE_INTERVAL.
- With --land-disarm-after S it disarms S seconds into AUTO_LAND and then reports the mode it was
  in before the landing again (PX4 reports OFFBOARD after a failsafe landing and disarm).
- SET_ATTITUDE_TARGET for its system id (or broadcast 0) counts as offboard signal; it leaves
  OFFBOARD for AUTO_LOITER when the signal stops for --offboard-loss-s (PX4's COM_OF_LOSS_T),
  or for POSCTL --drop-offboard-after seconds after entering it (fault injection).
- Streams ATTITUDE_QUATERNION, LOCAL_POSITION_NED (and ODOMETRY with --odometry) at
  --telemetry-rate, SYS_STATUS at 1 Hz, from a fixed NED/FRD pose given on the command line; with
  --px4-streams also PX4's other onboard-link streams (PX4_EXTRA_STREAMS, zero-filled, about
  400 messages/s). SET_MESSAGE_INTERVAL sets a stream's interval (us; -1 stops it, 0 restores its
  default) and is answered ACCEPTED, or FAILED for HEARTBEAT and messages it does not stream, as
  PX4's mavlink_receiver.cpp set_message_interval does.
- With --signing-key every packet it sends is signed and unsigned or wrongly signed ones are dropped.
- While the --silent-file exists it sends nothing and drops what it receives (a dead link).

Every event is one JSON line in the --record file (flushed per line, so a test can read it while
the responder runs): start, heartbeat_in, setpoint, setpoint_ignored, command, mode, stream, silent,
resumed, exit.
``t`` is time.monotonic(), which on Linux is one clock for every process of the machine.
The process ends by itself after --duration seconds, or on SIGTERM/SIGINT.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

# PX4 modes as (main, sub) (px4_custom_mode.h) and MAV_RESULT values (common.xml). The
# responder spells them out instead of importing the bridge's tables, to stay independent.
MODE_POSCTL = (3, 0)
MODE_AUTO_LOITER = (4, 3)
MODE_AUTO_LAND = (4, 6)
MODE_OFFBOARD = (6, 0)
RESULT_ACCEPTED, RESULT_TEMPORARILY_REJECTED, RESULT_DENIED, RESULT_UNSUPPORTED, RESULT_FAILED = 0, 1, 2, 3, 4
DENIABLE = ("arm", "disarm", "offboard", "hold", "set_mode", "land", "message_interval")
# Streams of PX4's onboard MAVLink mode that the bridge does not use (mavlink_main.cpp
# configure_streams_to_default, MAVLINK_MODE_ONBOARD), name -> rate in Hz.
PX4_EXTRA_STREAMS = {"ATTITUDE": 100.0, "HIGHRES_IMU": 100.0, "ATTITUDE_TARGET": 50.0,
                     "POSITION_TARGET_LOCAL_NED": 50.0, "GLOBAL_POSITION_INT": 50.0, "VFR_HUD": 10.0,
                     "ALTITUDE": 10.0, "SERVO_OUTPUT_RAW": 10.0, "TIMESYNC": 10.0, "EXTENDED_SYS_STATE": 5.0,
                     "SYSTEM_TIME": 1.0, "VIBRATION": 1.0}

OFFBOARD_SIGNAL_MIN_S = 1.0  # PX4 enables offboard only after more than 1 s of stream
STREAM_GAP_S = 0.5  # a setpoint this recent counts as "the stream is on"; a longer gap restarts its duration


def _floats(text: str, count: int, name: str) -> tuple[float, ...]:
    values = tuple(float(part) for part in text.split(","))
    if len(values) != count:
        raise argparse.ArgumentTypeError(f"{name} needs {count} comma-separated numbers, got {text!r}")
    return values


def _parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="px4_responder.py", description=__doc__.splitlines()[0])
    parser.add_argument("--connect", default="udpout:127.0.0.1:14540",
                        help="pymavlink connection: udpout:HOST:PORT sends to a bridge that listens (default, like "
                             "PX4 SITL's offboard link), udpin:HOST:PORT waits for the bridge")
    parser.add_argument("--system-id", type=int, default=1)
    parser.add_argument("--component-id", type=int, default=1)
    parser.add_argument("--record", type=Path, required=True, help="JSON-lines event file")
    parser.add_argument("--duration", type=float, default=60.0, help="exit after this many seconds")
    parser.add_argument("--signing-key", default="", help="64 hex digits: sign everything, require signed input")
    parser.add_argument("--deny", action="append", default=[], choices=DENIABLE,
                        help="answer this command with --deny-result (repeatable)")
    parser.add_argument("--deny-result", type=int, default=RESULT_DENIED,
                        help="the MAV_RESULT of a denied command (1 = TEMPORARILY_REJECTED, 2 = DENIED, 4 = FAILED)")
    parser.add_argument("--deny-count", type=int, default=None,
                        help="deny only the first this many --deny commands, then execute them")
    parser.add_argument("--deny-reason", default="", help="STATUSTEXT sent with a denial")
    parser.add_argument("--deny-reason-delay", type=float, default=0.0,
                        help="send the --deny-reason this long after the COMMAND_ACK (0: just before it)")
    parser.add_argument("--drop-ack", action="append", default=[], choices=DENIABLE,
                        help="never answer this command (repeatable)")
    parser.add_argument("--delay-ack", action="append", default=[], choices=DENIABLE,
                        help="answer this command --ack-delay seconds late (repeatable)")
    parser.add_argument("--ack-delay", type=float, default=1.0, help="delay of the --delay-ack answers")
    parser.add_argument("--land-disarm-after", type=float, default=None,
                        help="disarm this long into AUTO_LAND, then report the mode from before the landing")
    parser.add_argument("--px4-streams", action="store_true", help="also stream PX4_EXTRA_STREAMS")
    parser.add_argument("--drop-offboard-after", type=float, default=None,
                        help="leave OFFBOARD for POSCTL this many seconds after entering it")
    parser.add_argument("--offboard-loss-s", type=float, default=1.0, help="PX4 COM_OF_LOSS_T")
    parser.add_argument("--stream-gap-s", type=float, default=STREAM_GAP_S,
                        help="a setpoint this recent keeps the stream on (a longer gap restarts its duration); more "
                             "for a bridge paced by a simulation slower than this wall-clock fake")
    parser.add_argument("--silent-file", type=Path, default=None, help="while this file exists, the link is dead")
    parser.add_argument("--heartbeat-rate", type=float, default=1.0)
    parser.add_argument("--telemetry-rate", type=float, default=30.0)
    parser.add_argument("--odometry", action="store_true", help="also stream ODOMETRY")
    parser.add_argument("--position-ned", type=lambda t: _floats(t, 3, "--position-ned"), default=(0.0, 0.0, 0.0))
    parser.add_argument("--velocity-ned", type=lambda t: _floats(t, 3, "--velocity-ned"), default=(0.0, 0.0, 0.0))
    parser.add_argument("--quat-ned-frd", type=lambda t: _floats(t, 4, "--quat-ned-frd"), default=(1.0, 0.0, 0.0, 0.0))
    parser.add_argument("--rates-frd", type=lambda t: _floats(t, 3, "--rates-frd"), default=(0.0, 0.0, 0.0))
    parser.add_argument("--battery", type=lambda t: _floats(t, 3, "--battery"), default=(15.8, 7.5, 0.8),
                        help="voltage V, current A, remaining fraction")
    return parser.parse_args(argv)


def _rotate(q: tuple[float, ...], vector: tuple[float, ...], inverse: bool = False) -> tuple[float, float, float]:
    """v' = R(q) v (or R(q)^T v), q = (w, x, y, z) unit."""
    w, x, y, z = q
    if inverse:
        x, y, z = -x, -y, -z
    vx, vy, vz = vector
    # v' = v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    return (vx + 2 * (w * cx + y * cz - z * cy),
            vy + 2 * (w * cy + z * cx - x * cz),
            vz + 2 * (w * cz + x * cy - y * cx))


def _zero_message(message_class):
    """A message of `message_class` with every field zero (arrays of zeros, empty strings)."""
    values = []
    for name, kind in zip(message_class.fieldnames, message_class.fieldtypes, strict=True):
        length = message_class.array_lengths[message_class.ordered_fieldnames.index(name)]
        values.append(b"" if kind == "char" else [0] * length if length else 0)
    return message_class(*values)


class FakePx4:
    """The responder's state machine around one pymavlink connection."""

    def __init__(self, args: argparse.Namespace, connection, mavlink) -> None:
        self.args = args
        self.conn = connection
        self.mavlink = mavlink
        self.started = time.monotonic()
        self.record_file = open(args.record, "a", buffering=1, encoding="utf-8")
        self.armed = False
        self.mode = MODE_AUTO_LOITER
        self.offboard_since: float | None = None
        self.last_setpoint: float | None = None
        self.stream_since: float | None = None
        self.counters = {"setpoints": 0, "setpoints_ignored": 0, "commands": 0, "signature_rejected": 0, "bad_data": 0,
                         "extra_messages_sent": 0}
        self.next_heartbeat = self.started
        self.mode_before_land = self.mode
        self.land_since: float | None = None
        self.denials = 0
        self.scheduled: list[tuple[float, object]] = []  # (when, message) to send later
        # message id -> [period s or None (stopped), next due, name, default period]
        telemetry_period = 1.0 / args.telemetry_rate
        names = {"ATTITUDE_QUATERNION": telemetry_period, "LOCAL_POSITION_NED": telemetry_period, "SYS_STATUS": 1.0,
                 **({"ODOMETRY": telemetry_period} if args.odometry else {}),
                 **({name: 1.0 / rate for name, rate in PX4_EXTRA_STREAMS.items()} if args.px4_streams else {})}
        self.streams = {getattr(mavlink, f"MAVLINK_MSG_ID_{name}"): [period, self.started, name, period]
                        for name, period in names.items()}

    def record(self, event: str, **fields) -> None:
        self.record_file.write(json.dumps({"t": time.monotonic(), "event": event, **fields}) + "\n")

    def silent(self) -> bool:
        return self.args.silent_file is not None and self.args.silent_file.exists()

    def time_boot_ms(self, now: float) -> int:
        return int(1000 * (now - self.started)) & 0xFFFFFFFF

    def set_mode(self, mode: tuple[int, int], reason: str) -> None:
        if mode != self.mode:
            if mode == MODE_AUTO_LAND:
                self.mode_before_land, self.land_since = self.mode, time.monotonic()
            self.mode = mode
            self.offboard_since = time.monotonic() if mode == MODE_OFFBOARD else None
            self.record("mode", main=mode[0], sub=mode[1], reason=reason)

    # -- input --
    def handle(self, message, now: float) -> None:
        kind = message.get_type()
        if kind == "BAD_DATA":
            key = "signature_rejected" if getattr(message, "reason", "") == "Invalid signature" else "bad_data"
            self.counters[key] += 1
        elif kind == "HEARTBEAT":
            self.record("heartbeat_in", src_system=message.get_srcSystem(), src_component=message.get_srcComponent(),
                        type=message.type, autopilot=message.autopilot, signed=bool(message.get_signed()))
        elif kind == "SET_ATTITUDE_TARGET":
            self.handle_setpoint(message, now)
        elif kind == "COMMAND_LONG":
            self.handle_command(message)

    def handle_setpoint(self, message, now: float) -> None:
        fields = dict(q=list(message.q), thrust=message.thrust, type_mask=message.type_mask,
                      rates=[message.body_roll_rate, message.body_pitch_rate, message.body_yaw_rate],
                      target_system=message.target_system, target_component=message.target_component,
                      src_system=message.get_srcSystem(), time_boot_ms=message.time_boot_ms)
        if message.target_system not in (0, self.args.system_id):
            self.counters["setpoints_ignored"] += 1
            self.record("setpoint_ignored", **fields)
            return
        if self.last_setpoint is None or now - self.last_setpoint > self.args.stream_gap_s:
            self.stream_since = now
        self.last_setpoint = now
        self.counters["setpoints"] += 1
        self.record("setpoint", **fields)

    def handle_command(self, message) -> None:
        if message.target_system != self.args.system_id or message.target_component not in (0, self.args.component_id):
            return
        self.counters["commands"] += 1
        params = [message.param1, message.param2, message.param3, message.param4,
                  message.param5, message.param6, message.param7]
        name = self.command_name(message.command, params)
        now = time.monotonic()
        deny = name in self.args.deny or (message.command == 176 and "set_mode" in self.args.deny)
        if deny and self.args.deny_count is not None:
            deny = self.denials < self.args.deny_count
        if name in self.args.drop_ack:
            result = None
        elif deny:
            self.denials += 1
            result = self.args.deny_result
            if self.args.deny_reason:
                reason = self.conn.mav.statustext_encode(self.mavlink.MAV_SEVERITY_CRITICAL,
                                                         (self.args.deny_reason + "\t").encode())
                self.send_at(now + self.args.deny_reason_delay if self.args.deny_reason_delay > 0 else None, reason)
        else:
            result = self.execute(message.command, params)
        if result is not None:
            ack = self.conn.mav.command_ack_encode(message.command, result, 0, 0, message.get_srcSystem(),
                                                   message.get_srcComponent())
            self.send_at(now + self.args.ack_delay if name in self.args.delay_ack else None, ack)
        self.record("command", command=message.command, params=[None if math.isnan(p) else p for p in params],
                    confirmation=message.confirmation, result=result, src_system=message.get_srcSystem(),
                    armed=self.armed, main=self.mode[0], sub=self.mode[1])

    def send_at(self, when: float | None, message) -> None:
        """Send `message` now (when None) or at `when` (periodic sends it, in order)."""
        if when is None:
            self.conn.mav.send(message)
        else:
            self.scheduled.append((when, message))

    @staticmethod
    def command_name(command: int, params: list[float]) -> str:
        """The DENIABLE name of a COMMAND_LONG ('' for the others)."""
        if command == 400:
            return "arm" if params[0] >= 0.5 else "disarm"
        if command == 176:
            return {MODE_OFFBOARD: "offboard", MODE_AUTO_LOITER: "hold"}.get((int(params[1]), int(params[2])),
                                                                             "set_mode")
        return {21: "land", 511: "message_interval"}.get(command, "")

    def execute(self, command: int, params: list[float]) -> int:
        if command == 400:  # MAV_CMD_COMPONENT_ARM_DISARM
            self.armed = params[0] >= 0.5
            return RESULT_ACCEPTED
        if command == 176:  # MAV_CMD_DO_SET_MODE: param1 base mode flags, param2 main, param3 sub
            if not int(params[0]) & 1:
                return RESULT_DENIED
            mode = (int(params[1]), int(params[2]))
            if mode == MODE_OFFBOARD and not self.offboard_signal_ok():
                return RESULT_TEMPORARILY_REJECTED
            self.set_mode(mode, "DO_SET_MODE")
            return RESULT_ACCEPTED
        if command == 21:  # MAV_CMD_NAV_LAND
            self.set_mode(MODE_AUTO_LAND, "NAV_LAND")
            return RESULT_ACCEPTED
        if command == 511:  # MAV_CMD_SET_MESSAGE_INTERVAL: param1 message id, param2 interval us
            return self.set_message_interval(int(round(params[0])), params[1])
        return RESULT_UNSUPPORTED

    def set_message_interval(self, message_id: int, interval_us: float) -> int:
        stream = self.streams.get(message_id)
        if stream is None:
            return RESULT_FAILED  # HEARTBEAT, or a message without a stream
        stream[0] = None if interval_us < 0 else stream[3] if interval_us == 0 else interval_us / 1e6
        self.record("stream", message_id=message_id, name=stream[2], period_s=stream[0])
        return RESULT_ACCEPTED

    def offboard_signal_ok(self) -> bool:
        now = time.monotonic()
        return (self.last_setpoint is not None and now - self.last_setpoint <= self.args.stream_gap_s
                and now - self.stream_since > OFFBOARD_SIGNAL_MIN_S)

    # -- periodic --
    def periodic(self, now: float) -> None:
        if (self.mode == MODE_AUTO_LAND and self.armed and self.args.land_disarm_after is not None
                and now - self.land_since >= self.args.land_disarm_after):
            self.armed = False
            self.set_mode(self.mode_before_land, "landed and disarmed: back to the mode before the landing")
        if self.mode == MODE_OFFBOARD:
            if self.last_setpoint is None or now - self.last_setpoint > self.args.offboard_loss_s:
                self.set_mode(MODE_AUTO_LOITER, "offboard signal lost")
            elif (self.args.drop_offboard_after is not None
                  and now - self.offboard_since >= self.args.drop_offboard_after):
                self.set_mode(MODE_POSCTL, "fault injection: dropped out of offboard")
        mav, mavlink = self.conn.mav, self.mavlink
        due = [item for item in self.scheduled if item[0] <= now]
        for item in due:
            self.scheduled.remove(item)
            mav.send(item[1])
        if now >= self.next_heartbeat:
            self.next_heartbeat = now + 1.0 / self.args.heartbeat_rate
            armed_flag = mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0
            base_mode = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | armed_flag
            custom_mode = self.mode[0] << 16 | self.mode[1] << 24
            state = mavlink.MAV_STATE_ACTIVE if self.armed else mavlink.MAV_STATE_STANDBY
            mav.send(mav.heartbeat_encode(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
                                          base_mode, custom_mode, state))
        for stream in self.streams.values():
            period, due, name, _ = stream
            if period is not None and now >= due:
                stream[1] = max(due + period, now - period)
                mav.send(self.stream_message(name, now))

    def stream_message(self, name: str, now: float):
        """The next message of stream `name`: the configured pose and battery, or zeros for the others."""
        mav, mavlink = self.conn.mav, self.mavlink
        boot_ms = self.time_boot_ms(now)
        q, rates = self.args.quat_ned_frd, self.args.rates_frd
        position, velocity = self.args.position_ned, self.args.velocity_ned
        if name == "ATTITUDE_QUATERNION":
            return mav.attitude_quaternion_encode(boot_ms, *q, *rates)
        if name == "LOCAL_POSITION_NED":
            return mav.local_position_ned_encode(boot_ms, *position, *velocity)
        if name == "ODOMETRY":
            velocity_body = _rotate(q, velocity, inverse=True)
            return mav.odometry_encode(boot_ms * 1000, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_BODY_FRD,
                                       *position, q, *velocity_body, *rates, [math.nan] * 21, [math.nan] * 21)
        if name == "SYS_STATUS":
            volts, amps, remaining = self.args.battery
            return mav.sys_status_encode(0, 0, 0, 0, int(volts * 1000), int(amps * 100), int(remaining * 100),
                                         0, 0, 0, 0, 0, 0)
        self.counters["extra_messages_sent"] += 1
        return _zero_message(getattr(mavlink, f"MAVLink_{name.lower()}_message"))

    def close(self) -> None:
        self.record("exit", counters=self.counters)
        self.record_file.close()


def run(argv: list[str] | None = None) -> int:
    """Entry point: run the fake autopilot until --duration or a termination signal."""
    args = _parse_args(argv)
    os.environ["MAVLINK20"] = "1"  # mavutil picks the MAVLink 2 dialects only with this set
    from pymavlink import mavutil
    mavutil.set_dialect("common")
    connection = mavutil.mavlink_connection(args.connect, source_system=args.system_id,
                                            source_component=args.component_id, dialect="common")
    if args.signing_key:
        connection.setup_signing(bytes.fromhex(args.signing_key), sign_outgoing=True,
                                 allow_unsigned_callback=lambda _mav, _message_id: False)
    px4 = FakePx4(args, connection, mavutil.mavlink)
    stop = []
    for signal_number in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signal_number, lambda *_: stop.append(True))
    px4.record("start", system_id=args.system_id, connect=args.connect, signing=bool(args.signing_key))
    end = px4.started + args.duration
    was_silent = False
    try:
        while not stop and time.monotonic() < end:
            readable, _, _ = select.select([connection.port], [], [], 0.002)
            now = time.monotonic()
            silent = px4.silent()
            if silent != was_silent:  # the test waits for this record before it relies on the silence
                px4.record("silent" if silent else "resumed")
                was_silent = silent
            if readable:
                while (message := connection.recv_msg()) is not None:
                    if not silent:
                        px4.handle(message, now)
            if not silent:
                px4.periodic(now)
    finally:
        px4.close()
        connection.close()
    return 0


class ResponderProcess:
    """One responder in its own process, for tests and benchmarks. Use as a context manager (or
    call stop()): the process is always ended. Files live next to `record_path`."""

    def __init__(self, bridge_port: int, record_path: Path, *, system_id: int = 1, duration_s: float = 60.0,
                 extra_args: tuple[str, ...] = (), host: str = "127.0.0.1") -> None:
        self.record_path = Path(record_path)
        self.silent_path = self.record_path.with_suffix(".silent")
        self.log_path = self.record_path.with_suffix(".log")
        self.system_id = system_id
        self.command = [sys.executable, str(Path(__file__).resolve()), "--connect", f"udpout:{host}:{bridge_port}",
                        "--system-id", str(system_id), "--record", str(self.record_path),
                        "--duration", str(duration_s), "--silent-file", str(self.silent_path), *extra_args]
        self.process: subprocess.Popen | None = None

    def start(self, ready_timeout_s: float = 10.0) -> ResponderProcess:
        """Start it and wait until it has opened its socket (its 'start' record)."""
        with open(self.log_path, "wb") as log:
            self.process = subprocess.Popen(self.command, stdout=log, stderr=subprocess.STDOUT)
        deadline = time.monotonic() + ready_timeout_s
        while not self.records("start"):
            if self.process.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise RuntimeError(f"px4_responder did not start: {self.log_path.read_text(errors='replace')}")
            time.sleep(0.02)
        return self

    def records(self, event: str | None = None) -> list[dict]:
        """Events recorded so far (a half-written last line is skipped)."""
        if not self.record_path.exists():
            return []
        events = []
        for line in self.record_path.read_text(encoding="utf-8").splitlines():
            try:
                item = json.loads(line)
            except json.JSONDecodeError:
                continue
            if event is None or item["event"] == event:
                events.append(item)
        return events

    def go_silent(self, timeout: float = 5.0) -> None:
        """Kill the link and return once the responder has gone quiet (its 'silent' record), not before."""
        count = len(self.records("silent"))
        self.silent_path.touch()
        deadline = time.monotonic() + timeout
        while len(self.records("silent")) == count:
            if time.monotonic() > deadline:
                raise RuntimeError("px4_responder did not go silent")
            time.sleep(0.005)

    def resume(self) -> None:
        self.silent_path.unlink(missing_ok=True)

    def kill(self) -> None:
        """End it at once, like a crashed autopilot (no exit record)."""
        if self.process is not None and self.process.poll() is None:
            self.process.kill()
            self.process.wait(timeout=5.0)

    def stop(self) -> None:
        if self.process is not None and self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self.kill()
        self.silent_path.unlink(missing_ok=True)

    def __enter__(self) -> ResponderProcess:
        return self.start() if self.process is None else self

    def __exit__(self, *_exc) -> None:
        self.stop()


if __name__ == "__main__":
    sys.exit(run())

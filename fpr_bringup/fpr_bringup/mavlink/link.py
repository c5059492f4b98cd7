"""A non-blocking MAVLink 2 UDP link to one vehicle (source filter, signing, heartbeats, counters), PX4 constants.

Facts relied on (MAVLink common.xml and PX4 sources, see also the modules of fpr_bringup.mavlink):
- PX4 reports its flight mode in HEARTBEAT.custom_mode as the union px4_custom_mode
  (src/modules/commander/px4_custom_mode.h): main mode in bits 16-23, sub mode in bits 24-31.
  Main modes 1 MANUAL, 2 ALTCTL, 3 POSCTL, 4 AUTO, 5 ACRO, 6 OFFBOARD, 7 STABILIZED,
  8 RATTITUDE_LEGACY, 9 SIMPLE, 10 TERMINATION, 11 ALTITUDE_CRUISE; AUTO sub modes 1 READY,
  2 TAKEOFF, 3 LOITER, 4 MISSION, 5 RTL, 6 LAND, 7 reserved (was RTGS), 8 FOLLOW_TARGET,
  9 PRECLAND, 10 VTOL_TAKEOFF, 11-18 EXTERNAL1-8; POSCTL sub modes 0 POSCTL, 1 ORBIT, 2 SLOW.
- HEARTBEAT.base_mode: MAV_MODE_FLAG_SAFETY_ARMED (128) = armed, MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
  (1) = custom_mode is meaningful.
- MAV_CMD_COMPONENT_ARM_DISARM (400): param1 1 arm / 0 disarm, param2 21196 forces it.
- MAVLink 2 signing: a 32-byte secret key, SHA-256 based signature on every packet. pymavlink
  checks it in MAVLink.decode; with a key set, a packet whose signature is missing or wrong
  is accepted only if `signing.allow_unsigned_callback` returns True. Here it always returns
  False and counts the packet, so unsigned and wrongly signed traffic is dropped.

Connection strings (the pymavlink spellings, UDP only):
- ``udpin:HOST:PORT``: bind HOST:PORT and reply to the address the vehicle's accepted packets
  come from. This is what MAVSDK/MAVROS do against PX4 SITL, whose offboard link of instance
  i sends to UDP port 14540 + i (ROMFS px4-rc.mavlink: ``mavlink start -u 14580+i ... -m onboard
  -o 14540+i``). PORT 0 binds a free port chosen by the OS (tests).
- ``udpout:HOST:PORT``: send to HOST:PORT from an OS-chosen local port (e.g. straight to
  PX4's local port 14580 + i, or to a vehicle on a radio bridge).

The peer address of a ``udpin`` link is learnt only from packets that passed the source-id and
signing checks, so traffic from another system cannot redirect the link.

Parsing: a UDP datagram carries whole MAVLink frames (PX4's mavlink_main.cpp sends its buffer of
complete messages per sendto), so each datagram is parsed on its own. A frame start that fails
(bytes left in pymavlink's parser at the end of the datagram: a short or truncated frame, or a
stray 0xFD/0xFE byte whose false header claims more bytes than follow; or a false frame that
fails its CRC or header check) is not trusted: the datagram is scanned again from one byte past
that start, so a valid frame behind a stray magic byte is still found. The bytes dropped that way
are garbage: counted (`garbage_datagrams`, `garbage_bytes`) and dropped with the parser state, so
they cannot swallow the valid frames of the next datagrams, as a stream parser would. Bytes that
are no frame start at all (no magic byte) are pymavlink's "Bad prefix" BAD_DATA, counted in
`bad_data`; a frame with a wrong signature is a whole frame, dropped and counted in
`rejected_signature`.
"""
from __future__ import annotations

import errno
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink2

# --- PX4 custom modes (px4_custom_mode.h) -------------------------------------------------------
PX4_MAIN_MODE_POSCTL = 3
PX4_MAIN_MODE_AUTO = 4
PX4_MAIN_MODE_OFFBOARD = 6
PX4_SUB_MODE_AUTO_LOITER = 3

_PX4_MAIN_MODE_NAMES = {
    1: "MANUAL", 2: "ALTCTL", 3: "POSCTL", 4: "AUTO", 5: "ACRO", 6: "OFFBOARD", 7: "STABILIZED",
    8: "RATTITUDE_LEGACY", 9: "SIMPLE", 10: "TERMINATION", 11: "ALTITUDE_CRUISE",
}
_PX4_AUTO_SUB_MODE_NAMES = {
    1: "READY", 2: "TAKEOFF", 3: "LOITER", 4: "MISSION", 5: "RTL", 6: "LAND", 7: "RTGS",
    8: "FOLLOW_TARGET", 9: "PRECLAND", 10: "VTOL_TAKEOFF",
    **{10 + n: f"EXTERNAL{n}" for n in range(1, 9)},
}
_PX4_POSCTL_SUB_MODE_NAMES = {1: "ORBIT", 2: "SLOW"}

FORCE_ARM_DISARM_MAGIC = 21196.0  # MAV_CMD_COMPONENT_ARM_DISARM param2


def px4_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """HEARTBEAT.custom_mode word of a PX4 main/sub mode."""
    return (int(main_mode) & 0xFF) << 16 | (int(sub_mode) & 0xFF) << 24


def px4_mode_parts(custom_mode: int) -> tuple[int, int]:
    """(main mode, sub mode) of a PX4 HEARTBEAT.custom_mode word."""
    return (int(custom_mode) >> 16) & 0xFF, (int(custom_mode) >> 24) & 0xFF


def px4_flight_mode_name(custom_mode: int) -> str:
    """PX4 flight mode name, e.g. 'OFFBOARD', 'POSCTL', 'AUTO_LOITER', 'AUTO_LAND'."""
    main_mode, sub_mode = px4_mode_parts(custom_mode)
    main_name = _PX4_MAIN_MODE_NAMES.get(main_mode)
    if main_name is None:
        return f"UNKNOWN_MAIN{main_mode}_SUB{sub_mode}"
    if main_mode == PX4_MAIN_MODE_AUTO:
        return f"AUTO_{_PX4_AUTO_SUB_MODE_NAMES.get(sub_mode, f'SUB{sub_mode}')}"
    if main_mode == PX4_MAIN_MODE_POSCTL and sub_mode:
        return f"POSCTL_{_PX4_POSCTL_SUB_MODE_NAMES.get(sub_mode, f'SUB{sub_mode}')}"
    return main_name


def mav_result_name(result: int) -> str:
    """Name of a MAV_RESULT value, e.g. 'MAV_RESULT_DENIED'."""
    entry = mavlink2.enums["MAV_RESULT"].get(int(result))
    return entry.name if entry is not None else f"MAV_RESULT_{int(result)}"



@dataclass(frozen=True)
class VehicleHeartbeat:
    """What a vehicle's HEARTBEAT says: armed, PX4 flight mode name ('UNKNOWN' if not PX4), offboard."""

    armed: bool
    flight_mode: str
    offboard: bool


def read_heartbeat(message: mavlink2.MAVLink_heartbeat_message) -> VehicleHeartbeat:
    """Arming and PX4 mode of a HEARTBEAT; custom_mode counts only from a PX4 with CUSTOM_MODE_ENABLED."""
    is_px4_mode = bool(message.autopilot == mavlink2.MAV_AUTOPILOT_PX4
                       and message.base_mode & mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    return VehicleHeartbeat(
        armed=bool(message.base_mode & mavlink2.MAV_MODE_FLAG_SAFETY_ARMED),
        flight_mode=px4_flight_mode_name(message.custom_mode) if is_px4_mode else "UNKNOWN",
        offboard=is_px4_mode and px4_mode_parts(message.custom_mode)[0] == PX4_MAIN_MODE_OFFBOARD)

# --- connection strings and keys ----------------------------------------------------------------
@dataclass(frozen=True)
class Endpoint:
    """A parsed connection string: 'udpin' binds (host, port), 'udpout' sends to it."""

    mode: str
    host: str
    port: int

    def __str__(self) -> str:
        return f"{self.mode}:{self.host}:{self.port}"


def parse_connection(connection: str) -> Endpoint:
    """Parse 'udpin:HOST:PORT' or 'udpout:HOST:PORT'; ValueError says what is wrong."""
    parts = str(connection).split(":")
    if len(parts) != 3 or parts[0] not in ("udpin", "udpout") or not parts[1]:
        raise ValueError(f"connection {connection!r}: expected 'udpin:HOST:PORT' or 'udpout:HOST:PORT'")
    mode, host, port_text = parts
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"connection {connection!r}: port {port_text!r} is not an integer") from None
    lowest_port = 0 if mode == "udpin" else 1  # port 0 = "any free port" only makes sense to bind
    if not lowest_port <= port <= 65535:
        raise ValueError(f"connection {connection!r}: port must be in {lowest_port}..65535")
    return Endpoint(mode=mode, host=host, port=port)


SIGNING_KEY_BYTES = 32


def load_signing_key(key_hex: str | None = None, key_file: str | Path | None = None) -> bytes | None:
    """The 32-byte MAVLink 2 signing key from 64 hex digits or from a file (64 hex digits or 32 raw
    bytes); None when neither is given (signing off). ValueError names what is wrong."""
    if key_hex and key_file:
        raise ValueError("give signing_key_hex or signing_key_file, not both")
    if key_file:
        raw = Path(key_file).read_bytes()
        if len(raw) == SIGNING_KEY_BYTES:
            return raw
        try:
            key_hex = raw.decode("ascii").strip()
        except UnicodeDecodeError:
            raise ValueError(f"signing_key_file {str(key_file)!r}: expected {SIGNING_KEY_BYTES} raw bytes "
                             f"or {2 * SIGNING_KEY_BYTES} hex digits, got {len(raw)} bytes") from None
        source = f"signing_key_file {str(key_file)!r}"
    else:
        source = "signing_key_hex"
    if not key_hex:
        return None
    text = key_hex.strip()
    try:
        key = bytes.fromhex(text)
    except ValueError:
        raise ValueError(f"{source}: not a hex string") from None
    if len(key) != SIGNING_KEY_BYTES:
        raise ValueError(f"{source}: a MAVLink 2 signing key is {SIGNING_KEY_BYTES} bytes "
                         f"({2 * SIGNING_KEY_BYTES} hex digits), got {len(key)} bytes")
    return key


def signing_timestamp_now() -> int:
    """MAVLink 2 signing timestamp: 10 us units since 2015-01-01 00:00 UTC (the signing spec)."""
    return int((time.time() - 1420070400) * 100_000)


# --- the link -----------------------------------------------------------------------------------
@dataclass
class LinkCounters:
    """What one link saw; read a copy through MavlinkLink.counters()."""

    datagrams_received: int = 0
    messages_accepted: int = 0
    rejected_wrong_source: int = 0  # another system (or component) id than the configured one
    rejected_signature: int = 0  # unsigned or wrongly signed while a key is set
    bad_data: int = 0  # corrupt or undecodable frames (bad CRC, bad prefix bytes, unknown flags)
    garbage_datagrams: int = 0  # datagrams that ended inside a frame (short, truncated or stray bytes)
    garbage_bytes: int = 0  # the bytes those datagrams left unparsed, dropped
    unknown_messages: int = 0  # valid frames of a message the dialect does not define (e.g. EVENT, #410)
    messages_sent: int = 0
    send_skipped_no_peer: int = 0  # udpin link that has not heard its vehicle yet
    send_errors: int = 0  # socket refused the datagram (buffer full, unreachable, ...)


class _DatagramWriter:
    """The 'file' pymavlink writes packed messages into: each write becomes one datagram."""

    def __init__(self, link: MavlinkLink) -> None:
        self._link = link

    def write(self, packet: bytes) -> None:
        self._link._send_datagram(packet)


class MavlinkLink:
    """One UDP socket to one vehicle. Never blocks: `poll` drains what has arrived, `send` is a
    non-blocking sendto. Not thread-safe; the bridge guards each link with its vehicle's lock."""

    MAX_DATAGRAMS_PER_POLL = 256  # bounds one poll so a flooding peer cannot starve the others

    def __init__(self, connection: str, *, expected_system: int, expected_component: int,
                 source_system: int, source_component: int,
                 signing_key: bytes | None = None, signing_link_id: int = 0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.endpoint = parse_connection(connection)
        self._clock = clock
        self.expected_system = int(expected_system)
        self.expected_component = int(expected_component)
        self._counters = LinkCounters()
        self._last_send_time: float | None = None
        self._socket = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._socket.setblocking(False)
            if self.endpoint.mode == "udpin":
                self._socket.bind((self.endpoint.host, self.endpoint.port))
                self._peer: tuple[str, int] | None = None
            else:
                self._peer = (socket.gethostbyname(self.endpoint.host), self.endpoint.port)
        except OSError as error:
            self._socket.close()
            raise OSError(error.errno, f"cannot open {connection}: {error.strerror}") from error
        self.mav = mavlink2.MAVLink(_DatagramWriter(self), srcSystem=source_system, srcComponent=source_component)
        self.mav.robust_parsing = True  # corrupt packets come back as BAD_DATA instead of raising
        self.signing_enabled = signing_key is not None
        if signing_key is not None:
            if len(signing_key) != SIGNING_KEY_BYTES:
                raise ValueError(f"signing key must be {SIGNING_KEY_BYTES} bytes, got {len(signing_key)}")
            self.mav.signing.secret_key = bytes(signing_key)
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = signing_link_id & 0xFF
            self.mav.signing.timestamp = signing_timestamp_now()
            self.mav.signing.allow_unsigned_callback = self._reject_unsigned

    # -- addresses and counters --
    @property
    def local_address(self) -> tuple[str, int]:
        return self._socket.getsockname()

    @property
    def peer_address(self) -> tuple[str, int] | None:
        return self._peer

    def counters(self) -> LinkCounters:
        return LinkCounters(**vars(self._counters))

    def fileno(self) -> int:
        return self._socket.fileno()

    # -- receive --
    def _reject_unsigned(self, _mav: mavlink2.MAVLink, _message_id: int) -> bool:
        self._counters.rejected_signature += 1
        return False

    def poll(self) -> list[mavlink2.MAVLink_message]:
        """Messages that arrived since the last poll and came from the expected system and component."""
        accepted: list[mavlink2.MAVLink_message] = []
        for _ in range(self.MAX_DATAGRAMS_PER_POLL):
            try:
                datagram, sender = self._socket.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as error:
                # Linux reports an ICMP "port unreachable" of an earlier send here; not fatal.
                if error.errno in (errno.ECONNREFUSED, errno.EHOSTUNREACH, errno.ENETUNREACH):
                    continue
                raise
            self._counters.datagrams_received += 1
            from_expected_source = False
            for message in self._parse_datagram(datagram):
                kind = message.get_type()
                if kind == "BAD_DATA":
                    if getattr(message, "reason", "") != "Invalid signature":  # counted by the callback
                        self._counters.bad_data += 1
                    continue
                if kind.startswith("UNKNOWN"):
                    self._counters.unknown_messages += 1
                    continue
                if (message.get_srcSystem() != self.expected_system
                        or message.get_srcComponent() != self.expected_component):
                    self._counters.rejected_wrong_source += 1
                    continue
                from_expected_source = True
                accepted.append(message)
            if from_expected_source and self.endpoint.mode == "udpin":
                self._peer = sender
        self._counters.messages_accepted += len(accepted)
        return accepted

    def _parse_datagram(self, datagram: bytes) -> list[mavlink2.MAVLink_message]:
        """The frames of one datagram, rescanning past every failed frame start (module docstring)."""
        data = bytes(datagram)
        messages, failed_at = self._parse_frames(data)
        if failed_at is None:
            return messages
        kept = sum(len(message.get_msgbuf()) for message in messages)
        while failed_at is not None:
            start = failed_at + 1
            found, failed = self._parse_frames(data[start:])
            frames = [message for message in found if message.get_type() != "BAD_DATA"]  # skipped bytes: garbage
            messages.extend(frames)
            kept += sum(len(message.get_msgbuf()) for message in frames)
            failed_at = None if failed is None else start + failed
        self._counters.garbage_datagrams += 1
        self._counters.garbage_bytes += len(data) - kept
        return messages

    def _parse_frames(self, data: bytes) -> tuple[list[mavlink2.MAVLink_message], int | None]:
        """Parse `data` from its start with a fresh parser: the messages (frames and "Bad prefix" runs) up
        to the first failed frame start, and that start's offset (None if every byte was used)."""
        messages: list[mavlink2.MAVLink_message] = []
        offset = 0
        message = self.mav.parse_char(data)
        while message is not None:
            if message.get_type() == "BAD_DATA" and message.reason not in ("Bad prefix", "Invalid signature"):
                self._reset_parser()
                return messages, offset  # a false or corrupt frame: its bytes may hold real frames
            messages.append(message)
            offset += len(message.get_msgbuf())
            message = self.mav.parse_char(b"")
        leftover = self.mav.buf_len()
        self._reset_parser()
        return messages, (len(data) - leftover if leftover else None)

    def _reset_parser(self) -> None:
        """The state pymavlink's MAVLink.__init__ starts from: no bytes, waiting for a header."""
        self.mav.buf = bytearray()
        self.mav.buf_index = 0
        self.mav.expected_length = mavlink2.HEADER_LEN_V1 + 2

    # -- send --
    def send(self, message: mavlink2.MAVLink_message) -> float | None:
        """Send one message; the clock time it left the socket, or None if it did not."""
        if self._peer is None:
            self._counters.send_skipped_no_peer += 1
            return None
        self._last_send_time = None
        self.mav.send(message)
        return self._last_send_time

    def send_heartbeat(self) -> float | None:
        """The bridge's own HEARTBEAT (an onboard controller, no autopilot); returns as `send`."""
        return self.send(self.mav.heartbeat_encode(mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID,
                                                   0, 0, mavlink2.MAV_STATE_ACTIVE))

    def _send_datagram(self, packet: bytes) -> None:
        try:
            self._socket.sendto(packet, self._peer)
        except OSError:
            # A full socket buffer or an unreachable peer costs this one packet, never the loop.
            self._counters.send_errors += 1
            return
        self._last_send_time = self._clock()
        self._counters.messages_sent += 1

    def close(self) -> None:
        self._socket.close()

"""SET_MESSAGE_INTERVAL requests of one vehicle: ask for the streams the bridge uses, stop the others.

MAVLink common.xml MAV_CMD_SET_MESSAGE_INTERVAL (511): param1 message id, param2 interval in us,
-1 stop, 0 default rate. PX4 (mavlink_receiver.cpp set_message_interval) answers FAILED for
HEARTBEAT or a message it has no stream for, and configures only the link the command came in on.
PX4's onboard link streams about 430 messages/s, most of them unused here. With configure_streams
the bridge asks, once the link is up, for ATTITUDE_QUATERNION and LOCAL_POSITION_NED at
telemetry_stream_rate_hz and SYS_STATUS at 1 Hz, and stops every other stream the first time one
of its messages arrives (again after STREAM_RETRY_S if it keeps coming), one request at a time
(a COMMAND_ACK names only the command, not the message). A request without an ACK within
ack_timeout_s is asked again, up to command_attempts times; after such a timeout nothing is sent
for another ack_timeout_s, and an ACK arriving while nothing is in flight or after the request's
deadline is ignored, so a late answer is never credited to the next request. A refused request
is not repeated.
"""
from __future__ import annotations

import logging
import math
from collections import deque
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink2

from .link import MavlinkLink, mav_result_name

LOGGER = logging.getLogger("fpr_bringup.mavlink_bridge")

STREAM_RETRY_S = 5.0
# Messages the bridge reads (never stopped) and the streams it asks for (name -> rate, None =
# telemetry_stream_rate_hz); HEARTBEAT cannot be configured in PX4.
USED_MESSAGES = {"HEARTBEAT", "COMMAND_ACK", "STATUSTEXT", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED",
                 "ODOMETRY", "SYS_STATUS"}
WANTED_STREAMS = {"ATTITUDE_QUATERNION": None, "LOCAL_POSITION_NED": None, "SYS_STATUS": 1.0}


@dataclass
class _StreamRequest:
    message_id: int
    interval_us: float  # -1 stops the stream
    attempts_left: int
    deadline: float = math.inf  # of the attempt in flight


class StreamRequests:
    """The SET_MESSAGE_INTERVAL requests of one vehicle, one in flight at a time (module docstring).
    Not thread-safe: the core calls it under the vehicle's lock."""

    def __init__(self, index: int, link: MavlinkLink, system_id: int, component_id: int, *,
                 ack_timeout_s: float, attempts: int, telemetry_rate_hz: float) -> None:
        self._index = index
        self._link = link
        self._target = (system_id, component_id)
        self._ack_timeout_s = ack_timeout_s
        self._attempts = attempts
        self._telemetry_rate_hz = telemetry_rate_hz
        self._queue: deque[_StreamRequest] = deque()  # still to send (again)
        self._in_flight: _StreamRequest | None = None
        self._quiet_until = -math.inf  # after an unanswered request: no new one, and stray ACKs are ignored
        self._stop_asked_at: dict[int, float] = {}  # message id -> when its stop was last asked
        self._refused: set[int] = set()
        self.configured = 0  # requests the vehicle accepted
        self.refused_count = 0

    def _queue_request(self, message_id: int, interval_us: float) -> None:
        self._queue.append(_StreamRequest(message_id, interval_us, self._attempts))

    def ask_for_wanted(self) -> None:
        """Queue the requests for the used streams (the link just came up)."""
        for name, rate in WANTED_STREAMS.items():
            self._queue_request(getattr(mavlink2, f"MAVLINK_MSG_ID_{name}"), 1e6 / (rate or self._telemetry_rate_hz))

    def stop(self, message_id: int, now: float) -> None:
        """Queue a stop of an unused message's stream, unless refused before or asked within STREAM_RETRY_S."""
        if message_id in self._refused or now - self._stop_asked_at.get(message_id, -math.inf) < STREAM_RETRY_S:
            return
        self._stop_asked_at[message_id] = now
        self._queue_request(message_id, -1.0)

    def poll(self, now: float) -> None:
        """Time out the request in flight (asking again while attempts are left), then send the next one."""
        request = self._in_flight
        if request is not None:
            if now < request.deadline:
                return
            self._in_flight = None
            self._quiet_until = now + self._ack_timeout_s  # a late ACK may still come: let it pass
            retry = request.attempts_left > 0
            LOGGER.info("drone %d: no COMMAND_ACK for SET_MESSAGE_INTERVAL of message %d%s", self._index,
                        request.message_id, "; asking again" if retry else f" after {self._attempts} "
                        f"attempt(s); not asked again")
            if retry:
                self._queue.append(request)
        if not self._queue or now < self._quiet_until or self._link.peer_address is None:
            return
        request = self._queue.popleft()
        request.attempts_left -= 1
        request.deadline = now + self._ack_timeout_s
        self._in_flight = request
        self._link.send(self._link.mav.command_long_encode(
            *self._target, mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, 0,
            float(request.message_id), request.interval_us, 0.0, 0.0, 0.0, 0.0, 0.0))

    def on_ack(self, result: int, now: float) -> None:
        """A COMMAND_ACK of MAV_CMD_SET_MESSAGE_INTERVAL: credited to the request in flight, if any and in time."""
        request = self._in_flight
        if request is None or now > request.deadline:
            return  # nothing asked, or the answer to a request that already timed out: no one's to credit
        self._in_flight = None
        if result == mavlink2.MAV_RESULT_ACCEPTED:
            self.configured += 1
            return
        self._refused.add(request.message_id)
        self.refused_count += 1
        LOGGER.info("drone %d: SET_MESSAGE_INTERVAL of message %d to %g us refused (%s); not asked again",
                    self._index, request.message_id, request.interval_us, mav_result_name(result))

"""Vehicle command transactions of one vehicle: COMMAND_LONG out, COMMAND_ACK in, timeout, retry, refusal reasons.

The commands (PX4 user guide, Offboard mode; Commander.cpp): the mode switch is COMMAND_LONG
MAV_CMD_DO_SET_MODE (176), param1 = 1 (custom mode enabled), param2 = PX4 main mode (6 OFFBOARD;
PX4 casts it to uint8, so it is the small number, not the packed custom_mode word), param3 = sub
mode; a refused switch is answered MAV_RESULT_TEMPORARILY_REJECTED. Offboard stop switches to
AUTO/LOITER (4, 3, "Hold"). Arming is MAV_CMD_COMPONENT_ARM_DISARM (400), param1 = 1 (0 disarm;
param2 = 21196 forces), landing MAV_CMD_NAV_LAND (21). Every command waits for COMMAND_ACK, is
re-sent with an increasing `confirmation` when none comes (the MAVLink command protocol), and
treats MAV_RESULT_IN_PROGRESS as "keep waiting".

Refusal reasons: PX4 reports them as events (EVENT, #410, whose text lives in PX4's component
metadata) and, for ground stations without the events interface, sends every event also as a
STATUSTEXT ending in a tab (PX4 docs "Events Interface", v1.13 to main); older PX4 sends
STATUSTEXT only. pymavlink (2.4.50) has no EVENT in its dialects, so the bridge reads the
STATUSTEXT twin: the core logs every STATUSTEXT into the vehicle's notices, and those that arrived
between sending a command and REASON_WAIT_S after its refusing COMMAND_ACK are added to the
command's result. A refused command leaves the commands in flight the moment its ACK arrives and
waits for its reason apart: a new request of the same MAV_CMD (an emergency_stop after a refused
land, a forced disarm after a refused disarm) is sent anew and gets its own answer; only a command
still awaiting its ACK is shared.
"""
from __future__ import annotations

import enum
import logging
import math
from collections.abc import Callable
from concurrent.futures import Future
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import common as mavlink2

from .link import (
    FORCE_ARM_DISARM_MAGIC,
    PX4_MAIN_MODE_AUTO,
    PX4_MAIN_MODE_OFFBOARD,
    PX4_SUB_MODE_AUTO_LOITER,
    MavlinkLink,
    mav_result_name,
)

LOGGER = logging.getLogger("fpr_bringup.mavlink_bridge")

REASON_WAIT_S = 0.25  # a refusing COMMAND_ACK waits this long for the vehicle's STATUSTEXT / EVENT


class VehicleCommand(enum.StrEnum):
    ARM = "arm"
    DISARM = "disarm"
    OFFBOARD_START = "offboard_start"
    OFFBOARD_STOP = "offboard_stop"
    LAND = "land"
    EMERGENCY_STOP = "emergency_stop"


class CommandOutcome(enum.StrEnum):
    ACCEPTED = "accepted"  # COMMAND_ACK with MAV_RESULT_ACCEPTED
    DENIED = "denied"  # COMMAND_ACK with another result (see mav_result)
    TIMEOUT = "timeout"  # no final COMMAND_ACK after every attempt
    REFUSED = "refused"  # the bridge did not send it: a pre-check failed (see detail)


@dataclass(frozen=True)
class CommandResult:
    """Outcome of one vehicle command."""

    drone_index: int
    command: VehicleCommand
    outcome: CommandOutcome
    mav_result: int | None = None
    detail: str = ""

    @property
    def accepted(self) -> bool:
        return self.outcome is CommandOutcome.ACCEPTED

    @property
    def mav_result_name(self) -> str:
        return mav_result_name(self.mav_result) if self.mav_result is not None else ""


def command_long_of(command: VehicleCommand, force: bool) -> tuple[int, tuple[float, ...]]:
    """MAV_CMD and the seven COMMAND_LONG parameters of a vehicle command (module docstring)."""
    nan = math.nan
    custom = float(mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    arm_disarm = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
    force_param = FORCE_ARM_DISARM_MAGIC if force else 0.0
    if command is VehicleCommand.ARM:
        return arm_disarm, (1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    if command is VehicleCommand.DISARM or (command is VehicleCommand.EMERGENCY_STOP and force):
        return arm_disarm, (0.0, force_param, 0.0, 0.0, 0.0, 0.0, 0.0)
    if command is VehicleCommand.OFFBOARD_START:
        return mavlink2.MAV_CMD_DO_SET_MODE, (custom, float(PX4_MAIN_MODE_OFFBOARD), 0.0, 0.0, 0.0, 0.0, 0.0)
    if command is VehicleCommand.OFFBOARD_STOP:
        return mavlink2.MAV_CMD_DO_SET_MODE, (custom, float(PX4_MAIN_MODE_AUTO), float(PX4_SUB_MODE_AUTO_LOITER),
                                              0.0, 0.0, 0.0, 0.0)
    # LAND, and EMERGENCY_STOP without force. NaN yaw/lat/lon/alt: land here, keep the heading.
    return mavlink2.MAV_CMD_NAV_LAND, (0.0, 0.0, 0.0, nan, nan, nan, nan)


def same_params(first: tuple[float, ...], second: tuple[float, ...]) -> bool:
    """Equal COMMAND_LONG parameters, NaN ("use current") equal to NaN."""
    return all(a == b or (math.isnan(a) and math.isnan(b)) for a, b in zip(first, second, strict=True))


@dataclass
class PendingCommand:
    command: VehicleCommand
    mav_command: int
    params: tuple[float, ...]
    future: Future
    deadline: float
    attempts_left: int
    confirmation: int = 0
    on_result: Callable[[CommandResult], None] | None = None  # runs under the vehicle lock
    sent_at: float = 0.0
    refusal: CommandResult | None = None  # the refusing ACK's result, once it waits for its reason
    releases_latch: bool = False  # an arm asked for while (or before) no emergency stop was in force


# (future, result) pairs: the core resolves them outside the vehicle's lock (their callbacks may call back).
Resolutions = list[tuple[Future, CommandResult]]


class CommandTransactions:
    """The COMMAND_LONG transactions of one vehicle: at most one per MAV_CMD awaiting its COMMAND_ACK.
    Not thread-safe: the core calls it under the vehicle's lock. `on_finished(pending, result)` lets the
    core update the vehicle's state before the command's own `on_result` and its Future."""

    def __init__(self, index: int, link: MavlinkLink, system_id: int, component_id: int, *, ack_timeout_s: float,
                 attempts: int, notices, on_finished: Callable[[PendingCommand, CommandResult], None]) -> None:
        self._index = index
        self._link = link
        self._target = (system_id, component_id)
        self._ack_timeout_s = ack_timeout_s
        self._attempts = attempts
        self._notices = notices  # the vehicle's (time, text) STATUSTEXTs, read for refusal reasons
        self._on_finished = on_finished
        self._pending: dict[int, PendingCommand] = {}  # MAV_CMD -> awaiting its COMMAND_ACK
        self._refused: list[PendingCommand] = []  # refused, waiting REASON_WAIT_S for a reason

    def request(self, command: VehicleCommand, force: bool, refusal: str, now: float, resolutions: Resolutions,
                on_result: Callable[[CommandResult], None] | None = None) -> tuple[Future, bool]:
        """Send `command` unless `refusal` (the core's pre-check) says why not; returns its Future and whether
        a new COMMAND_LONG went out. The same command still awaiting its ACK shares that one's answer; an
        emergency_stop supersedes another command of its MAV_CMD, anything else is refused behind it."""
        future: Future = Future()
        mav_command, params = command_long_of(command, force)
        pending = self._pending.get(mav_command)
        if not refusal and pending is not None:
            if same_params(pending.params, params):
                # The same command is in flight: share its answer, which is not known yet.
                pending.on_result = pending.on_result or on_result
                pending.releases_latch = pending.releases_latch or command is VehicleCommand.ARM
                return pending.future, False
            if command is VehicleCommand.EMERGENCY_STOP:
                del self._pending[mav_command]
                superseded = CommandResult(self._index, pending.command, CommandOutcome.REFUSED,
                                           detail="superseded by emergency_stop")
                resolutions.append((pending.future, superseded))
            else:
                refusal = f"another MAV_CMD {mav_command} ({pending.command.value}) is awaiting its COMMAND_ACK"
        if refusal:
            LOGGER.warning("drone %d: %s refused: %s", self._index, command.value, refusal)
            resolutions.append((future, CommandResult(self._index, command, CommandOutcome.REFUSED, detail=refusal)))
            return future, False
        self._pending[mav_command] = PendingCommand(
            command=command, mav_command=mav_command, params=params, future=future,
            deadline=now + self._ack_timeout_s, attempts_left=self._attempts - 1,
            on_result=on_result, sent_at=now, releases_latch=command is VehicleCommand.ARM)
        self._send(self._pending[mav_command])
        LOGGER.info("drone %d: %s sent (MAV_CMD %d, params %s)", self._index, command.value, mav_command, params)
        return future, True

    def awaits(self, on_result: Callable[[CommandResult], None]) -> bool:
        """Whether a command with this `on_result` still awaits its COMMAND_ACK."""
        return any(pending.on_result is on_result for pending in self._pending.values())

    def release_no_latch(self) -> None:
        """An emergency stop came: no arm already in flight may release it."""
        for pending in self._pending.values():
            pending.releases_latch = False

    def _send(self, pending: PendingCommand) -> None:
        self._link.send(self._link.mav.command_long_encode(*self._target, pending.mav_command, pending.confirmation,
                                                           *pending.params))

    def on_ack(self, message, now: float, resolutions: Resolutions) -> None:
        """A COMMAND_ACK addressed to the bridge, of a MAV_CMD other than SET_MESSAGE_INTERVAL."""
        pending = self._pending.get(message.command)
        if pending is None:
            return
        if message.result == mavlink2.MAV_RESULT_IN_PROGRESS:
            pending.deadline = now + self._ack_timeout_s
            return
        del self._pending[message.command]  # answered: a new request of this MAV_CMD goes out anew
        detail = f"COMMAND_ACK {mav_result_name(message.result)}"
        if message.result != mavlink2.MAV_RESULT_ACCEPTED:
            # Hold the answer briefly: PX4's reason (STATUSTEXT / EVENT) may follow the ACK.
            pending.refusal = CommandResult(self._index, pending.command, CommandOutcome.DENIED,
                                            int(message.result), detail=detail)
            pending.deadline = now + REASON_WAIT_S
            self._refused.append(pending)
            return
        result = CommandResult(self._index, pending.command, CommandOutcome.ACCEPTED, int(message.result),
                               detail=detail)
        self._finish(pending, result, resolutions)

    def _with_reasons(self, pending: PendingCommand) -> CommandResult:
        """A refusal with the vehicle's notices from the first send to the end of the reason wait."""
        result = pending.refusal
        reasons = [text for received_at, text in self._notices if pending.sent_at <= received_at <= pending.deadline]
        if not reasons:
            return replace(result, detail=f"{result.detail}; the vehicle gave no reason")
        return replace(result, detail=f"{result.detail}; vehicle: {'; '.join(reasons)}")

    def expire(self, now: float, resolutions: Resolutions) -> None:
        """Finish refusals whose reason wait is over; re-send, or time out, commands without an ACK."""
        waited = [pending for pending in self._refused if now >= pending.deadline]
        for pending in waited:
            self._refused.remove(pending)
            self._finish(pending, self._with_reasons(pending), resolutions)
        for mav_command, pending in list(self._pending.items()):
            if now < pending.deadline:
                continue
            if pending.attempts_left > 0:
                pending.attempts_left -= 1
                pending.confirmation += 1
                pending.deadline = now + self._ack_timeout_s
                self._send(pending)
                continue
            del self._pending[mav_command]
            detail = f"no COMMAND_ACK after {pending.confirmation + 1} attempt(s) of {self._ack_timeout_s:g} s"
            result = CommandResult(self._index, pending.command, CommandOutcome.TIMEOUT, detail=detail)
            self._finish(pending, result, resolutions)

    def _finish(self, pending: PendingCommand, result: CommandResult, resolutions: Resolutions) -> None:
        level = logging.INFO if result.accepted else logging.WARNING
        LOGGER.log(level, "drone %d: %s %s: %s", self._index, result.command.value, result.outcome.value, result.detail)
        self._on_finished(pending, result)
        if pending.on_result is not None:
            pending.on_result(result)
        resolutions.append((pending.future, result))

    def close(self, resolutions: Resolutions) -> None:
        """Resolve every open command: awaiting an ACK as refused ('bridge closed'), refused with its reasons."""
        for pending in self._pending.values():
            resolutions.append((pending.future, CommandResult(self._index, pending.command, CommandOutcome.REFUSED,
                                                              detail="bridge closed")))
        for pending in self._refused:
            resolutions.append((pending.future, self._with_reasons(pending)))
        self._pending.clear()
        self._refused.clear()

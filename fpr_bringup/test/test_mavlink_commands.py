"""Command transactions of fpr_bringup.mavlink.commands on a recording link: COMMAND_LONG, ACK, retries, reasons."""
import math
from collections import deque

import pytest
from pymavlink.dialects.v20 import common as mavlink2

from fpr_bringup.mavlink.commands import (
    REASON_WAIT_S,
    CommandOutcome,
    CommandTransactions,
    VehicleCommand,
    command_long_of,
)
from mavlink_fakes import RecordingLink

ACK_TIMEOUT_S = 1.0
ATTEMPTS = 3
ARM_DISARM, SET_MODE, NAV_LAND = 400, 176, 21  # MAV_CMD numbers, common.xml
ACCEPTED, TEMPORARILY_REJECTED, DENIED, IN_PROGRESS = 0, 1, 2, 5  # MAV_RESULT numbers, common.xml


class Vehicle:
    """One vehicle's transactions, with the calls the core would see in order."""

    def __init__(self):
        self.link, self.notices, self.calls = RecordingLink(), deque(), []
        self.transactions = CommandTransactions(
            1, self.link, 7, 1, ack_timeout_s=ACK_TIMEOUT_S, attempts=ATTEMPTS, notices=self.notices,
            on_finished=lambda pending, result: self.calls.append(("finished", result.outcome)))

    def request(self, command, now=0.0, force=False, refusal=""):
        resolutions = []
        future, sent = self.transactions.request(
            VehicleCommand(command), force, refusal, now, resolutions,
            on_result=lambda result: self.calls.append(("on_result", result.outcome)))
        return future, sent, resolutions

    def ack(self, command, result, now):
        resolutions = []
        self.transactions.on_ack(mavlink2.MAVLink_command_ack_message(command, result, 0, 0, 245, 191), now,
                                 resolutions)
        return resolutions

    def expire(self, now):
        resolutions = []
        self.transactions.expire(now, resolutions)
        return resolutions


@pytest.mark.parametrize(("command", "force", "mav_command", "params"), [
    ("arm", False, ARM_DISARM, (1, 0, 0, 0, 0, 0, 0)),
    ("disarm", False, ARM_DISARM, (0, 0, 0, 0, 0, 0, 0)),
    ("disarm", True, ARM_DISARM, (0, 21196, 0, 0, 0, 0, 0)),
    ("emergency_stop", True, ARM_DISARM, (0, 21196, 0, 0, 0, 0, 0)),
    ("offboard_start", False, SET_MODE, (1, 6, 0, 0, 0, 0, 0)),  # custom mode, PX4 main mode OFFBOARD
    ("offboard_stop", False, SET_MODE, (1, 4, 3, 0, 0, 0, 0)),  # AUTO / LOITER
    ("land", False, NAV_LAND, (0, 0, 0, math.nan, math.nan, math.nan, math.nan)),
    ("emergency_stop", False, NAV_LAND, (0, 0, 0, math.nan, math.nan, math.nan, math.nan)),
])
def test_each_command_is_its_command_long(command, force, mav_command, params):
    assert command_long_of(VehicleCommand(command), force) == (mav_command, pytest.approx(params, nan_ok=True))


def test_an_accepted_command_is_sent_once_and_answered():
    vehicle = Vehicle()
    future, sent, resolutions = vehicle.request("arm")
    assert sent and not resolutions
    message, = vehicle.link.sent
    assert (message.get_type(), message.target_system, message.command, message.confirmation, message.param1) == \
        ("COMMAND_LONG", 7, ARM_DISARM, 0, 1.0)
    (resolved, result), = vehicle.ack(ARM_DISARM, ACCEPTED, 0.2)
    assert resolved is future and result.outcome is CommandOutcome.ACCEPTED and result.mav_result == ACCEPTED
    assert vehicle.calls == [("finished", CommandOutcome.ACCEPTED), ("on_result", CommandOutcome.ACCEPTED)]


def test_an_unanswered_command_is_sent_again_then_times_out():
    vehicle = Vehicle()
    future, _, _ = vehicle.request("land")
    assert vehicle.expire(ACK_TIMEOUT_S - 0.01) == [] and len(vehicle.link.sent) == 1
    assert vehicle.expire(ACK_TIMEOUT_S) == [] and vehicle.expire(2 * ACK_TIMEOUT_S) == []
    assert [message.confirmation for message in vehicle.link.sent] == [0, 1, 2]
    (resolved, result), = vehicle.expire(3 * ACK_TIMEOUT_S)
    assert resolved is future and result.outcome is CommandOutcome.TIMEOUT
    assert result.detail == f"no COMMAND_ACK after {ATTEMPTS} attempt(s) of {ACK_TIMEOUT_S:g} s"
    assert len(vehicle.link.sent) == ATTEMPTS


def test_in_progress_keeps_the_command_waiting():
    vehicle = Vehicle()
    vehicle.request("land")
    assert vehicle.ack(NAV_LAND, IN_PROGRESS, 0.9) == []
    vehicle.expire(1.5)
    assert len(vehicle.link.sent) == 1  # the deadline moved to 1.9 s
    vehicle.expire(1.9)
    assert len(vehicle.link.sent) == 2


def test_the_same_command_in_flight_shares_its_answer_and_another_of_its_mav_cmd_is_refused():
    vehicle = Vehicle()
    first, _, _ = vehicle.request("disarm")
    again, sent, _ = vehicle.request("disarm", now=0.1)
    assert again is first and not sent and len(vehicle.link.sent) == 1
    _, sent, ((_, refused),) = vehicle.request("arm", now=0.2)
    assert not sent and refused.outcome is CommandOutcome.REFUSED and "awaiting its COMMAND_ACK" in refused.detail


def test_an_emergency_stop_supersedes_a_command_of_its_mav_cmd():
    vehicle = Vehicle()
    disarm, _, _ = vehicle.request("disarm")
    stop, sent, ((superseded_future, superseded),) = vehicle.request("emergency_stop", now=0.1, force=True)
    assert sent and superseded_future is disarm and superseded.detail == "superseded by emergency_stop"
    assert vehicle.link.sent[-1].param2 == 21196.0


def test_a_refused_request_is_never_sent():
    vehicle = Vehicle()
    _, sent, ((_, result),) = vehicle.request("arm", refusal="no link: nothing received")
    assert not sent and vehicle.link.sent == []
    assert result.outcome is CommandOutcome.REFUSED and result.detail == "no link: nothing received"


def test_a_denial_waits_for_the_reason_and_the_same_command_goes_out_anew():
    vehicle = Vehicle()
    future, _, _ = vehicle.request("arm")
    vehicle.notices.append((0.05, "STATUSTEXT 'Arming denied: not ready'"))
    assert vehicle.ack(ARM_DISARM, DENIED, 0.1) == []  # held for its reason
    _, sent, _ = vehicle.request("arm", now=0.15)
    assert sent  # not shared with the refused one
    vehicle.notices.append((0.1 + REASON_WAIT_S + 0.01, "STATUSTEXT 'too late'"))
    assert vehicle.expire(0.1 + REASON_WAIT_S - 0.01) == []
    (resolved, result), = vehicle.expire(0.1 + REASON_WAIT_S)
    assert resolved is future and result.outcome is CommandOutcome.DENIED and result.mav_result == DENIED
    assert result.detail == "COMMAND_ACK MAV_RESULT_DENIED; vehicle: STATUSTEXT 'Arming denied: not ready'"


def test_a_denial_without_a_notice_says_so():
    vehicle = Vehicle()
    vehicle.request("offboard_start")
    vehicle.ack(SET_MODE, TEMPORARILY_REJECTED, 0.1)
    (_, result), = vehicle.expire(1.0)
    assert result.detail == "COMMAND_ACK MAV_RESULT_TEMPORARILY_REJECTED; the vehicle gave no reason"


def test_an_ack_for_nothing_asked_is_ignored_and_close_resolves_what_is_open():
    vehicle = Vehicle()
    assert vehicle.ack(NAV_LAND, ACCEPTED, 0.0) == []
    land, _, _ = vehicle.request("land")
    resolutions = []
    vehicle.transactions.close(resolutions)
    (resolved, result), = resolutions
    assert resolved is land and result.outcome is CommandOutcome.REFUSED and result.detail == "bridge closed"
    assert vehicle.expire(10.0) == []

"""The bridge node's logic without ROS: its input checks and counts (node_inputs), what it publishes (node_outputs)."""
import math
from concurrent.futures import Future
from dataclasses import replace

import numpy as np
import pytest

from fpr_bringup.mavlink.commands import CommandOutcome, CommandResult, VehicleCommand
from fpr_bringup.mavlink.core import ALL_DRONES, CommandTiming, LinkStatus
from fpr_bringup.mavlink.link import LinkCounters
from fpr_bringup.mavlink.node_inputs import (REJECT_LOG_INTERVAL_S, InputCounters, answer_vehicle_command,
                                             command_inputs, emergency_stop_refusal)
from fpr_bringup.mavlink.node_outputs import (Level, PublishedSamples, battery_readings, bridge_report, bryant_rates,
                                              stamp_ns, vehicle_report, world_angular_velocity)
from fpr_bringup.mavlink.telemetry import Telemetry
from fpr_control.maths.rotations import angular_velocity_matrix

STATUS = LinkStatus(drone_index=1, system_id=1, connected=True, armed=False, offboard=False, flight_mode="HOLD",
                    heartbeat_age_s=0.1, failsafe_state="streaming", setpoint_rate_hz=100.0, streaming_for_s=None,
                    setpoints_sent=0, commands_accepted=0, commands_rejected=0, last_reject_reason="",
                    thrust_clamped=0, offboard_drops=0, last_event="", last_command_stamp_s=None,
                    local_address="127.0.0.1:14540", peer_address=None, link=LinkCounters())
TIMING = CommandTiming(age_ms=None, arrival_gap_ms=(1.0, 2.0, 3.0), stamp_gap_ms=None)


def test_a_command_is_checked_and_its_rates_are_omega_flu_only_in_attitude_rates_mode():
    thrust, eta, rates = command_inputs(2, 2, 9, [0.1, 0.2, 0.3], [0.0, 0.0, 0.0], rates_mode=False)
    assert thrust == 9.0 and eta.tolist() == [0.1, 0.2, 0.3] and rates is None
    _, _, rates = command_inputs(2, 2, 9.0, [0.1, 0.2, 0.3], [0.5, 0.0, 1.0], rates_mode=True)
    assert rates == pytest.approx(angular_velocity_matrix(np.array([0.1, 0.2, 0.3])) @ [0.5, 0.0, 1.0])
    for fields, reason in (((1, 9.0, [0, 0, 0], [0, 0, 0]), "drone_index 1 on /drone2/command"),
                           ((2, math.inf, [0, 0, 0], [0, 0, 0]), "thrust inf is not finite"),
                           ((2, 9.0, [0, 0], [0, 0, 0]), "eta_desired [0.0, 0.0] is not 3 finite values"),
                           ((2, 9.0, [0, 0, 0], [0, math.nan, 0]), "eta_dot_desired")):
        with pytest.raises(ValueError, match=reason.replace("[", r"\[").replace("]", r"\]")):
            command_inputs(2, *fields, rates_mode=True)


def test_rejections_are_counted_every_time_and_logged_at_most_once_per_interval():
    counters = InputCounters(3)
    assert counters.reject(2, "first", now=10.0) == 1
    assert counters.reject(2, "second", now=10.0 + REJECT_LOG_INTERVAL_S / 2) is None
    assert counters.reject(2, "third", now=10.0 + REJECT_LOG_INTERVAL_S) == 3
    assert counters.rejections(2) == (3, "third") and counters.rejections(1) == (0, "")
    counters.count_service_call()
    counters.count_service_error()
    assert counters.totals() == (3, 1, 1)


def test_the_emergency_stop_service_takes_only_an_emergency_stop():
    assert emergency_stop_refusal("", "/stop", "/command") == emergency_stop_refusal(" Emergency_Stop ", "", "") == ""
    assert "only stops: command 'arm' refused" in emergency_stop_refusal("arm", "/stop", "/command")


class FakeCore:
    def __init__(self, results):
        self.results, self.requests = results, []

    def request(self, drone_index, command, force):
        self.requests.append((drone_index, command, force))
        if isinstance(self.results, Exception):
            raise self.results
        futures = []
        for result in self.results:
            future = Future()
            if result is not None:
                future.set_result(result)
            futures.append(future)
        return futures if drone_index == ALL_DRONES else futures[0]


def test_a_vehicle_command_is_parsed_sent_and_answered_drone_by_drone():
    lines = []
    accepted = CommandResult(1, VehicleCommand.ARM, CommandOutcome.ACCEPTED)
    denied = CommandResult(2, VehicleCommand.ARM, CommandOutcome.DENIED, detail="not ready")
    core = FakeCore([accepted, denied, None])
    success, message = answer_vehicle_command(core, 3, 0.01, " ARM ", ALL_DRONES, True, lines.append)
    assert not success and lines == ["vehicle command arm for all drones (force)"]
    assert message == ("arm: drone 1: accepted; drone 2: denied (not ready); drone 3: no answer within 0.01 s")
    assert answer_vehicle_command(FakeCore([accepted]), 3, 1.0, "arm", 1, False, lines.append) == (
        True, "arm: drone 1: accepted")
    assert answer_vehicle_command(core, 3, 1.0, "fly", 1, False, lines.append)[1].startswith("unknown command 'fly'")
    assert answer_vehicle_command(core, 3, 1.0, "arm", 4, False, lines.append) == (
        False, "drone_index 4: expected 1..3, or 0 for all")
    refused = FakeCore(RuntimeError("core closed"))
    assert answer_vehicle_command(refused, 3, 1.0, "land", 2, False, lines.append) == (
        False, "land refused: core closed")


def test_a_sample_goes_out_once_and_a_link_status_on_a_change():
    published = PublishedSamples(3)
    assert not published.is_new(1, "position", None)
    assert published.is_new(1, "position", 5.0) and not published.is_new(1, "position", 5.0)
    assert published.is_new(1, "attitude", 5.0) and published.is_new(2, "position", 5.0)
    assert published.status_changed(1, STATUS) and not published.status_changed(1, STATUS)
    assert published.status_changed(1, replace(STATUS, armed=True))
    assert [published.next_state_step(3) for _ in range(3)] == [1, 2, 3]


def test_stamps_are_back_dated_by_the_samples_age_and_never_negative():
    assert stamp_ns(9.5, now_ns=2_000_000_000, monotonic_now=10.0) == 1_500_000_000
    assert stamp_ns(None, now_ns=7, monotonic_now=10.0) == 7
    assert stamp_ns(11.0, now_ns=7, monotonic_now=10.0) == 7  # a sample "from the future": age 0
    assert stamp_ns(0.0, now_ns=7, monotonic_now=10.0) == 0


def test_telemetry_becomes_world_rates_euler_rates_and_battery_readings():
    telemetry = Telemetry(velocity_enu=(1.0, 0.0, 0.0), attitude_bryant=(0.0, 0.0, math.pi / 2),
                          body_rates_flu=(1.0, 0.0, 0.0), battery_voltage_V=15.2, battery_current_A=3.0)
    assert world_angular_velocity(telemetry) == pytest.approx([0.0, 1.0, 0.0])  # yaw 90 deg: body x is world y
    assert np.isnan(world_angular_velocity(Telemetry())).all()
    eta, eta_dot = bryant_rates(telemetry)
    assert angular_velocity_matrix(eta) @ eta_dot == pytest.approx([1.0, 0.0, 0.0])
    assert bryant_rates(replace(telemetry, attitude_bryant=(0.0, math.pi / 2, 0.0))) is None  # T(eta) singular
    assert bryant_rates(replace(telemetry, velocity_enu=None)) is None
    voltage, current, percentage = battery_readings(telemetry)
    assert (voltage, current) == (15.2, -3.0) and math.isnan(percentage)  # discharging: negative


def test_a_vehicles_diagnostic_level_says_what_is_wrong_first():
    def report(status, rejected_here=0):
        return vehicle_report(1, status, TIMING, 10, rejected_here, "", signing=False)

    assert report(replace(STATUS, connected=False, heartbeat_age_s=None)).message == "no heartbeat yet"
    assert report(replace(STATUS, connected=False)).level is Level.ERROR
    assert report(replace(STATUS, failsafe_state="holding", last_event="stale")).message == "failsafe holding: stale"
    warned = report(replace(STATUS, commands_rejected=2, last_reject_reason="tilt"), rejected_here=1)
    assert warned.level is Level.WARN and warned.message.startswith("3 commands rejected (last: tilt)")
    assert warned.values["commands_rejected_by_node"] == 1 and warned.values["commands_received"] == 10
    fine = report(STATUS)
    assert fine.level is Level.OK and fine.values["command_arrival_gap_ms_p50_p95_max"] == "1.0 2.0 3.0"
    assert fine.values["command_age_ms_p50_p95_max"] == "no data" and fine.hardware_id == "mavlink system 1"


def test_the_bridges_own_status_is_the_worst_and_at_least_warn_after_a_service_failure():
    class Config:
        setpoint_mode, setpoint_rate_hz = "attitude", 100.0

    fine = vehicle_report(1, STATUS, TIMING, 0, 0, "", signing=False)
    lost = vehicle_report(2, replace(STATUS, connected=False), TIMING, 0, 0, "", signing=False)
    assert bridge_report([fine, fine], Config, "/mavlink_bridge", 0, 0, 0, 0, "").level is Level.OK
    assert bridge_report([fine], Config, "/mavlink_bridge", 0, 1, 1, 0, "").level is Level.WARN
    both = bridge_report([fine, lost], Config, "/mavlink_bridge", 4, 1, 0, 0, "")
    assert both.level is Level.ERROR and both.message.startswith("drone 1: connected, HOLD")
    assert both.values["vehicles"] == 2 and both.values["rejected_inputs"] == 4

"""The setpoint stream and its failsafe (fpr_bringup.mavlink.setpoints), driven through BridgeCore on a fake clock:
command checks, setpoint content, the stream's schedule, the failsafe state machine, the emergency stop latch."""
import math
import threading

import numpy as np
import pytest

from fpr_bringup.mavlink.commands import CommandOutcome
from fpr_bringup.mavlink.config import BridgeConfig, VehicleConfig
from fpr_bringup.mavlink.core import ALL_DRONES, BridgeCore
from fpr_bringup.mavlink.link import MavlinkLink
from independent_frames import NED_FROM_ENU, bryant, quat_matrix
from mavlink_fakes import MAX_THRUST_N, THRUST_MODEL, FakeClock, expected_ned_frd_rotation


# --- commands and setpoints, fake clock ----------------------------------------------------------
@pytest.fixture
def offline_core():
    """A core on a fake clock whose one vehicle link sends to the discard port (nobody answers)."""
    clock, sent = FakeClock(), []

    def make(**config):
        core = BridgeCore(BridgeConfig(vehicles=(VehicleConfig("udpout:127.0.0.1:9", 1, THRUST_MODEL),), **config),
                          clock=clock, on_setpoint_sent=sent.append)
        cores.append(core)
        return core, clock, sent

    cores = []
    yield make
    for core in cores:
        core.close()


def test_setpoint_quaternion_and_thrust_match_the_command(offline_core):
    core, clock, sent = offline_core()
    eta = (0.2, -0.15, 0.9)
    verdict = core.on_command(1, 30.0, eta)
    assert verdict.accepted and verdict.thrust_normalised == pytest.approx(0.5) and not verdict.thrust_clamped
    assert len(sent) == 1 and sent[0].first_send_of_command
    assert np.allclose(quat_matrix(sent[0].q_ned_frd), expected_ned_frd_rotation(eta), atol=1e-12)
    assert sent[0].thrust == pytest.approx(0.5)
    assert sent[0].type_mask == 1 | 2 | 4


def test_rates_mode_sends_the_attitude_and_only_the_world_yaw_rate(offline_core):
    core, clock, sent = offline_core(setpoint_mode="attitude_rates")
    eta, omega_flu = (0.2, -0.15, 0.9), np.array([0.1, 0.2, 0.3])
    assert not core.on_command(1, 30.0, eta).accepted  # rates are required in this mode
    assert core.on_command(1, 30.0, eta, body_rates_flu=omega_flu).accepted
    # roll and pitch rates ignored (bits 1, 2: PX4 then publishes no rate setpoint), yaw rate and attitude used
    assert sent[-1].type_mask == 1 | 2
    omega_world_ned = NED_FROM_ENU @ bryant(eta) @ omega_flu
    assert sent[-1].rate_fields == pytest.approx((0.0, 0.0, omega_world_ned[2]))
    assert np.allclose(quat_matrix(sent[-1].q_ned_frd), expected_ned_frd_rotation(eta), atol=1e-12)


def test_command_age_and_gaps_are_measured_from_arrival(offline_core):
    core, clock, sent = offline_core(setpoint_rate_hz=100.0, command_stale_ms=1000.0)
    for step in range(50):  # commands stamped every 10 ms that reached the bridge 30 ms before the call
        clock.now += 0.010
        core.on_command(1, 30.0, (0.0, 0.0, 0.0), stamp_s=5.0 + 0.02 * step, received_at_s=clock.now - 0.030)
        core.tick()
    timing = core.command_timing(1)
    assert timing.age_ms[0] == pytest.approx(30.0, abs=0.5)  # p50
    assert timing.arrival_gap_ms == pytest.approx((10.0, 10.0, 10.0), abs=1e-6)
    assert timing.stamp_gap_ms == pytest.approx((20.0, 20.0, 20.0), abs=1e-6)


def test_link_status_computes_no_statistics_and_command_timing_holds_no_lock(offline_core, monkeypatch):
    # link_status runs at the telemetry rate for every vehicle: no percentiles there; command_timing
    # computes them outside the vehicle lock, so a command is taken meanwhile.
    core, clock, sent = offline_core(command_stale_ms=1000.0)
    for step in range(100):
        clock.now += 0.01
        core.on_command(1, 30.0, (0.0, 0.0, 0.0), stamp_s=float(step))
        core.tick()
    calls, taken = [], []
    percentile = np.percentile

    def percentile_taking_a_command(*args, **kwargs):
        worker = threading.Thread(target=lambda: taken.append(core.on_command(1, 30.0, (0.0, 0.0, 0.0)).accepted))
        worker.start()
        worker.join(timeout=2.0)  # would wait out the timeout if the vehicle lock were held here
        calls.append(not worker.is_alive())
        return percentile(*args, **kwargs)

    monkeypatch.setattr(np, "percentile", percentile_taking_a_command)
    core.link_status(1)
    assert calls == []
    timing = core.command_timing(1)
    assert calls == [True, True, True] and taken == [True, True, True]
    assert timing.stamp_gap_ms == pytest.approx((1000.0, 1000.0, 1000.0))


def test_thrust_above_full_throttle_is_clamped_and_reported(offline_core):
    core, clock, sent = offline_core()
    verdict = core.on_command(1, 66.0, (0.0, 0.0, 0.0))
    assert verdict.accepted and verdict.thrust_clamped and verdict.thrust_normalised == 1.0
    assert sent[-1].thrust == 1.0
    assert core.link_status(1).thrust_clamped == 1


@pytest.mark.faults
@pytest.mark.parametrize(("thrust", "eta", "reason"), [
    (math.nan, (0.0, 0.0, 0.0), "non-finite"),
    (30.0, (0.0, math.inf, 0.0), "non-finite"),
    (30.0, (0.0, 0.0), "3 elements"),
    (30.0, [[0.0, 0.0, 0.0]], "3 elements"),
    (-1.0, (0.0, 0.0, 0.0), "negative thrust"),
    (1e9, (0.0, 0.0, 0.0), "implausible"),
    (30.0, (1.3, 0.0, 0.0), "tilt"),
    (30.0, (0.0, 0.0, 1e6), "outside"),
    (None, (0.0, 0.0, 0.0), "malformed"),
    (30.0, ("a", "b", "c"), "malformed"),
])
def test_bad_commands_are_rejected_counted_and_never_sent(offline_core, thrust, eta, reason):
    core, clock, sent = offline_core()
    verdict = core.on_command(1, thrust, eta)
    assert not verdict.accepted and reason in verdict.reason
    status = core.link_status(1)
    assert status.commands_rejected == 1 and reason in status.last_reject_reason
    assert status.failsafe_state == "no_command"
    clock.now += 0.1
    core.tick()
    assert sent == []


def test_an_unknown_drone_index_is_an_error(offline_core):
    core, _, _ = offline_core()
    for index in (0, 2, "1", True):
        with pytest.raises(ValueError, match="drone_index"):
            core.on_command(index, 30.0, (0.0, 0.0, 0.0))


def test_stream_repeats_the_latest_setpoint_at_the_configured_rate(offline_core):
    core, clock, sent = offline_core(setpoint_rate_hz=50.0, command_stale_ms=1000.0)
    core.on_command(1, 30.0, (0.0, 0.0, 0.0))
    for _ in range(100):  # 0.5 s of ticks every 5 ms
        clock.now += 0.005
        core.tick()
    assert len(sent) == pytest.approx(26, abs=1)
    assert [record.first_send_of_command for record in sent].count(True) == 1


def run_stream(core, clock, command_rate_hz, seconds, tick_s=0.0005, phase_s=0.0):
    """Ticks every tick_s and commands at command_rate_hz (first one at phase_s) on the fake clock."""
    start, next_command = clock.now, clock.now + phase_s
    while clock.now - start < seconds:
        clock.now = round(clock.now + tick_s, 9)
        if clock.now >= next_command:
            core.on_command(1, 30.0, (0.0, 0.0, 0.0))
            next_command += 1.0 / command_rate_hz
        core.tick()


@pytest.mark.parametrize("command_rate_hz", [1000.0, 170.0, 100.0, 60.0, 30.0, 5.0])
def test_stream_keeps_the_rate_whatever_the_command_rate(offline_core, command_rate_hz):
    core, clock, sent = offline_core(setpoint_rate_hz=100.0, command_stale_ms=1000.0)
    core.on_command(1, 30.0, (0.0, 0.0, 0.0))
    run_stream(core, clock, command_rate_hz, 1.0)
    start = clock.now
    run_stream(core, clock, command_rate_hz, 2.0)
    window = [record for record in sent if record.sent_at_s > start]
    assert len(window) / 2.0 == pytest.approx(100.0, rel=0.05)
    gaps = np.diff([record.sent_at_s for record in window])
    assert gaps.min() >= 0.9 * 0.01 - 1e-9 and gaps.max() <= 1.1 * 0.01 + 0.0005 + 1e-9


def test_stream_locks_onto_commands_arriving_at_the_rate(offline_core):
    core, clock, sent = offline_core(setpoint_rate_hz=100.0, command_stale_ms=1000.0)
    core.on_command(1, 30.0, (0.0, 0.0, 0.0))  # starts the schedule
    run_stream(core, clock, 100.0, 1.0, phase_s=0.0063)  # then commands 6.3 ms out of phase with it
    latest = [record for record in sent if record.first_send_of_command][-20:]
    assert max(record.sent_at_s - record.command_received_at_s for record in latest) < 1e-9


@pytest.mark.faults
def test_failsafe_state_machine_hovers_then_asks_to_land_and_recovers(offline_core):
    core, clock, sent = offline_core(command_stale_ms=200.0, failsafe_hover_s=1.0, ack_timeout_s=0.1,
                                     command_attempts=1)
    eta = (0.2, -0.1, 0.8)
    core.on_command(1, 30.0, eta)
    assert core.link_status(1).failsafe_state == "none"
    clock.now += 0.25
    core.tick()
    assert core.link_status(1).failsafe_state == "stale_hover"
    hover = sent[-1]
    nose = bryant(eta)[:, 0]
    level = expected_ned_frd_rotation((0.0, 0.0, math.atan2(nose[1], nose[0])))
    assert np.allclose(quat_matrix(hover.q_ned_frd), level)
    # the vertical component of the last thrust keeps the robot's vertical force balance
    assert hover.thrust == pytest.approx(30.0 * math.cos(0.2) * math.cos(-0.1) / MAX_THRUST_N, rel=1e-6)
    assert hover.command_received_at_s is None
    clock.now += 1.0
    core.tick()
    assert core.link_status(1).failsafe_state == "land_requested"
    clock.now += 0.2  # nobody answers: the land request times out and is asked again, still hovering
    core.tick()
    status = core.link_status(1)
    assert status.failsafe_state == "land_requested" and "not accepted" in status.last_event
    assert sent[-1].failsafe_state == "land_requested"
    commanded_at = clock.now
    core.on_command(1, 30.0, eta)
    assert core.link_status(1).failsafe_state == "none"
    clock.now += 0.02  # the hover setpoint just went out; the command follows on the period
    core.tick()
    assert sent[-1].command_received_at_s == commanded_at and sent[-1].failsafe_state == "none"


@pytest.mark.faults
def test_emergency_stop_stops_streaming_at_once(offline_core):
    core, clock, sent = offline_core()
    core.on_command(1, 30.0, (0.0, 0.0, 0.0))
    futures = core.request(ALL_DRONES, "emergency_stop")
    assert isinstance(futures, list) and len(futures) == 1
    assert core.link_status(1).failsafe_state == "emergency_stop"
    count = len(sent)
    for _ in range(10):
        clock.now += 0.05
        core.on_command(1, 30.0, (0.0, 0.0, 0.0))
        core.tick()
    assert len(sent) == count


@pytest.mark.faults
def test_an_emergency_stop_for_all_stops_every_stream_though_one_vehicle_fails(monkeypatch):
    clock, sent = FakeClock(), []
    config = BridgeConfig(vehicles=tuple(VehicleConfig("udpout:127.0.0.1:9", number, THRUST_MODEL)
                                         for number in (1, 2, 3)))
    with BridgeCore(config, clock=clock, on_setpoint_sent=sent.append) as core:
        for drone in (1, 2, 3):
            core.on_command(drone, 30.0, (0.0, 0.0, 0.0))
        send = MavlinkLink.send

        def failing_send(link, message):  # the first vehicle's link breaks when the command goes out
            if link.expected_system == 1 and message.get_type() == "COMMAND_LONG":
                raise OSError("injected link failure")
            return send(link, message)

        monkeypatch.setattr(MavlinkLink, "send", failing_send)
        futures = core.request(ALL_DRONES, "emergency_stop")
        failed = futures[0].result(timeout=0)
        assert failed.outcome is CommandOutcome.REFUSED and "injected link failure" in failed.detail
        assert [future.done() for future in futures[1:]] == [False, False]  # sent, awaiting their ACKs
        assert [core.link_status(drone).failsafe_state for drone in (1, 2, 3)] == ["emergency_stop"] * 3
        count = len(sent)
        for _ in range(10):
            clock.now += 0.05
            for drone in (1, 2, 3):
                core.on_command(drone, 30.0, (0.0, 0.0, 0.0))
            core.tick()
        assert len(sent) == count

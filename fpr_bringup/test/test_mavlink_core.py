"""BridgeCore (fpr_bringup.mavlink.core): start-up, then handshake, commands, streaming and faults against fake PX4
processes on 127.0.0.1 (the setpoint stream on a fake clock: test_mavlink_setpoints)."""
import math
import threading
import time

import numpy as np
import pytest

from px4_responder import PX4_EXTRA_STREAMS, ResponderProcess

from fpr_bringup.mavlink.commands import REASON_WAIT_S, CommandOutcome
from fpr_bringup.mavlink.config import BridgeConfig, VehicleConfig
from fpr_bringup.mavlink.core import ALL_DRONES, BridgeCore
from independent_frames import FRD_FROM_FLU, NED_FROM_ENU, bryant, quat_matrix, wait_until
from mavlink_fakes import MAX_THRUST_N, THRUST_MODEL, FakeClock, expected_ned_frd_rotation

KEY_HEX = "2b" * 32
OTHER_KEY_HEX = "3c" * 32
FAST_LINK = {"link_timeout_s": 1.0, "arm_max_heartbeat_age_s": 0.6, "ack_timeout_s": 0.5}
FAST_PX4 = ("--heartbeat-rate", "5")


def vehicles(count, **overrides):
    return tuple(VehicleConfig(connection="udpin:127.0.0.1:0", system_id=number, thrust_model=THRUST_MODEL, **overrides)
                 for number in range(1, count + 1))


def rate_of(records, start, end):
    times = [record["t"] for record in records if start <= record["t"] <= end]
    return (len(times) - 1) / (times[-1] - times[0]) if len(times) >= 2 else 0.0


class CommandFeeder:
    """Plays the attitude controllers: calls on_command for the given drones at a fixed rate."""

    def __init__(self, core, drones, rate_hz, thrust_N=30.0, eta=(0.0, 0.0, 0.0)):
        self.core, self.drones, self.period = core, drones, 1.0 / rate_hz
        self.thrust_N, self.eta = thrust_N, eta
        self.last_command_at = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        next_time = time.monotonic()
        while not self._stop.is_set():
            # before the calls: the bridge times a command's age from its reception, inside on_command (taken
            # after the call, the time could be later than that reception on a loaded host, by 1 ms in a CI run)
            calling_at = time.monotonic()
            for drone in self.drones:
                self.core.on_command(drone, self.thrust_N, self.eta, stamp_s=next_time)
            self.last_command_at = calling_at
            next_time += self.period
            self._stop.wait(max(0.0, next_time - time.monotonic()))

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *_exc):
        self._stop.set()
        self._thread.join(timeout=5.0)


@pytest.fixture
def make_bridge():
    cores = []

    def make(count=1, vehicle_overrides=None, **config):
        core = BridgeCore(BridgeConfig(vehicles=vehicles(count, **(vehicle_overrides or {})), **config))
        cores.append(core)
        core.start()
        return core

    yield make
    for core in cores:
        core.close()


@pytest.fixture
def make_px4(tmp_path):
    processes = []

    def make(core, drone_index, system_id=None, args=(), name=None):
        port = int(core.link_status(drone_index).local_address.rsplit(":", 1)[1])
        system_id = drone_index if system_id is None else system_id
        record = tmp_path / f"{name or f'px4_{drone_index}_{system_id}'}.jsonl"
        process = ResponderProcess(port, record, system_id=system_id, duration_s=60.0, extra_args=(*FAST_PX4, *args))
        processes.append(process)
        return process.start()

    yield make
    for process in processes:
        process.stop()


@pytest.fixture
def frozen_bridge():
    """A core on a clock that stands still until the test moves it, ticked by the test (no I/O thread):
    a refusal then waits for its reason for as long as the test wants."""
    cores = []

    def make(**config):
        clock = FakeClock()
        core = BridgeCore(BridgeConfig(vehicles=vehicles(1), configure_streams=False, link_timeout_s=30.0,
                                       **config), clock=clock)
        cores.append(core)
        return core, clock

    yield make
    for core in cores:
        core.close()


def tick_until(core, predicate, timeout_s=5.0):
    """Tick `core` (real time passes, its clock may not) until `predicate()` holds, at most timeout_s."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        core.tick()
        if predicate():
            return True
        time.sleep(0.005)
    return False


def vehicle_commands(px4):
    """The COMMAND_LONGs the fake PX4 received, without the stream requests (SET_MESSAGE_INTERVAL)."""
    return [record for record in px4.records("command") if record["command"] != 511]


def start_offboard(core, drone=1):
    """Inside a CommandFeeder: wait out stream_before_offboard_s, switch to offboard, see it reported."""
    time.sleep(1.4)
    assert core.request(drone, "offboard_start").result(timeout=3.0).accepted
    assert wait_until(lambda: core.link_status(drone).offboard, 2.0)


def connected(core, drone=1):
    return lambda: core.link_status(drone).connected


# --- start-up -----------------------------------------------------------------------------------
def test_a_bad_connection_string_fails_at_start():
    with pytest.raises(ValueError, match="connection 'udp:127.0.0.1:14540'"):
        BridgeCore(BridgeConfig(vehicles=(VehicleConfig("udp:127.0.0.1:14540", 1, THRUST_MODEL),)))


def test_requests_without_any_link_are_refused_at_once(make_bridge):
    core = make_bridge()
    result = core.request(1, "arm").result(timeout=2.0)
    assert result.outcome is CommandOutcome.REFUSED and "no link" in result.detail


# --- against fake PX4 processes ------------------------------------------------------------------
@pytest.mark.parametrize("odometry", [False, True])
def test_handshake_and_telemetry_in_enu_flu(make_bridge, make_px4, odometry):
    core = make_bridge(**FAST_LINK)
    q_ned_frd = np.array([0.9, 0.1, -0.2, 0.3])
    q_ned_frd /= np.linalg.norm(q_ned_frd)
    px4 = make_px4(core, 1, args=("--position-ned", "1,2,-3", "--velocity-ned", "0.5,-0.25,0.1",
                                  "--quat-ned-frd", ",".join(map(str, q_ned_frd)), "--rates-frd", "0.1,0.2,0.3",
                                  "--battery", "15.2,3.5,0.75", *(("--odometry",) if odometry else ())))
    assert wait_until(connected(core), 5.0)
    assert wait_until(lambda: core.telemetry(1).battery_voltage_V is not None, 3.0)
    status = core.link_status(1)
    assert status.flight_mode == "AUTO_LOITER" and not status.armed and not status.offboard
    assert status.heartbeat_age_s < 1.0
    telemetry = core.telemetry(1)
    assert telemetry.position_enu == pytest.approx((2.0, 1.0, 3.0))
    assert telemetry.velocity_enu == pytest.approx((-0.25, 0.5, -0.1), abs=1e-6)
    assert telemetry.body_rates_flu == pytest.approx((0.1, -0.2, -0.3), abs=1e-6)
    rotation_enu_flu = NED_FROM_ENU.T @ quat_matrix(q_ned_frd) @ FRD_FROM_FLU
    assert np.allclose(quat_matrix(telemetry.attitude_quat_enu_flu), rotation_enu_flu, atol=1e-6)
    assert np.allclose(bryant(telemetry.attitude_bryant), rotation_enu_flu, atol=1e-6)
    assert (telemetry.battery_voltage_V, telemetry.battery_current_A, telemetry.battery_remaining) == \
        pytest.approx((15.2, 3.5, 0.75))
    assert wait_until(lambda: px4.records("heartbeat_in"), 3.0)
    beat = px4.records("heartbeat_in")[0]
    assert (beat["src_system"], beat["src_component"], beat["type"], beat["autopilot"]) == (245, 191, 18, 8)


def test_arming_and_offboard_sequence(make_bridge, make_px4):
    core = make_bridge(**FAST_LINK)
    px4 = make_px4(core, 1)
    assert wait_until(connected(core), 5.0)
    arm = core.request(1, "arm").result(timeout=3.0)
    assert arm.accepted and arm.mav_result_name == "MAV_RESULT_ACCEPTED"
    assert wait_until(lambda: core.link_status(1).armed, 2.0)
    refused = core.request(1, "offboard_start").result(timeout=1.0)
    assert refused.outcome is CommandOutcome.REFUSED and "not forwarding fresh commands" in refused.detail
    with CommandFeeder(core, [1], rate_hz=50.0):
        # Forwarding from the feeder's first command on (a loaded host may take a while to deliver it), and the
        # stream still younger than stream_before_offboard_s (1.2 s).
        assert wait_until(lambda: core.link_status(1).failsafe_state == "none", 5.0), core.link_status(1)
        early = core.request(1, "offboard_start").result(timeout=1.0)
        assert early.outcome is CommandOutcome.REFUSED and "PX4 needs more than 1 s" in early.detail
        time.sleep(0.9)
        # Accepted once the stream is older than stream_before_offboard_s (1.2 s): on a loaded host the stream
        # may have started late, so the only refusal allowed meanwhile is that one.
        deadline = time.monotonic() + 5.0
        while True:
            started = core.request(1, "offboard_start").result(timeout=3.0)
            if started.accepted or time.monotonic() > deadline:
                break
            assert "PX4 needs more than 1 s" in started.detail, started
            time.sleep(0.1)
        assert started.accepted, started
        assert wait_until(lambda: core.link_status(1).offboard, 2.0)
        assert core.link_status(1).flight_mode == "OFFBOARD"
        stopped = core.request(1, "offboard_stop").result(timeout=3.0)
        assert stopped.accepted
        assert wait_until(lambda: core.link_status(1).flight_mode == "AUTO_LOITER", 2.0)
    assert core.link_status(1).offboard_drops == 0  # we asked for it
    commands = [(record["command"], record["params"][:3]) for record in vehicle_commands(px4)]
    assert commands == [(400, [1.0, 0.0, 0.0]), (176, [1.0, 6.0, 0.0]), (176, [1.0, 4.0, 3.0])]


@pytest.mark.faults
def test_arming_is_refused_unless_the_link_is_fresh(make_bridge, make_px4):
    core = make_bridge(**FAST_LINK)
    px4 = make_px4(core, 1)
    assert wait_until(connected(core), 5.0)
    px4.go_silent()
    time.sleep(0.8)
    result = core.request(1, "arm").result(timeout=1.0)
    assert result.outcome is CommandOutcome.REFUSED and "link not fresh" in result.detail
    assert vehicle_commands(px4) == []


@pytest.mark.parametrize(("setpoint_rate_hz", "command_rate_hz"), [(50.0, 100.0), (100.0, 30.0)])
def test_setpoint_rate_and_content_at_the_vehicle(make_bridge, make_px4, setpoint_rate_hz, command_rate_hz):
    core = make_bridge(setpoint_rate_hz=setpoint_rate_hz, command_stale_ms=500.0, **FAST_LINK)
    px4 = make_px4(core, 1)
    assert wait_until(connected(core), 5.0)
    eta = (-0.25, 0.3, 2.5)
    with CommandFeeder(core, [1], rate_hz=command_rate_hz, thrust_N=45.0, eta=eta):
        time.sleep(2.5)
        end = time.monotonic()
    setpoints = px4.records("setpoint")
    rate = rate_of(setpoints, end - 2.0, end)
    assert rate == pytest.approx(setpoint_rate_hz, rel=0.10)
    assert core.link_status(1).setpoint_rate_hz == pytest.approx(setpoint_rate_hz, rel=0.10)
    expected = expected_ned_frd_rotation(eta)
    for record in setpoints:
        assert np.allclose(quat_matrix(record["q"]), expected, atol=1e-6)  # float32 on the wire
        assert record["thrust"] == pytest.approx(45.0 / MAX_THRUST_N, rel=1e-6)
        assert (record["type_mask"], record["target_system"], record["target_component"]) == (7, 1, 1)


@pytest.mark.faults
def test_stale_commands_hover_then_land(make_bridge, make_px4, caplog):
    caplog.set_level("INFO", logger="fpr_bringup.mavlink_bridge")
    core = make_bridge(command_stale_ms=100.0, failsafe_hover_s=0.5, **FAST_LINK)
    px4 = make_px4(core, 1)
    assert wait_until(connected(core), 5.0)
    assert core.request(1, "arm").result(timeout=3.0).accepted  # a disarmed vehicle has nothing to land
    eta = (0.2, -0.1, 0.8)
    with CommandFeeder(core, [1], rate_hz=50.0, thrust_N=30.0, eta=eta) as feeder:
        time.sleep(0.5)
    stopped = feeder.last_command_at
    assert wait_until(lambda: core.link_status(1).failsafe_state == "landing", 3.0)
    lands = [record for record in vehicle_commands(px4) if record["command"] == 21]
    assert len(lands) == 1
    assert 0.1 + 0.5 <= lands[0]["t"] - stopped <= 0.1 + 0.5 + 0.3
    nose = bryant(eta)[:, 0]
    level = expected_ned_frd_rotation((0.0, 0.0, math.atan2(nose[1], nose[0])))
    hover = [record for record in px4.records("setpoint") if stopped + 0.15 < record["t"] < lands[0]["t"]]
    assert len(hover) >= 15  # still streamed at 50 Hz while hovering
    for record in hover:
        assert np.allclose(quat_matrix(record["q"]), level, atol=1e-6)
        assert record["thrust"] == pytest.approx(30.0 * math.cos(0.2) * math.cos(0.1) / MAX_THRUST_N, rel=1e-5)
    time.sleep(0.3)
    assert not [record for record in px4.records("setpoint") if record["t"] > lands[0]["t"] + 0.05]
    transitions = [record.getMessage() for record in caplog.records if "failsafe" in record.getMessage()]
    assert any("none -> stale_hover" in text for text in transitions)
    assert any("stale_hover -> land_requested" in text for text in transitions)
    assert any("land_requested -> landing" in text for text in transitions)


@pytest.mark.faults
def test_packets_from_another_system_id_are_ignored(make_bridge, make_px4):
    core = make_bridge(**FAST_LINK)
    intruder = make_px4(core, 1, system_id=7, args=("--position-ned", "9,9,9"))
    time.sleep(1.0)
    status = core.link_status(1)
    assert not status.connected and status.peer_address is None and status.link.rejected_wrong_source > 10
    assert core.telemetry(1).position_enu is None
    make_px4(core, 1, system_id=1, args=("--position-ned", "1,2,-3"))
    assert wait_until(connected(core), 5.0)
    with CommandFeeder(core, [1], rate_hz=50.0):
        for _ in range(10):
            time.sleep(0.1)
            assert core.telemetry(1).position_enu == pytest.approx((2.0, 1.0, 3.0))
    assert intruder.records("setpoint") == [] and intruder.records("heartbeat_in") == []


@pytest.mark.faults
@pytest.mark.parametrize(("responder_key", "accepted"), [(KEY_HEX, True), (None, False), (OTHER_KEY_HEX, False)])
def test_signing_is_enforced(make_bridge, make_px4, responder_key, accepted):
    core = make_bridge(vehicle_overrides={"signing_key": bytes.fromhex(KEY_HEX)}, **FAST_LINK)
    px4 = make_px4(core, 1, args=("--signing-key", responder_key) if responder_key else ())
    assert wait_until(connected(core), 2.0) == accepted
    status = core.link_status(1)
    if accepted:
        assert status.link.rejected_signature == 0
        assert wait_until(lambda: px4.records("heartbeat_in"), 3.0)
        assert all(record["signed"] for record in px4.records("heartbeat_in"))
    else:
        assert status.link.rejected_signature > 5 and status.link.messages_accepted == 0
        assert status.peer_address is None


@pytest.mark.faults
def test_a_dead_link_is_detected_within_the_timeout(make_bridge, make_px4):
    core = make_bridge(**FAST_LINK)  # link_timeout_s = 1.0
    px4 = make_px4(core, 1)
    assert wait_until(connected(core), 5.0)
    px4.go_silent()
    silent_at = time.monotonic()
    assert wait_until(lambda: not core.link_status(1).connected, 2.0)
    # lost 1.0 s after the last heartbeat, which came at most one heartbeat period (0.2 s) before
    assert 1.0 - 0.2 - 0.05 <= time.monotonic() - silent_at <= 1.0 + 0.1
    assert "link lost" in core.link_status(1).last_event
    px4.resume()
    assert wait_until(connected(core), 2.0)


@pytest.mark.faults
def test_a_denied_command_reports_the_denial_and_that_no_reason_came(make_bridge, make_px4):
    core = make_bridge(**FAST_LINK)
    make_px4(core, 1, args=("--deny", "arm"))
    assert wait_until(connected(core), 5.0)
    result = core.request(1, "arm").result(timeout=3.0)
    assert result.outcome is CommandOutcome.DENIED and "the vehicle gave no reason" in result.detail
    assert (result.mav_result, result.mav_result_name) == (2, "MAV_RESULT_DENIED")
    assert not core.link_status(1).armed


@pytest.mark.faults
def test_an_unanswered_command_times_out_after_its_retries(make_bridge, make_px4):
    core = make_bridge(link_timeout_s=1.0, arm_max_heartbeat_age_s=0.6, ack_timeout_s=0.2, command_attempts=2)
    px4 = make_px4(core, 1)
    assert wait_until(connected(core), 5.0)
    px4.go_silent()
    started = time.monotonic()
    result = core.request(1, "disarm").result(timeout=3.0)
    assert result.outcome is CommandOutcome.TIMEOUT and "2 attempt(s)" in result.detail
    assert 0.4 <= time.monotonic() - started <= 0.6


@pytest.mark.faults
def test_a_vehicle_dropping_out_of_offboard_is_reported(make_bridge, make_px4):
    core = make_bridge(**FAST_LINK)
    make_px4(core, 1, args=("--drop-offboard-after", "0.5"))
    assert wait_until(connected(core), 5.0)
    assert core.request(1, "arm").result(timeout=3.0).accepted
    with CommandFeeder(core, [1], rate_hz=50.0):
        start_offboard(core)
        assert wait_until(lambda: not core.link_status(1).offboard, 2.0)
        status = core.link_status(1)
    assert status.offboard_drops == 1 and status.flight_mode == "POSCTL"
    assert "left offboard" in status.last_event


@pytest.mark.faults
@pytest.mark.slow
def test_three_vehicles_with_one_dead_the_others_keep_their_rate(make_bridge, make_px4):
    core = make_bridge(count=3, setpoint_rate_hz=50.0, **FAST_LINK)
    px4s = [make_px4(core, drone) for drone in (1, 2, 3)]
    assert wait_until(lambda: all(core.link_status(drone).connected for drone in (1, 2, 3)), 5.0)
    with CommandFeeder(core, [1, 2, 3], rate_hz=50.0):
        time.sleep(1.0)
        px4s[1].kill()
        killed = time.monotonic()
        assert wait_until(lambda: not core.link_status(2).connected, 2.0)
        time.sleep(max(0.0, killed + 2.5 - time.monotonic()))
        end = time.monotonic()
        for drone in (1, 3):
            assert core.link_status(drone).connected
            assert core.link_status(drone).setpoint_rate_hz == pytest.approx(50.0, rel=0.10)
    for px4 in (px4s[0], px4s[2]):
        assert rate_of(px4.records("setpoint"), killed, end) == pytest.approx(50.0, rel=0.10)


@pytest.mark.faults
@pytest.mark.parametrize("force", [False, True])
def test_emergency_stop_for_all_lands_or_force_disarms(make_bridge, make_px4, force):
    core = make_bridge(count=2, **FAST_LINK)
    px4s = [make_px4(core, drone) for drone in (1, 2)]
    assert wait_until(lambda: core.link_status(1).connected and core.link_status(2).connected, 5.0)
    with CommandFeeder(core, [1, 2], rate_hz=50.0):
        time.sleep(0.3)
        results = [future.result(timeout=3.0) for future in core.request(ALL_DRONES, "emergency_stop", force=force)]
        stopped = time.monotonic()
        time.sleep(0.3)
        assert all(result.accepted for result in results), results
        for drone, px4 in zip((1, 2), px4s, strict=True):
            assert core.link_status(drone).failsafe_state == "emergency_stop"
            assert not [record for record in px4.records("setpoint") if record["t"] > stopped + 0.05]
            command = vehicle_commands(px4)[-1]
            if force:
                assert (command["command"], command["params"][:2]) == (400, [0.0, 21196.0])
            else:
                assert command["command"] == 21
        assert core.request(1, "arm").result(timeout=3.0).accepted  # re-arming clears the latch
        assert wait_until(lambda: core.link_status(1).failsafe_state == "none", 1.0)
        assert core.link_status(2).failsafe_state == "emergency_stop"


@pytest.mark.faults
@pytest.mark.parametrize("mav_result", [1, 2, 4])  # TEMPORARILY_REJECTED, DENIED, FAILED
def test_a_refused_command_carries_the_reason_and_the_next_commands_are_answered(make_bridge, make_px4, mav_result):
    core = make_bridge(**FAST_LINK)
    reason = "Disarming denied: not landed"
    make_px4(core, 1, args=("--deny", "disarm", "--deny-result", str(mav_result), "--deny-reason", reason))
    assert wait_until(connected(core), 5.0)
    refused = core.request(1, "disarm").result(timeout=3.0)
    assert refused.outcome is CommandOutcome.DENIED and refused.mav_result == mav_result
    assert reason in refused.detail and "\t" not in refused.detail, refused.detail
    assert reason in core.link_status(1).last_vehicle_notice
    assert core.request(1, "land").result(timeout=3.0).accepted
    assert core.request(1, "emergency_stop").result(timeout=3.0).accepted


@pytest.mark.faults
def test_a_dropped_ack_times_out_and_emergency_stop_still_goes_through(make_bridge, make_px4):
    core = make_bridge(link_timeout_s=1.0, arm_max_heartbeat_age_s=0.6, ack_timeout_s=0.2, command_attempts=2)
    px4 = make_px4(core, 1, args=("--drop-ack", "arm"))
    assert wait_until(connected(core), 5.0)
    result = core.request(1, "arm").result(timeout=3.0)
    assert result.outcome is CommandOutcome.TIMEOUT and "2 attempt(s)" in result.detail
    assert [record["confirmation"] for record in vehicle_commands(px4)] == [0, 1]  # re-sent once, confirmation 1
    assert core.request(1, "emergency_stop").result(timeout=3.0).accepted


@pytest.mark.faults
def test_the_failsafe_landing_ends_when_the_vehicle_disarms(make_bridge, make_px4):
    core = make_bridge(command_stale_ms=100.0, failsafe_hover_s=0.3, **FAST_LINK)
    make_px4(core, 1, args=("--land-disarm-after", "0.5"))
    assert wait_until(connected(core), 5.0)
    assert core.request(1, "arm").result(timeout=3.0).accepted
    with CommandFeeder(core, [1], rate_hz=50.0):
        start_offboard(core)
    assert wait_until(lambda: core.link_status(1).failsafe_state == "landing", 3.0)
    # the fake PX4 lands, disarms and reports OFFBOARD again, as PX4 does
    assert wait_until(lambda: core.link_status(1).failsafe_state == "no_command", 3.0), core.link_status(1)
    status = core.link_status(1)
    assert not status.armed and status.offboard and status.flight_mode == "OFFBOARD"
    assert "disarmed" in status.last_event
    assert core.request(1, "offboard_start").result(timeout=1.0).outcome is CommandOutcome.REFUSED


@pytest.mark.faults
@pytest.mark.parametrize("configure_streams", [True, False])
def test_only_the_used_streams_stay_on(make_bridge, make_px4, configure_streams):
    core = make_bridge(configure_streams=configure_streams, telemetry_stream_rate_hz=20.0, **FAST_LINK)
    px4 = make_px4(core, 1, args=("--px4-streams",))
    assert wait_until(connected(core), 5.0)
    if not configure_streams:
        time.sleep(1.0)
        assert [record for record in px4.records("command") if record["command"] == 511] == []
        return
    unused = {name for name in PX4_EXTRA_STREAMS}
    wanted = {"ATTITUDE_QUATERNION": 1 / 20.0, "LOCAL_POSITION_NED": 1 / 20.0, "SYS_STATUS": 1.0}

    def periods():
        return {record["name"]: record["period_s"] for record in px4.records("stream")}

    assert wait_until(lambda: set(periods()) == unused | set(wanted), 10.0), periods()
    assert all(periods()[name] is None for name in unused)
    assert {name: periods()[name] for name in wanted} == pytest.approx(wanted)
    before = core.link_status(1).unused_messages
    time.sleep(0.5)
    status = core.link_status(1)
    assert status.unused_messages - before <= 2  # the floods stopped
    assert status.streams_configured == len(unused) + len(wanted) and status.stream_requests_refused == 0
    assert wait_until(lambda: core.telemetry(1).position_enu is not None, 2.0)


REASON = "Command denied: preflight check"
STREAM_MESSAGE_IDS = {31, 32, 1}  # ATTITUDE_QUATERNION, LOCAL_POSITION_NED, SYS_STATUS


def feed_frozen(core, clock, seconds):
    """Commands and ticks on the frozen core's clock, 50 Hz for `seconds` of its time."""
    for _ in range(round(seconds / 0.02)):
        clock.now += 0.02
        core.on_command(1, 30.0, (0.0, 0.0, 0.0))
        core.tick()


@pytest.mark.faults
@pytest.mark.parametrize(("first", "second", "denied"), [
    (("land", False), ("emergency_stop", False), "land"),  # the same NAV_LAND: sent again, answered anew
    (("disarm", False), ("disarm", True), "disarm"),  # MAV_CMD 400 again, forced
    (("offboard_start", False), ("offboard_stop", False), "offboard"),  # MAV_CMD 176 again, Hold
    (("disarm", False), ("emergency_stop", True), "disarm"),  # a forced e-stop while the disarm's reason is awaited
], ids=["emergency_stop after land", "forced disarm after disarm", "offboard_stop after offboard_start",
        "forced emergency_stop after disarm"])
def test_a_command_after_a_refusal_is_sent_and_answered_on_its_own(frozen_bridge, make_px4, first, second, denied):
    core, clock = frozen_bridge()
    px4 = make_px4(core, 1, args=("--deny", denied, "--deny-count", "1", "--deny-reason", REASON,
                                  "--deny-reason-delay", "0.05"))
    assert tick_until(core, connected(core))
    if first[0] == "offboard_start":
        feed_frozen(core, clock, 1.4)  # stream_before_offboard_s, on the core's clock
    refused = core.request(1, *first)
    # The reason follows the refusing ACK: once it is in, the refusal is waiting for it, with the clock stopped.
    assert tick_until(core, lambda: REASON in core.link_status(1).last_vehicle_notice)
    assert not refused.done()
    answer = core.request(1, *second)
    assert tick_until(core, answer.done)
    assert answer.result().accepted, answer.result()
    clock.now += REASON_WAIT_S + 0.01
    core.tick()
    result = refused.result(timeout=0)
    assert result.outcome is CommandOutcome.DENIED and REASON in result.detail, result
    sent = [record["command"] for record in vehicle_commands(px4)]
    assert len(sent) == 2 and sent[0] == sent[1], sent  # the second went out, under the same MAV_CMD


@pytest.mark.faults
@pytest.mark.parametrize(("delay_s", "included"), [(0.1, True), (0.4, False)])
def test_a_refusal_waits_for_a_reason_that_follows_its_ack(make_bridge, make_px4, delay_s, included):
    core = make_bridge(**FAST_LINK)
    make_px4(core, 1, args=("--deny", "arm", "--deny-reason", REASON, "--deny-reason-delay", str(delay_s)))
    assert wait_until(connected(core), 5.0)
    result = core.request(1, "arm").result(timeout=3.0)
    assert result.outcome is CommandOutcome.DENIED
    assert (REASON in result.detail) == included, result.detail
    assert ("the vehicle gave no reason" in result.detail) == (not included), result.detail
    assert wait_until(lambda: REASON in core.link_status(1).last_vehicle_notice, 2.0)  # it came, and is logged


@pytest.mark.faults
def test_an_arm_sent_before_an_emergency_stop_does_not_release_it(make_bridge, make_px4):
    core = make_bridge(link_timeout_s=1.0, arm_max_heartbeat_age_s=0.6, ack_timeout_s=3.0, command_attempts=1)
    px4 = make_px4(core, 1, args=("--delay-ack", "arm", "--ack-delay", "1.0"))
    assert wait_until(connected(core), 5.0)
    with CommandFeeder(core, [1], rate_hz=50.0):
        assert wait_until(lambda: core.link_status(1).failsafe_state == "none", 2.0)
        early_arm = core.request(1, "arm")
        stop = core.request(1, "emergency_stop").result(timeout=3.0)
        assert stop.accepted and not early_arm.done(), stop
        assert early_arm.result(timeout=3.0).accepted  # PX4 armed, as asked before the stop
        assert core.link_status(1).failsafe_state == "emergency_stop"
        land_at = [record["t"] for record in vehicle_commands(px4) if record["command"] == 21][0]
        assert not [record for record in px4.records("setpoint") if record["t"] > land_at]
        assert core.request(1, "arm").result(timeout=3.0).accepted  # asked for after the stop: releases it
        assert wait_until(lambda: core.link_status(1).failsafe_state == "none", 2.0)


@pytest.mark.faults
def test_a_vehicle_that_disarms_while_asked_to_land_ends_the_failsafe(make_bridge, make_px4):
    core = make_bridge(command_stale_ms=100.0, failsafe_hover_s=0.3, **FAST_LINK)
    px4 = make_px4(core, 1, args=("--deny", "land"))  # disarmed: PX4 refuses to land, there is nothing to land
    assert wait_until(connected(core), 5.0)
    with CommandFeeder(core, [1], rate_hz=50.0):
        time.sleep(0.3)
    assert wait_until(lambda: [r for r in vehicle_commands(px4) if r["command"] == 21], 3.0)
    assert wait_until(lambda: core.link_status(1).failsafe_state == "no_command", 3.0), core.link_status(1)
    assert "disarmed" in core.link_status(1).last_event
    asked = len(vehicle_commands(px4))
    time.sleep(1.0)
    assert len(vehicle_commands(px4)) == asked  # not asked to land again
    assert core.link_status(1).failsafe_state == "no_command"


def stream_requests(px4):
    return [record for record in px4.records("command") if record["command"] == 511]


@pytest.mark.faults
def test_unanswered_stream_requests_are_asked_again(make_bridge, make_px4):
    core = make_bridge(link_timeout_s=1.0, arm_max_heartbeat_age_s=0.6, ack_timeout_s=0.2, command_attempts=2)
    px4 = make_px4(core, 1, args=("--drop-ack", "message_interval"))
    assert wait_until(lambda: len(stream_requests(px4)) >= 6, 10.0), stream_requests(px4)
    time.sleep(1.0)
    asked = [round(record["params"][0]) for record in stream_requests(px4)]
    assert sorted(asked) == sorted(list(STREAM_MESSAGE_IDS) * 2), asked  # each wanted stream, command_attempts times
    assert core.link_status(1).streams_configured == 0


@pytest.mark.faults
def test_a_late_stream_ack_is_credited_to_no_request(make_bridge, make_px4):
    # Every SET_MESSAGE_INTERVAL is answered 0.6 s late, after its 0.4 s deadline: no answer may be taken for
    # the next request's, so none is configured and each is asked command_attempts times.
    core = make_bridge(link_timeout_s=1.0, arm_max_heartbeat_age_s=0.6, ack_timeout_s=0.4, command_attempts=2)
    px4 = make_px4(core, 1, args=("--delay-ack", "message_interval", "--ack-delay", "0.6"))
    assert wait_until(lambda: len(stream_requests(px4)) >= 6, 15.0), stream_requests(px4)
    time.sleep(1.5)
    asked = [round(record["params"][0]) for record in stream_requests(px4)]
    assert sorted(asked) == sorted(list(STREAM_MESSAGE_IDS) * 2), asked
    assert core.link_status(1).streams_configured == 0

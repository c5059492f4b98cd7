"""The simulator MAVLink API link and its lockstep against the project's fake PX4 (127.0.0.1): protocol, misbehaving
peers."""
import math

import numpy as np
import pytest

from fpr_sim.px4.hil_link import ARMED_FLAG, BARO_FIELDS, HilLink, HilLockstep, HilPeerError
from fpr_sim.px4.sensor_models import BaroSample, GpsSample

from fake_px4_hil import FakePx4Hil

LEVEL_ACCEL = (0.0, 0.0, -9.81)


@pytest.fixture
def rig(request):
    """rig(n, peerI={options}, after_boot={"peerI": {misbehaviour}}) -> (lockstep, peers), booted, counters zero."""
    made = []

    def build(count=3, timeout=2.0, late=0.05, boot=True, after_boot=None, **per_peer):
        after_boot = after_boot or {}
        links = [HilLink(f"px4 instance {i}", 0) for i in range(count)]
        peers = [FakePx4Hil(link.port, **per_peer.get(f"peer{i}", {})) for i, link in enumerate(links)]
        for peer in peers:
            peer.start()
        lockstep = HilLockstep(links, answer_timeout_s=timeout, late_after_s=late)
        made.append((lockstep, peers))
        lockstep.connect(5.0)
        if boot:
            boot_up(lockstep)
        for peer, link in zip(peers, links):  # misbehave from here on; count from zero
            for name, value in after_boot.get(f"peer{links.index(link)}", {}).items():
                setattr(peer, name, value if name not in ("drop_after", "disconnect_after") else peer.sensors + value)
            link.stats = type(link.stats)()
        return lockstep, peers

    yield build
    for lockstep, peers in made:
        for peer in peers:
            peer.stop()
        lockstep.close()
        for peer in peers:
            peer.join(2.0)


def boot_up(lockstep):
    """Step at 1 us until every instance has answered once (PX4's boot); the tests' own steps start at 4000 us."""
    for k in range(1, 2000):
        step(lockstep, k)
        if lockstep.booted:
            lockstep.exchanges = lockstep.late_exchanges = 0
            return
    raise AssertionError("the fake PX4s never answered")


def step(lockstep, time_usec, gyro=(0.0, 0.0, 0.0), **extra):
    for link in lockstep.links:
        link.send_sensor(time_usec, LEVEL_ACCEL, gyro, **extra)
    return lockstep.exchange(time_usec)


def test_every_instance_answers_each_step_with_its_stamp_and_the_hover_output(rig):
    lockstep, peers = rig()
    for k in range(1, 21):
        answers = step(lockstep, 4000 * k)
        assert [a.time_usec for a in answers] == [4000 * k] * 3
        for answer in answers:
            np.testing.assert_allclose(answer.controls[:4], 0.4, atol=1e-6)  # level, at rest: pure hover
            assert answer.armed and answer.lockstep
    assert all(link.stats.answers == 20 for link in lockstep.links)
    assert all(peer.error is None for peer in peers)


def test_sensor_fields_units_and_flags_reach_px4_as_mavlink_defines_them(rig):
    lockstep, peers = rig(count=1)
    link = lockstep.links[0]
    baro = BaroSample(pressure_pa=95000.0, altitude_m=500.0, temperature_c=11.7)
    link.send_sensor(4000, (0.1, -0.2, -9.7), (0.01, 0.02, -0.03), mag_frd=(0.2, 0.01, 0.43), baro=baro)
    link.send_gps(4000, GpsSample(47.3977420, 8.5455940, 488.25, np.array([1.0, -1.0, 0.5])))
    link.send_heartbeat()
    lockstep.exchange(4000)
    step(lockstep, 8000)
    sensors = [m for m in peers[0].received if m.get_type() == "HIL_SENSOR" and m.time_usec >= 4000]
    sensor, later = sensors[:2]
    assert (sensor.time_usec, sensor.id) == (4000, 0)
    np.testing.assert_allclose([sensor.xacc, sensor.yacc, sensor.zacc], (0.1, -0.2, -9.7), rtol=1e-6)
    np.testing.assert_allclose([sensor.xmag, sensor.ymag, sensor.zmag], (0.2, 0.01, 0.43), rtol=1e-6)
    assert sensor.abs_pressure == pytest.approx(950.0)  # hPa
    assert (sensor.pressure_alt, sensor.fields_updated) == (pytest.approx(500.0), 0b111111111 | BARO_FIELDS)
    assert later.fields_updated == 0b111111  # accel + gyro only: PX4 takes no stale mag or baro
    gps = next(m for m in peers[0].received if m.get_type() == "HIL_GPS")
    assert (gps.lat, gps.lon, gps.alt) == (473977420, 85455940, 488250)  # degE7, mm
    assert (gps.vn, gps.ve, gps.vd, gps.fix_type) == (100, -100, 50, 3)  # cm/s, 3D fix
    assert gps.cog == round((math.degrees(math.atan2(-1.0, 1.0)) % 360.0) * 100)
    assert any(m.get_type() == "HEARTBEAT" for m in peers[0].received)


def test_the_fake_controller_answers_a_roll_rate_with_a_restoring_roll_torque(rig):
    lockstep, _ = rig(count=1)
    answer = step(lockstep, 4000, gyro=(0.5, 0.0, 0.0))[0]  # rolling right (FRD)
    motors = answer.controls[:4]
    # Rolling right (right side down): the right rotors (0 front-right, 3 rear-right) push harder.
    assert motors[0] + motors[3] > motors[1] + motors[2]


def test_a_slow_instance_is_waited_for_and_counted_late(rig):
    lockstep, _ = rig(after_boot={"peer1": {"delay_s": 0.2}})
    for k in range(1, 4):
        answers = step(lockstep, 4000 * k)
        assert all(a is not None and a.time_usec == 4000 * k for a in answers)
    assert lockstep.links[1].stats.late_answers == 3
    assert lockstep.late_share == 1.0


def test_an_instance_that_stops_answering_is_named_never_a_hang(rig):
    lockstep, _ = rig(timeout=0.3, after_boot={"peer2": {"drop_after": 2}})
    step(lockstep, 4000)
    step(lockstep, 8000)
    with pytest.raises(HilPeerError, match=r"px4 instance 2 \(TCP \d+\): no HIL_ACTUATOR_CONTROLS.*12000 us"):
        step(lockstep, 12000)


def test_an_instance_that_disconnects_is_named(rig):
    lockstep, _ = rig(after_boot={"peer0": {"disconnect_after": 1}})
    step(lockstep, 4000)
    with pytest.raises(HilPeerError, match=r"px4 instance 0 .*closed the connection"):
        for k in range(2, 6):
            step(lockstep, 4000 * k)


@pytest.mark.parametrize("lie, counter", [("ahead", "lies"), ("nan", "lies"), ("stale", "stale_answers")])
def test_lying_answers_are_counted_and_skipped_for_the_true_one(rig, lie, counter):
    lockstep, _ = rig(count=1, after_boot={"peer0": {"lie": lie}})
    for k in range(1, 4):
        answer = step(lockstep, 4000 * k)[0]
        assert answer.time_usec == 4000 * k and np.all(np.isfinite(answer.controls))
    assert getattr(lockstep.links[0].stats, counter) == 3


def test_garbage_bytes_are_counted_and_the_answer_still_taken(rig):
    lockstep, _ = rig(count=1, after_boot={"peer0": {"garbage": True}})
    for k in range(1, 4):
        assert step(lockstep, 4000 * k)[0].time_usec == 4000 * k
    assert lockstep.links[0].stats.garbage_bytes > 0


def test_a_booting_instance_lets_the_clock_run_until_it_answers_then_is_waited_for(rig):
    lockstep, peers = rig(boot=False, peer1={"boot_silence": 5})
    seen = [step(lockstep, 4000 * k)[1] for k in range(1, 30)]
    first = next(k for k, answer in enumerate(seen) if answer is not None)
    assert first >= 5 and peers[1].sensors == 29
    assert all(answer is not None for answer in seen[first:])  # once up, never skipped again
    assert lockstep.booted


def test_disarmed_outputs_are_zero_and_flagged(rig):
    lockstep, _ = rig(count=1, boot=False, peer0={"armed": False})
    boot_up(lockstep)
    answer = step(lockstep, 4000)[0]
    assert not answer.armed and not np.any(answer.controls)
    assert ARMED_FLAG == 128


def test_no_px4_connecting_is_reported_by_name():
    link = HilLink("px4 instance 1", 0)
    try:
        with pytest.raises(HilPeerError, match=r"px4 instance 1 \(TCP \d+\): PX4 did not connect within 0.2 s"):
            HilLockstep([link], 1.0, 0.05).connect(0.2)
    finally:
        link.close()


def test_a_port_in_use_is_refused_by_name():
    first = HilLink("px4 instance 0", 0)
    try:
        with pytest.raises(HilPeerError, match=f"px4 instance 9: cannot listen on TCP 127.0.0.1:{first.port}"):
            HilLink("px4 instance 9", first.port)
    finally:
        first.close()

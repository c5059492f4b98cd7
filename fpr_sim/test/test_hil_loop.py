"""The plant in lockstep with three fake PX4s: held until armed, sensors at their rates and stamps, PX4's outputs fly
it, a sign error of the plant's mixer shows, HIL_STATE_QUATERNION is the noise-free truth."""
import time

import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.trajectory import Mission
from fpr_sim.loop.closed_loop import initial_coordinates
from fpr_sim.px4.hil_config import HilConfig
from fpr_sim.px4.hil_link import HilLink, HilLockstep, HilPeerError
from fpr_sim.px4.hil_loop import START_TIME_US, Px4Loop
from fpr_sim.plant.plant import Plant
from fpr_sim.px4 import rotor_model
from fpr_sim.px4.sensor_models import GeodeticProjection

from fake_px4_hil import FakePx4Hil

PARAMS = RobotParameters.from_yaml(config_path("params.yaml"))
CONFIG = HilConfig.from_yaml(config_path("px4_sitl.yaml", "fpr_sim"))
SPIN_ETA_RATES = np.array([0.4, -0.3, 0.3])  # rad/s of each drone's Bryant angles at the start: a disturbance
# PX4 FRD / NED from the suite's FLU / ENU, by hand (apart from fpr_control.interface.frames, which the code uses).
FRD_FROM_FLU = np.diag([1.0, -1.0, -1.0])
NED_FROM_ENU = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


@pytest.fixture
def loop(request):
    made = []

    def build(**peer_options):
        links = [HilLink(f"px4 instance {i}", 0) for i in range(3)]
        peers = [FakePx4Hil(link.port, **peer_options) for link in links]
        for peer in peers:
            peer.start()
        lockstep = HilLockstep(links, answer_timeout_s=2.0, late_after_s=0.05, boot_wait_s=2.0)
        lockstep.connect(5.0)
        plant = Plant(PARAMS)
        made.append((lockstep, peers))
        state = plant.to_internal(*initial_coordinates(PARAMS, Mission.from_yaml(config_path("mission_short.yaml"))))
        return Px4Loop(plant, PARAMS, CONFIG, lockstep), state, peers

    yield build
    for lockstep, peers in made:
        for peer in peers:
            peer.stop()
        lockstep.close()


def run(px4, state, steps):
    out = state.copy()
    moved = [px4.step(out, out) for _ in range(steps)]
    return out, moved


def test_the_plant_is_held_while_px4_is_disarmed_and_the_clock_runs(loop):
    px4, state, peers = loop(armed=False)
    out, moved = run(px4, state, 400)
    assert not any(moved) and px4.holding
    np.testing.assert_array_equal(out, state)
    assert px4.time_us == START_TIME_US + 400 * 1000
    received_messages(peers[0], states=20)   # 0.4 s at 50 Hz: the reader may still be taking the last ones
    sensors = [m for m in peers[0].received if m.get_type() == "HIL_SENSOR"]
    assert [m.time_usec for m in sensors] == [START_TIME_US + 4000 * k for k in range(1, 101)]
    counts = {
        kind: sum(m.get_type() == kind for m in peers[0].received) for kind in ("HIL_GPS", "HIL_STATE_QUATERNION")
    }
    assert counts == {"HIL_GPS": 4, "HIL_STATE_QUATERNION": 20}  # 0.4 s at 10 Hz and 50 Hz
    assert sum(m.fields_updated & 0b111000000 == 0b111000000 for m in sensors) == 20  # mag at 50 Hz
    assert sum(m.fields_updated & 0b1101000000000 == 0b1101000000000 for m in sensors) == 8  # baro at 20 Hz
    accel = np.mean([[m.xacc, m.yacc, m.zacc] for m in sensors], axis=0)
    assert np.linalg.norm(accel) == pytest.approx(PARAMS.gravity, abs=0.01)  # at rest: 1 g
    assert np.all(px4.wrench()[0] == 0.0)


def test_armed_px4_outputs_become_rotor_thrust_and_the_plant_moves(loop):
    px4, state, _ = loop(hover_output=0.4)
    out, moved = run(px4, state, 200)
    # Held until the first armed answers, which come with the first IMU sample (4 ms: 4 plant steps); from
    # then on it moves at every step.
    first_answer = round(PARAMS.control_rate_hz / CONFIG.sensors.imu_rate_hz)
    assert first_answer == 4 and not any(moved[:first_answer])
    assert all(moved[moved.index(True):]) and not px4.holding
    assert all(moved[8:]) and not np.array_equal(out, state)
    u1, _ = px4.wrench()
    # 0.2 s = 10 motor time constants after the first answer at 4 ms: thrust ~ 4 x 15 N x 0.4
    np.testing.assert_allclose(u1, 24.0, rtol=1e-3)


def test_a_px4_that_dies_mid_flight_is_named(loop):
    px4, state, peers = loop(hover_output=0.4)
    run(px4, state, 20)
    peers[1].disconnect_after = peers[1].sensors
    with pytest.raises(HilPeerError, match="px4 instance 1"):
        run(px4, state, 20)


def spinning(px4, state):
    """`state` with every drone turning at SPIN_ETA_RATES (the rest at rest)."""
    q, _ = px4.plant.to_paper(state)
    q_dot = np.zeros(18)
    q_dot[9:] = np.tile(SPIN_ETA_RATES, 3)
    return px4.plant.to_internal(q, q_dot)


def assert_the_fake_px4s_damp_the_spin(px4, state, steps=300):
    """0.3 s after the spin, PX4's rate loops (through the plant's mixer) have slowed every drone's body rates."""
    start = np.abs(px4.plant.ground_truth(state).drone_angular_velocities).max()
    out, _ = run(px4, state, steps)
    end = np.abs(px4.plant.ground_truth(out).drone_angular_velocities).max()
    assert end < 0.5 * start, f"body rates grew from {start:.3f} to {end:.3f} rad/s"


def test_the_fake_px4s_rate_loops_damp_a_spin_through_the_plants_mixer(loop):
    px4, state, _ = loop(hover_output=0.4)
    assert_the_fake_px4s_damp_the_spin(px4, spinning(px4, state))


@pytest.mark.parametrize("mistake", ["yaw reaction", "left and right", "front and rear"])
def test_a_sign_error_in_the_plants_mixer_fails_the_hil_test(loop, monkeypatch, mistake):
    """The fake PX4s allocate with PX4's geometry of their own (px4_control_allocation): a wrong sign in the
    plant's mapping of the outputs to torques no longer cancels out, it turns a rate loop into positive feedback."""
    if mistake == "yaw reaction":
        monkeypatch.setattr(rotor_model, "SPIN", -rotor_model.SPIN)
    else:
        flip = [1.0, -1.0] if mistake == "left and right" else [-1.0, 1.0]
        monkeypatch.setattr(rotor_model, "ROTOR_DIRECTIONS_FRD", rotor_model.ROTOR_DIRECTIONS_FRD * flip)
    px4, state, _ = loop(hover_output=0.4)
    with pytest.raises(AssertionError, match="body rates grew"):
        assert_the_fake_px4s_damp_the_spin(px4, spinning(px4, state))


def received_messages(peer, states: int, timeout_s: float = 5.0) -> tuple[dict, list]:
    """The peer's messages by (type, HIL time) and its HIL_STATE_QUATERNION ones, once `states` of those are in: its
    reader thread may still be taking the last one off the socket when the loop's steps are done."""
    deadline = time.monotonic() + timeout_s
    while True:
        received = {(m.get_type(), m.time_usec): m for m in list(peer.received) if m.get_type() != "HEARTBEAT"}
        found = [m for (kind, _), m in received.items() if kind == "HIL_STATE_QUATERNION"]
        if len(found) >= states or time.monotonic() > deadline:
            assert len(found) == states, f"{len(found)} HIL_STATE_QUATERNION messages, expected {states}"
            return received, found
        time.sleep(0.01)


@pytest.mark.parametrize("misbehaviour", [{}, {"lie": "ahead", "garbage": True}, {"lie": "stale", "delay_s": 0.003}],
                         ids=["honest", "lying-garbled", "stale-slow"])
def test_hil_state_quaternion_is_the_noise_free_truth_and_hil_sensor_and_hil_gps_keep_their_noise(loop, misbehaviour):
    sensors = CONFIG.sensors
    assert min(sensors.accel_noise, sensors.gyro_noise, sensors.gps_position_noise, sensors.gps_velocity_noise) > 0
    px4, state, peers = loop(hover_output=0.4, **misbehaviour)  # whatever PX4 answers, the truth it is sent holds
    truths = {}  # HIL time (us) -> the plant's ground truth of the state whose sensors were sent then
    exchange = px4.exchange

    def recording_exchange(sent_state):
        truths[px4.time_us] = px4.plant.ground_truth(sent_state)
        exchange(sent_state)

    px4.exchange = recording_exchange
    run(px4, spinning(px4, state), 200)
    projection = GeodeticProjection(CONFIG.home)
    gravity_enu = np.array([0.0, 0.0, -PARAMS.gravity])
    interval_s = 1.0 / sensors.imu_rate_hz
    gyro_noise, gps_errors = [], []
    for i, peer in enumerate(peers):
        received, states = received_messages(peer, states=10)  # 0.2 s at 50 Hz
        for message in states:
            truth, before = truths[message.time_usec], truths[message.time_usec - round(interval_s * 1e6)]
            rotation, omega = truth.drone_rotations[i], truth.drone_angular_velocities[i]
            w, x, y, z = message.attitude_quaternion
            attitude_ned_frd = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                                         [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                                         [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
            np.testing.assert_allclose(attitude_ned_frd, NED_FROM_ENU @ rotation @ FRD_FROM_FLU, atol=1e-6)
            rates = [message.rollspeed, message.pitchspeed, message.yawspeed]
            np.testing.assert_allclose(rates, FRD_FROM_FLU @ omega, rtol=1e-6, atol=1e-7)  # float32
            assert np.abs(rates).max() > 0.05  # the drones turn: the truth is not trivially zero
            # The integer fields: the truth to their resolution (degE7, mm, cm/s, mG).
            latitude, longitude, altitude = projection.to_geodetic(truth.drone_positions[i])
            velocity_ned = NED_FROM_ENU @ truth.drone_velocities[i]
            acceleration = (truth.drone_velocities[i] - before.drone_velocities[i]) / interval_s
            specific_force_frd = FRD_FROM_FLU @ rotation.T @ (acceleration - gravity_enu)
            for value, exact in [(message.lat, latitude * 1e7), (message.lon, longitude * 1e7),
                                 (message.alt, altitude * 1e3), *zip((message.vx, message.vy, message.vz),
                                                                     velocity_ned * 100.0),
                                 *zip((message.xacc, message.yacc, message.zacc),
                                      specific_force_frd / 9.80665 * 1000.0)]:
                assert abs(value - exact) <= 0.5 + 1e-6, (value, exact)
            sensor = received["HIL_SENSOR", message.time_usec]
            gyro_noise += (np.array([sensor.xgyro, sensor.ygyro, sensor.zgyro]) - rates).tolist()
        for (kind, stamp), message in received.items():
            if kind == "HIL_GPS":
                position = projection.to_enu(message.lat * 1e-7, message.lon * 1e-7, message.alt * 1e-3)
                gps_errors.append(np.linalg.norm(position - truths[stamp].drone_positions[i]))
    # HIL_SENSOR's gyro is the truth plus its noise (float32 rounding aside), HIL_GPS off by its noise.
    assert np.std(gyro_noise) == pytest.approx(sensors.gyro_noise, rel=0.3), np.std(gyro_noise)
    assert len(gps_errors) == 6 and np.mean(gps_errors) > 0.5 * sensors.gps_position_noise, gps_errors

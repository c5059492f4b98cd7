"""Sensor models against closed forms: +g at rest in FRD, known rotations, the magnetic field, ISA, GPS round trip,
seeds."""
import math

import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.rotations import bryant_rotation
from fpr_control.maths.trajectory import Mission
from fpr_sim.loop.closed_loop import initial_coordinates
from fpr_sim.px4.hil_config import HilConfig
from fpr_sim.plant.plant import Plant
from fpr_sim.px4.sensor_models import DroneSensors, GeodeticProjection, earth_field_ned, isa_pressure

G = 9.81
CONFIG = HilConfig.from_yaml(config_path("px4_sitl.yaml", "fpr_sim"))
QUIET = CONFIG.sensors.__class__(**{**CONFIG.sensors.__dict__, "accel_noise": 0.0, "gyro_noise": 0.0,
                                    "mag_noise": 0.0, "baro_noise": 0.0, "gps_position_noise": 0.0,
                                    "gps_velocity_noise": 0.0})


def sensors(config=QUIET, index=0):
    return DroneSensors(config, CONFIG.home, index, G)


def test_accelerometer_reads_one_g_upwards_in_frd_at_rest_level():
    s = sensors()
    for _ in range(3):
        sample = s.imu(np.eye(3), np.zeros(3), np.zeros(3), 0.004)
    np.testing.assert_allclose(sample.accel_frd, [0.0, 0.0, -G], atol=1e-12)  # FRD z is down
    np.testing.assert_allclose(sample.gyro_frd, 0.0)


def test_accelerometer_of_the_plant_at_rest_from_its_ground_truth():
    params = RobotParameters.from_yaml(config_path("params.yaml"))
    plant = Plant(params)
    truth = plant.ground_truth(plant.to_internal(*initial_coordinates(params, Mission.from_yaml(
        config_path("mission_short.yaml")))))
    for drone, rotation in enumerate(truth.drone_rotations):
        s = sensors(index=drone)
        s.imu(rotation, truth.drone_velocities[drone], truth.drone_angular_velocities[drone], 0.004)
        sample = s.imu(rotation, truth.drone_velocities[drone], truth.drone_angular_velocities[drone], 0.004)
        # f = R^T (0, 0, g) in FLU; FRD flips y and z. Closed form from the rotation's last row.
        expected_flu = G * rotation[2]
        np.testing.assert_allclose(sample.accel_frd, expected_flu * [1, -1, -1], atol=1e-9)


def test_accelerometer_adds_the_difference_of_velocities_and_turns_with_the_body():
    s = sensors()
    rotation = bryant_rotation(np.array([0.0, 0.0, math.pi / 2]))  # yaw 90 deg: body x is world north (ENU y)
    s.imu(rotation, [0.0, 0.0, 0.0], [0.0, 0.0, 0.3], 0.01)
    sample = s.imu(rotation, [0.0, 0.05, 0.0], [0.0, 0.0, 0.3], 0.01)  # 5 m/s^2 towards north
    np.testing.assert_allclose(sample.accel_frd, [5.0, 0.0, -G], atol=1e-12)
    np.testing.assert_allclose(sample.gyro_frd, [0.0, 0.0, -0.3])  # FLU yaw rate left = FRD negative


def test_free_fall_reads_zero():
    s = sensors()
    s.imu(np.eye(3), [0.0, 0.0, 0.0], np.zeros(3), 0.004)
    np.testing.assert_allclose(s.imu(np.eye(3), [0.0, 0.0, -G * 0.004], np.zeros(3), 0.004).accel_frd, 0.0,
                               atol=1e-12)


def test_magnetometer_level_north_reads_the_ned_field():
    field = earth_field_ned(0.5, math.radians(60.0), 0.0)
    np.testing.assert_allclose(field, [0.25, 0.0, 0.5 * math.sqrt(3.0) / 2.0], atol=1e-12)
    s = sensors()
    heading_north = bryant_rotation(np.array([0.0, 0.0, math.pi / 2]))  # FRD = NED when facing north
    np.testing.assert_allclose(s.magnetometer(heading_north),
                               earth_field_ned(CONFIG.sensors.mag_strength, CONFIG.sensors.mag_inclination,
                                               CONFIG.sensors.mag_declination), atol=1e-12)


def test_barometer_isa_sea_level_and_lapse():
    assert isa_pressure(0.0) == pytest.approx(101325.0)
    assert isa_pressure(1000.0) == pytest.approx(101325.0 * (1.0 - 0.0065 * 1000.0 / 288.0) ** 5.256, rel=1e-12)
    sample = sensors().barometer([3.0, -2.0, 12.0])
    assert sample.altitude_m == pytest.approx(CONFIG.home.altitude_m + 12.0)
    assert sample.temperature_c == pytest.approx(15.0 - 0.0065 * (CONFIG.home.altitude_m + 12.0))


def test_gps_round_trip_and_small_offsets_match_the_arc_length():
    projection = GeodeticProjection(CONFIG.home)
    for point in ([0.0, 0.0, 0.0], [12.5, -7.25, 3.0], [-1500.0, 2200.0, -40.0]):
        lat, lon, alt = projection.to_geodetic(point)
        np.testing.assert_allclose(projection.to_enu(lat, lon, alt), point, atol=1e-6)
    lat, lon, alt = projection.to_geodetic([0.0, 100.0, 0.0])  # 100 m north
    assert math.radians(lat - CONFIG.home.latitude_deg) * 6371000.0 == pytest.approx(100.0, rel=1e-9)
    assert lon == pytest.approx(CONFIG.home.longitude_deg, abs=1e-12)
    lat, lon, _ = projection.to_geodetic([100.0, 0.0, 0.0])  # 100 m east
    east = math.radians(lon - CONFIG.home.longitude_deg) * 6371000.0 * math.cos(math.radians(CONFIG.home.latitude_deg))
    assert east == pytest.approx(100.0, rel=1e-6)
    sample = sensors().gps([0.0, 0.0, 5.0], [1.0, 2.0, 3.0])
    np.testing.assert_allclose(sample.velocity_ned, [2.0, 1.0, -3.0])
    assert sample.altitude_m == pytest.approx(CONFIG.home.altitude_m + 5.0)


def test_noise_is_reproducible_from_the_seed_and_independent_per_drone():
    a, b, other = (sensors(CONFIG.sensors, index) for index in (0, 0, 1))
    draws = [s.imu(np.eye(3), np.zeros(3), np.zeros(3), 0.004).accel_frd for s in (a, b, other)]
    np.testing.assert_array_equal(draws[0], draws[1])
    assert not np.allclose(draws[0], draws[2])
    samples = np.array([a.imu(np.eye(3), np.zeros(3), np.zeros(3), 0.004).accel_frd for _ in range(4000)])
    assert samples.std(axis=0) == pytest.approx([CONFIG.sensors.accel_noise] * 3, rel=0.1)
    np.testing.assert_allclose(samples.mean(axis=0), [0.0, 0.0, -G], atol=5 * CONFIG.sensors.accel_noise / 60)

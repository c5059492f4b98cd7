"""Sensor models of one drone from the plant's ground truth, in PX4's frames: IMU, magnetometer, barometer, GPS.

Frames (docs/conventions.md): the plant gives each drone's rotation R (FLU body -> ENU world), its centre of
mass's ENU position and velocity and its angular velocity in FLU (`fpr_sim.plant.plant.Plant.ground_truth`).
PX4 takes body vectors in FRD and world vectors in NED; every conversion goes through
fpr_control.interface.frames (the one ENU/NED module, beside the other frame maths of the suite).

- Accelerometer: the specific force f = R^T (a - g) in FRD, g = (0, 0, -9.81) ENU; at rest it reads
  (0, 0, -g) in FRD (1 g upwards: PX4's accelerometer convention, e.g. simulator_sih/sih.cpp's
  specific force). The acceleration a is the difference of the centre of mass's velocity between
  consecutive IMU samples over their interval: that is the delta-velocity an integrating IMU reports
  (PX4 integrates its IMU too, IMU_INTEG_RATE), it is exactly consistent with the plant's integrator
  over the interval, and it needs no extra forward-dynamics evaluation; the plant's instantaneous
  acceleration (`Plant.forward_dynamics`) jumps with the zero-order-held rotor command and would be
  sampled at one instant of the interval only. The first sample (no previous velocity) reads a = 0.
- Gyroscope: omega in FRD.
- Magnetometer: Earth's field (strength, inclination positive down, declination positive east) in NED,
  rotated into FRD, in gauss (HIL_SENSOR.xmag..zmag).
- Barometer: the ISA troposphere of PX4's sensor_baro_sim (SensorBaroSim.cpp: T_msl 288 K, lapse
  0.0065 K/m, p = 101325 / (T_msl / (T_msl - 0.0065 h))^5.256 Pa) at the home altitude + z; temperature
  in deg C as PX4 computes it (T - 273).
- GPS: the ENU position about the home point to latitude/longitude with PX4's own azimuthal
  equidistant projection (lib/geo/geo.cpp, MapProjection::project/reproject, Earth radius 6371000 m),
  so that PX4's local position of a GPS fix is the suite's ENU position turned NED; velocity in NED.

- Ground truth (HIL_STATE_QUATERNION, which PX4 documents as the simulator's true state): the attitude
  quaternion NED/FRD, the body rates in FRD, the geodetic position and NED velocity of the centre of mass
  and the accelerometer's specific force, all without noise.

Noise: independent Gaussian per axis and sample on the sensors (not on the ground truth), standard
deviations from the `sensors` block of px4_sitl.yaml, drawn from a numpy Generator (PCG64) seeded per
drone (seed, drone index), so a run is reproducible from its seed and one drone's draws never depend on another's.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fpr_control.interface.frames import enu_to_ned, flu_to_frd, ned_to_enu, quat_enu_flu_to_ned_frd, rotation_to_quat

from fpr_sim.px4.hil_config import HomePoint, SensorParameters

__all__ = ["EARTH_RADIUS_M", "GeodeticProjection", "isa_pressure", "isa_temperature_c", "earth_field_ned",
           "ImuSample", "BaroSample", "GpsSample", "TrueState", "DroneSensors"]

EARTH_RADIUS_M = 6371000.0  # PX4 lib/geo/geo.h CONSTANTS_RADIUS_OF_EARTH
ISA_T_MSL_K = 288.0
ISA_LAPSE_K_PER_M = 0.0065
ISA_P_MSL_PA = 101325.0
ISA_EXPONENT = 5.256


class GeodeticProjection:
    """Local ENU about a home point <-> (latitude deg, longitude deg, altitude m MSL), PX4's MapProjection."""

    def __init__(self, home: HomePoint) -> None:
        self.home = home
        self._lat0 = math.radians(home.latitude_deg)
        self._lon0 = math.radians(home.longitude_deg)
        self._sin0, self._cos0 = math.sin(self._lat0), math.cos(self._lat0)

    def to_geodetic(self, position_enu) -> tuple[float, float, float]:
        north, east, down = enu_to_ned(position_enu)
        x, y = north / EARTH_RADIUS_M, east / EARTH_RADIUS_M
        c = math.hypot(x, y)
        if c == 0.0:
            lat, lon = self._lat0, self._lon0
        else:
            sin_c, cos_c = math.sin(c), math.cos(c)
            lat = math.asin(cos_c * self._sin0 + x * sin_c * self._cos0 / c)
            lon = self._lon0 + math.atan2(y * sin_c, c * self._cos0 * cos_c - x * self._sin0 * sin_c)
        return math.degrees(lat), math.degrees(lon), self.home.altitude_m - down

    def to_enu(self, latitude_deg: float, longitude_deg: float, altitude_m: float) -> np.ndarray:
        lat, lon = math.radians(latitude_deg), math.radians(longitude_deg)
        sin_lat, cos_lat = math.sin(lat), math.cos(lat)
        cos_d_lon = math.cos(lon - self._lon0)
        c = math.acos(min(1.0, max(-1.0, self._sin0 * sin_lat + self._cos0 * cos_lat * cos_d_lon)))
        k = c / math.sin(c) if c > 0.0 else 1.0
        north = k * (self._cos0 * sin_lat - self._sin0 * cos_lat * cos_d_lon) * EARTH_RADIUS_M
        east = k * cos_lat * math.sin(lon - self._lon0) * EARTH_RADIUS_M
        return ned_to_enu(np.array([north, east, self.home.altitude_m - altitude_m]))


def isa_temperature_k(altitude_msl_m: float) -> float:
    return ISA_T_MSL_K - ISA_LAPSE_K_PER_M * altitude_msl_m


def isa_temperature_c(altitude_msl_m: float) -> float:
    """PX4 sensor_baro_sim's temperature: T - 273 (deg C)."""
    return isa_temperature_k(altitude_msl_m) - 273.0


def isa_pressure(altitude_msl_m: float) -> float:
    """Absolute pressure [Pa] at an altitude above mean sea level (PX4 sensor_baro_sim's ISA model)."""
    return ISA_P_MSL_PA / (ISA_T_MSL_K / isa_temperature_k(altitude_msl_m)) ** ISA_EXPONENT


def earth_field_ned(strength: float, inclination: float, declination: float) -> np.ndarray:
    """Earth's magnetic field in NED [gauss]: horizontal part towards the declination, dipping down."""
    horizontal = strength * math.cos(inclination)
    return np.array([horizontal * math.cos(declination), horizontal * math.sin(declination),
                     strength * math.sin(inclination)])


@dataclass(frozen=True)
class ImuSample:
    accel_frd: np.ndarray       # specific force (m/s^2), noisy
    gyro_frd: np.ndarray        # (rad/s), noisy
    true_accel_frd: np.ndarray  # the same without the noise
    true_gyro_frd: np.ndarray


@dataclass(frozen=True)
class BaroSample:
    pressure_pa: float
    altitude_m: float      # pressure altitude, MSL
    temperature_c: float


@dataclass(frozen=True)
class GpsSample:
    latitude_deg: float
    longitude_deg: float
    altitude_m: float      # MSL
    velocity_ned: np.ndarray  # (m/s)


@dataclass(frozen=True)
class TrueState:
    """One drone's noise-free state in PX4's frames: what HIL_STATE_QUATERNION carries."""

    quaternion_ned_frd: np.ndarray  # (w, x, y, z) of the attitude
    rates_frd: np.ndarray           # (rad/s)
    latitude_deg: float
    longitude_deg: float
    altitude_m: float               # MSL
    velocity_ned: np.ndarray        # (m/s)
    accel_frd: np.ndarray           # specific force (m/s^2), as the accelerometer without noise


class DroneSensors:
    """The sensors of one drone; `imu` must be called once per IMU sample, in time order (it differences velocities)."""

    def __init__(self, sensors: SensorParameters, home: HomePoint, drone_index: int, gravity: float) -> None:
        self.sensors = sensors
        self.projection = GeodeticProjection(home)
        self.gravity_enu = np.array([0.0, 0.0, -float(gravity)])
        self.field_enu = ned_to_enu(earth_field_ned(sensors.mag_strength, sensors.mag_inclination,
                                                    sensors.mag_declination))
        self.rng = np.random.default_rng([int(sensors.seed), int(drone_index)])
        self._previous_velocity: np.ndarray | None = None

    def _noise(self, sigma: float, size: int = 3) -> np.ndarray:
        return self.rng.normal(0.0, sigma, size) if sigma > 0.0 else np.zeros(size)

    def imu(self, rotation: np.ndarray, velocity_enu, omega_flu, interval_s: float) -> ImuSample:
        """Accelerometer and gyroscope of a sample `interval_s` after the previous one (see the module docstring)."""
        velocity = np.asarray(velocity_enu, dtype=float)
        previous = velocity if self._previous_velocity is None else self._previous_velocity
        self._previous_velocity = velocity.copy()
        acceleration = (velocity - previous) / interval_s
        accel_frd = flu_to_frd(np.asarray(rotation).T @ (acceleration - self.gravity_enu))
        gyro_frd = flu_to_frd(omega_flu)
        return ImuSample(accel_frd + self._noise(self.sensors.accel_noise),
                         gyro_frd + self._noise(self.sensors.gyro_noise), accel_frd, gyro_frd)

    def magnetometer(self, rotation: np.ndarray) -> np.ndarray:
        """Field in FRD [gauss]."""
        return flu_to_frd(np.asarray(rotation).T @ self.field_enu) + self._noise(self.sensors.mag_noise)

    def barometer(self, position_enu) -> BaroSample:
        altitude = self.projection.home.altitude_m + float(position_enu[2])
        return BaroSample(isa_pressure(altitude) + float(self._noise(self.sensors.baro_noise, 1)[0]), altitude,
                          isa_temperature_c(altitude))

    def gps(self, position_enu, velocity_enu) -> GpsSample:
        position = np.asarray(position_enu, dtype=float) + self._noise(self.sensors.gps_position_noise)
        latitude, longitude, altitude = self.projection.to_geodetic(position)
        velocity = enu_to_ned(np.asarray(velocity_enu, dtype=float) + self._noise(self.sensors.gps_velocity_noise))
        return GpsSample(latitude, longitude, altitude, velocity)

    def true_state(self, rotation: np.ndarray, position_enu, velocity_enu, imu: ImuSample) -> TrueState:
        """The ground truth of this state, `imu` its IMU sample (for the noise-free rates and specific force);
        draws no noise, so it leaves the sensors' draws as they would be without it."""
        latitude, longitude, altitude = self.projection.to_geodetic(np.asarray(position_enu, dtype=float))
        return TrueState(quat_enu_flu_to_ned_frd(rotation_to_quat(rotation)), imu.true_gyro_frd, latitude, longitude,
                         altitude, enu_to_ned(np.asarray(velocity_enu, dtype=float)), imu.true_accel_frd)

"""A vehicle's telemetry (attitude, position, velocity, battery) taken from MAVLink into the suite's frames (ENU, FLU).

Each `with_*` function returns the `Telemetry` updated by one message, or the same one when the
message holds nothing usable (a non-unit quaternion, a non-finite position). All conversions go
through `fpr_control.interface.frames`, the one ENU/FLU <-> NED/FRD module.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from fpr_control.interface import frames

TELEMETRY_MESSAGES = ("ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "ODOMETRY", "SYS_STATUS")  # with_message takes


@dataclass(frozen=True)
class Telemetry:
    """Latest telemetry of one vehicle in the suite's frames (ENU world, FLU body), SI units.
    A group is None until its message has arrived; *_received_s are core clock times."""

    position_enu: tuple[float, float, float] | None = None
    velocity_enu: tuple[float, float, float] | None = None
    position_received_s: float | None = None
    attitude_quat_enu_flu: tuple[float, float, float, float] | None = None  # (w, x, y, z)
    attitude_bryant: tuple[float, float, float] | None = None  # absolute (phi, theta, psi)
    body_rates_flu: tuple[float, float, float] | None = None
    attitude_received_s: float | None = None
    battery_voltage_V: float | None = None
    battery_current_A: float | None = None
    battery_remaining: float | None = None  # fraction 0..1
    battery_received_s: float | None = None


def as_tuple(values: np.ndarray) -> tuple[float, ...]:
    return tuple(float(value) for value in values)


def with_attitude(telemetry: Telemetry, q_ned_frd, rates_frd, now: float) -> Telemetry:
    """Attitude quaternion (w, x, y, z; LOCAL_NED -> BODY_FRD) and body rates (FRD)."""
    values = np.array([*q_ned_frd, *rates_frd], dtype=float)
    if not np.all(np.isfinite(values)) or abs(np.linalg.norm(values[:4]) - 1.0) > 0.1:
        return telemetry  # an attitude that is not a unit quaternion is no attitude
    q_enu_flu = frames.quat_ned_frd_to_enu_flu(values[:4])
    return replace(telemetry, attitude_quat_enu_flu=as_tuple(q_enu_flu),
                   attitude_bryant=as_tuple(frames.quat_enu_flu_to_bryant(q_enu_flu)),
                   body_rates_flu=as_tuple(frames.frd_to_flu(values[4:])), attitude_received_s=now)


def with_position(telemetry: Telemetry, position_ned, velocity_ned, now: float) -> Telemetry:
    """Position and velocity (NED); a velocity that is None or not finite is reported as unknown."""
    position = np.array(position_ned, dtype=float)
    if not np.all(np.isfinite(position)):
        return telemetry
    velocity = None if velocity_ned is None else np.array(velocity_ned, dtype=float)
    known = velocity is not None and np.all(np.isfinite(velocity))
    velocity_enu = as_tuple(frames.ned_to_enu(velocity)) if known else None
    return replace(telemetry, position_enu=as_tuple(frames.ned_to_enu(position)), velocity_enu=velocity_enu,
                   position_received_s=now)


def with_odometry(telemetry: Telemetry, message, now: float) -> Telemetry:
    """ODOMETRY: PX4 (streams/ODOMETRY.hpp) sends the pose in MAV_FRAME_LOCAL_NED (or LOCAL_FRD, which has no
    known heading and is skipped) and the velocity in LOCAL_NED or BODY_FRD (child_frame_id)."""
    if message.frame_id != mavlink2.MAV_FRAME_LOCAL_NED:
        return telemetry
    q_ned_frd = np.array(message.q, dtype=float)
    velocity = np.array([message.vx, message.vy, message.vz], dtype=float)
    q_usable = np.all(np.isfinite(q_ned_frd)) and np.linalg.norm(q_ned_frd) > 0.5
    if message.child_frame_id == mavlink2.MAV_FRAME_BODY_FRD:
        velocity = frames.quat_to_rotation(q_ned_frd) @ velocity if q_usable else None
    elif message.child_frame_id != mavlink2.MAV_FRAME_LOCAL_NED:
        velocity = None
    telemetry = with_position(telemetry, (message.x, message.y, message.z), velocity, now)
    return with_attitude(telemetry, q_ned_frd, (message.rollspeed, message.pitchspeed, message.yawspeed), now)


def with_sys_status(telemetry: Telemetry, message, now: float) -> Telemetry:
    """SYS_STATUS: voltage in mV (UINT16_MAX unknown), current in cA (-1 unknown), remaining in % (-1 unknown)."""
    voltage = None if message.voltage_battery == 0xFFFF else message.voltage_battery / 1000.0
    current = None if message.current_battery == -1 else message.current_battery / 100.0
    remaining = None if message.battery_remaining == -1 else message.battery_remaining / 100.0
    return replace(telemetry, battery_voltage_V=voltage, battery_current_A=current, battery_remaining=remaining,
                   battery_received_s=now)


def with_message(telemetry: Telemetry, message, now: float) -> Telemetry:
    """The telemetry updated by any of the messages above (ATTITUDE_QUATERNION, LOCAL_POSITION_NED, ODOMETRY,
    SYS_STATUS); other messages leave it as it is."""
    kind = message.get_type()
    if kind == "ATTITUDE_QUATERNION":
        return with_attitude(telemetry, (message.q1, message.q2, message.q3, message.q4),
                             (message.rollspeed, message.pitchspeed, message.yawspeed), now)
    if kind == "LOCAL_POSITION_NED":
        return with_position(telemetry, (message.x, message.y, message.z), (message.vx, message.vy, message.vz), now)
    if kind == "ODOMETRY":
        return with_odometry(telemetry, message, now)
    if kind == "SYS_STATUS":
        return with_sys_status(telemetry, message, now)
    return telemetry

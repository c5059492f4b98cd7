"""Telemetry of fpr_bringup.mavlink.telemetry: MAVLink's NED/FRD messages into ENU/FLU, against independent frames."""
import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink2

from fpr_bringup.mavlink.telemetry import Telemetry, with_message
from independent_frames import FRD_FROM_FLU, NED_FROM_ENU, bryant, quat_matrix

NOW = 12.5
# A rotation of 0.7 rad about a tilted axis, as LOCAL_NED -> BODY_FRD (w, x, y, z).
AXIS = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])
Q_NED_FRD = (math.cos(0.35), *(math.sin(0.35) * AXIS))
RATES_FRD = (0.1, -0.2, 0.3)
NO_COVARIANCE = [math.nan] * 21


def expected_enu_flu_rotation(q_ned_frd):
    return NED_FROM_ENU.T @ quat_matrix(q_ned_frd) @ FRD_FROM_FLU.T


def odometry(child_frame_id, q=Q_NED_FRD, velocity=(1.0, 2.0, -0.5), frame_id=mavlink2.MAV_FRAME_LOCAL_NED):
    return mavlink2.MAVLink_odometry_message(0, frame_id, child_frame_id, 1.0, -2.0, -3.0, q, *velocity,
                                             *RATES_FRD, NO_COVARIANCE, NO_COVARIANCE)


def test_attitude_quaternion_becomes_the_enu_flu_attitude_and_body_rates():
    telemetry = with_message(Telemetry(), mavlink2.MAVLink_attitude_quaternion_message(0, *Q_NED_FRD, *RATES_FRD), NOW)
    expected = expected_enu_flu_rotation(Q_NED_FRD)
    np.testing.assert_allclose(quat_matrix(telemetry.attitude_quat_enu_flu), expected, atol=1e-12)
    np.testing.assert_allclose(bryant(telemetry.attitude_bryant), expected, atol=1e-12)
    np.testing.assert_allclose(telemetry.body_rates_flu, FRD_FROM_FLU.T @ RATES_FRD, atol=1e-12)
    assert telemetry.attitude_received_s == NOW and telemetry.position_enu is None


@pytest.mark.parametrize("q", [(0.0, 0.0, 0.0, 0.0), (2.0, 0.0, 0.0, 0.0), (math.nan, 0.0, 0.0, 1.0)])
def test_an_attitude_that_is_no_unit_quaternion_is_ignored(q):
    before = Telemetry(attitude_bryant=(0.1, 0.2, 0.3), attitude_received_s=1.0)
    assert with_message(before, mavlink2.MAVLink_attitude_quaternion_message(0, *q, *RATES_FRD), NOW) is before


def test_local_position_becomes_enu_and_a_nan_velocity_is_unknown():
    message = mavlink2.MAVLink_local_position_ned_message(0, 1.0, -2.0, -3.0, 0.5, 0.25, -1.0)
    telemetry = with_message(Telemetry(), message, NOW)
    np.testing.assert_allclose(telemetry.position_enu, NED_FROM_ENU.T @ [1.0, -2.0, -3.0])
    np.testing.assert_allclose(telemetry.velocity_enu, NED_FROM_ENU.T @ [0.5, 0.25, -1.0])
    unknown = mavlink2.MAVLink_local_position_ned_message(0, 1.0, -2.0, -3.0, math.nan, 0.0, 0.0)
    assert with_message(Telemetry(), unknown, NOW).velocity_enu is None
    assert with_message(telemetry, mavlink2.MAVLink_local_position_ned_message(0, math.nan, 0, 0, 0, 0, 0),
                        NOW + 1.0) is telemetry


def test_odometry_with_a_body_frd_velocity_is_rotated_into_the_world():
    telemetry = with_message(Telemetry(), odometry(mavlink2.MAV_FRAME_BODY_FRD), NOW)
    velocity_ned = quat_matrix(Q_NED_FRD) @ [1.0, 2.0, -0.5]
    np.testing.assert_allclose(telemetry.velocity_enu, NED_FROM_ENU.T @ velocity_ned, atol=1e-12)
    np.testing.assert_allclose(telemetry.position_enu, NED_FROM_ENU.T @ [1.0, -2.0, -3.0])
    np.testing.assert_allclose(bryant(telemetry.attitude_bryant), expected_enu_flu_rotation(Q_NED_FRD), atol=1e-12)


def test_odometry_in_a_frame_without_heading_or_with_an_unknown_velocity_frame():
    assert with_message(Telemetry(), odometry(mavlink2.MAV_FRAME_LOCAL_NED, frame_id=mavlink2.MAV_FRAME_LOCAL_FRD),
                        NOW) == Telemetry()
    in_world = with_message(Telemetry(), odometry(mavlink2.MAV_FRAME_LOCAL_NED), NOW)
    np.testing.assert_allclose(in_world.velocity_enu, NED_FROM_ENU.T @ [1.0, 2.0, -0.5])
    other = with_message(Telemetry(), odometry(mavlink2.MAV_FRAME_LOCAL_FRD), NOW)
    assert other.velocity_enu is None and other.position_enu is not None


def test_sys_status_in_si_units_with_unknown_fields_as_none():
    def sys_status(voltage_mV, current_cA, remaining_percent):
        return mavlink2.MAVLink_sys_status_message(0, 0, 0, 0, voltage_mV, current_cA, remaining_percent,
                                                   0, 0, 0, 0, 0, 0)

    telemetry = with_message(Telemetry(), sys_status(12345, 250, 80), NOW)
    assert (telemetry.battery_voltage_V, telemetry.battery_current_A, telemetry.battery_remaining) == \
        pytest.approx((12.345, 2.5, 0.8))
    unknown = with_message(Telemetry(), sys_status(0xFFFF, -1, -1), NOW)
    assert (unknown.battery_voltage_V, unknown.battery_current_A, unknown.battery_remaining) == (None, None, None)
    assert unknown.battery_received_s == NOW


def test_other_messages_leave_the_telemetry_as_it_is():
    before = Telemetry(position_enu=(1.0, 2.0, 3.0))
    assert with_message(before, mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3), NOW) is before

"""What the bridge node publishes, and when, decided without ROS: fresh telemetry, link-status changes, diagnostics."""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from fpr_control.maths.rotations import angular_velocity_matrix, bryant_rotation

from .config import BridgeConfig
from .core import CommandTiming, LinkStatus
from .telemetry import Telemetry

ENGAGED_FAILSAFES = ("stale_hover", "land_requested", "landing", "hold_requested", "holding", "emergency_stop")


class Level(enum.IntEnum):
    """diagnostic_msgs/DiagnosticStatus levels."""

    OK = 0
    WARN = 1
    ERROR = 2


@dataclass(frozen=True)
class Report:
    """One DiagnosticStatus's contents."""

    level: Level
    name: str
    message: str
    hardware_id: str
    values: dict[str, object]


class PublishedSamples:
    """Which telemetry samples went out, per drone and group (position, attitude, battery), and each drone's
    DroneState count: a sample is published once, when it is new."""

    def __init__(self, count: int) -> None:
        self._published = [dict() for _ in range(count + 1)]  # group -> received_s of the sample last published
        self._last_status = [None] * (count + 1)
        self.state_steps = [0] * (count + 1)

    def is_new(self, index: int, group: str, received_s: float | None) -> bool:
        """Whether the sample received at `received_s` is not yet published; counts it as published."""
        if received_s is None or self._published[index].get(group) == received_s:
            return False
        self._published[index][group] = received_s
        return True

    def status_changed(self, index: int, status: LinkStatus) -> bool:
        """Whether connection, arming, mode or failsafe state differ from the status last published; counts
        `status` as published."""
        key = (status.connected, status.armed, status.offboard, status.flight_mode, status.failsafe_state)
        changed = key != self._last_status[index]
        self._last_status[index] = key
        return changed

    def next_state_step(self, index: int) -> int:
        """The step of drone `index`'s next DroneState: a running count."""
        self.state_steps[index] += 1
        return self.state_steps[index]


def stamp_ns(received_s: float | None, now_ns: int, monotonic_now: float) -> int:
    """A header stamp: now on the node clock, back-dated by the sample's age on the core's monotonic clock."""
    age_s = 0.0 if received_s is None else max(monotonic_now - received_s, 0.0)
    return max(now_ns - int(age_s * 1e9), 0)


def world_angular_velocity(telemetry: Telemetry) -> np.ndarray:
    """The angular velocity in the world frame, R @ omega_FLU (nan without attitude and body rates)."""
    if telemetry.body_rates_flu is None or telemetry.attitude_bryant is None:
        return np.full(3, math.nan)
    return bryant_rotation(np.array(telemetry.attitude_bryant)) @ np.array(telemetry.body_rates_flu)


def bryant_rates(telemetry: Telemetry) -> tuple[np.ndarray, np.ndarray] | None:
    """(eta, eta_dot = T(eta)^-1 omega) for the suite's DroneState; None without position, velocity, attitude and
    body rates, or where T(eta) is singular (theta = +-pi/2: eta_dot undefined)."""
    if telemetry.velocity_enu is None or telemetry.body_rates_flu is None or telemetry.attitude_bryant is None:
        return None
    eta = np.array(telemetry.attitude_bryant)
    if abs(math.cos(eta[1])) < 1e-6:
        return None
    return eta, np.linalg.solve(angular_velocity_matrix(eta), np.array(telemetry.body_rates_flu))


def battery_readings(telemetry: Telemetry) -> tuple[float, float, float]:
    """(voltage, current, percentage) in sensor_msgs/BatteryState's terms, nan where unknown: MAVLink's
    SYS_STATUS.current_battery is the consumption (> 0), BatteryState's current is negative when discharging."""
    nan = math.nan
    voltage = float(telemetry.battery_voltage_V) if telemetry.battery_voltage_V is not None else nan
    current = -float(telemetry.battery_current_A) if telemetry.battery_current_A is not None else nan
    percentage = float(telemetry.battery_remaining) if telemetry.battery_remaining is not None else nan
    return voltage, current, percentage


def distribution_text(distribution: tuple[float, float, float] | None) -> str:
    return "no data" if distribution is None else " ".join(f"{value:.1f}" for value in distribution)


def _vehicle_level(status: LinkStatus, rejected: int, last_rejection: str) -> tuple[Level, str]:
    if not status.connected:
        return Level.ERROR, ("no heartbeat yet" if status.heartbeat_age_s is None else
                             f"link lost: last heartbeat {status.heartbeat_age_s:.1f} s ago")
    if status.failsafe_state in ENGAGED_FAILSAFES:
        return Level.ERROR, f"failsafe {status.failsafe_state}: {status.last_event}"
    if rejected or status.offboard_drops or status.thrust_clamped:
        return Level.WARN, (f"{rejected} commands rejected (last: {last_rejection or status.last_reject_reason}), "
                            f"{status.thrust_clamped} thrusts clamped, {status.offboard_drops} offboard drops")
    return Level.OK, f"connected, {status.flight_mode}, failsafe {status.failsafe_state}"


def vehicle_report(index: int, status: LinkStatus, timing: CommandTiming, received: int, rejected_here: int,
                   last_here: str, signing: bool) -> Report:
    """Drone `index`'s status on /diagnostics: link, mode, failsafe, rate and every counter, the node's
    (commands received, rejected before the core) beside the core's."""
    rejected = rejected_here + status.commands_rejected
    level, message = _vehicle_level(status, rejected, last_here)
    link = status.link
    values = {
        "system_id": status.system_id, "connected": status.connected, "armed": status.armed,
        "offboard": status.offboard, "flight_mode": status.flight_mode,
        "failsafe_state": status.failsafe_state,
        "heartbeat_age_s": "never" if status.heartbeat_age_s is None else f"{status.heartbeat_age_s:.3f}",
        "setpoint_rate_hz": f"{status.setpoint_rate_hz:.1f}",
        "streaming_for_s": "no" if status.streaming_for_s is None else f"{status.streaming_for_s:.2f}",
        "setpoints_sent": status.setpoints_sent, "commands_received": received,
        "commands_accepted": status.commands_accepted,
        "commands_rejected": rejected, "commands_rejected_by_node": rejected_here,
        "commands_rejected_by_core": status.commands_rejected,
        "last_reject_reason": last_here or status.last_reject_reason,
        "thrust_clamped": status.thrust_clamped, "offboard_drops": status.offboard_drops,
        "last_event": status.last_event,
        "local_address": status.local_address, "peer_address": status.peer_address or "none",
        "datagrams_received": link.datagrams_received, "messages_accepted": link.messages_accepted,
        "rejected_wrong_source": link.rejected_wrong_source, "rejected_signature": link.rejected_signature,
        "bad_data": link.bad_data, "garbage_datagrams": link.garbage_datagrams,
        "garbage_bytes": link.garbage_bytes, "messages_sent": link.messages_sent,
        "send_skipped_no_peer": link.send_skipped_no_peer, "send_errors": link.send_errors,
        "signing": signing,
        "unknown_messages": link.unknown_messages, "unused_messages": status.unused_messages,
        "streams_configured": status.streams_configured,
        "stream_requests_refused": status.stream_requests_refused,
        "command_age_ms_p50_p95_max": distribution_text(timing.age_ms),
        "command_arrival_gap_ms_p50_p95_max": distribution_text(timing.arrival_gap_ms),
        "command_stamp_gap_ms_p50_p95_max": distribution_text(timing.stamp_gap_ms),
        "last_vehicle_notice": status.last_vehicle_notice,
    }
    return Report(level, f"fpr mavlink bridge drone {index}", message, f"mavlink system {status.system_id}", values)


def bridge_report(vehicles: list[Report], config: BridgeConfig, hardware_id: str, rejected: int, calls: int,
                  errors: int, executor_failures: int, last_executor_failure: str) -> Report:
    """The node's own status on /diagnostics: the worst of the vehicles', at least WARN once a vehicle-command
    call or its executor failed."""
    worst = max(report.level for report in vehicles)
    if errors or executor_failures:
        worst = max(worst, Level.WARN)
    values = {"vehicles": len(vehicles), "setpoint_mode": config.setpoint_mode,
              "setpoint_rate_hz_configured": f"{config.setpoint_rate_hz:g}", "rejected_inputs": rejected,
              "vehicle_command_calls": calls, "vehicle_command_errors": errors,
              "vehicle_command_executor_failures": executor_failures,
              "vehicle_command_executor_last_failure": last_executor_failure}
    return Report(Level(worst), "fpr mavlink bridge",
                  "; ".join(f"drone {i}: {report.message}" for i, report in enumerate(vehicles, start=1)),
                  hardware_id, values)

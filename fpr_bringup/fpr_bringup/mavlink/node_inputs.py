"""What reaches the bridge node from ROS, checked and counted without ROS: DroneCommands and vehicle-command calls."""
from __future__ import annotations

import concurrent.futures
import math
import threading
import time
from collections.abc import Callable

import numpy as np

from fpr_control.maths.rotations import angular_velocity_matrix

from .commands import CommandResult, VehicleCommand
from .core import ALL_DRONES, BridgeCore

REJECT_LOG_INTERVAL_S = 1.0  # commands may come at 1 kHz: log the node's rejections at most this often per drone
COMMAND_WAIT_MARGIN_S = 2.0  # a vehicle-command call waits this much beyond the core's retries


def command_inputs(index: int, drone_index: int, thrust, eta_desired, eta_dot_desired,
                   rates_mode: bool) -> tuple[float, np.ndarray, np.ndarray | None]:
    """(thrust, eta_desired, omega_FLU or None) of drone `index`'s DroneCommand fields; ValueError (or TypeError)
    naming what is wrong. omega_FLU = T(eta) eta_dot (eq. 20) only in setpoint_mode 'attitude_rates'."""
    if drone_index != index:
        raise ValueError(f"drone_index {drone_index} on /drone{index}/command")
    thrust = float(thrust)
    if not math.isfinite(thrust):
        raise ValueError(f"thrust {thrust} is not finite")
    eta = np.asarray(eta_desired, dtype=float)
    eta_dot = np.asarray(eta_dot_desired, dtype=float)
    if eta.shape != (3,) or not np.all(np.isfinite(eta)):
        raise ValueError(f"eta_desired {eta.tolist()} is not 3 finite values")
    if not rates_mode:
        return thrust, eta, None
    if eta_dot.shape != (3,) or not np.all(np.isfinite(eta_dot)):
        raise ValueError(f"eta_dot_desired {eta_dot.tolist()} is not 3 finite values")
    return thrust, eta, angular_velocity_matrix(eta) @ eta_dot


class InputCounters:
    """The node's own counts of what came in (the core counts its own): commands received and rejected per
    drone (index 0 unused), vehicle-command calls and their errors. Thread-safe: the command path and the
    service threads both count."""

    def __init__(self, count: int) -> None:
        self._lock = threading.Lock()
        self.received = [0] * (count + 1)  # only the command path counts these: no lock needed
        self.rejected = [0] * (count + 1)  # refused before reaching the core
        self.last_rejection = [""] * (count + 1)
        self._last_reject_log = [-math.inf] * (count + 1)
        self.service_calls = 0
        self.service_errors = 0

    def reject(self, index: int, reason: str, now: float) -> int | None:
        """Count a rejected command; the count so far if it is to be logged (at most every REJECT_LOG_INTERVAL_S)."""
        with self._lock:
            self.rejected[index] += 1
            self.last_rejection[index] = reason
            if now - self._last_reject_log[index] < REJECT_LOG_INTERVAL_S:
                return None
            self._last_reject_log[index] = now
            return self.rejected[index]

    def rejections(self, index: int) -> tuple[int, str]:
        """(rejected, last reason) of drone `index`."""
        with self._lock:
            return self.rejected[index], self.last_rejection[index]

    def count_service_call(self) -> None:
        with self._lock:
            self.service_calls += 1

    def count_service_error(self) -> None:
        """A vehicle-command call raised inside the bridge."""
        with self._lock:
            self.service_errors += 1

    def totals(self) -> tuple[int, int, int]:
        """(commands rejected by the node, vehicle-command calls, errors) over every drone."""
        with self._lock:
            return sum(self.rejected), self.service_calls, self.service_errors


def emergency_stop_refusal(command: str, service: str, general_service: str) -> str:
    """Why the emergency-stop service refuses `command` ('' or 'emergency_stop' are accepted: '')."""
    if command.strip().lower() in ("", VehicleCommand.EMERGENCY_STOP.value):
        return ""
    return (f"{service} only stops: command {command!r} refused "
            f"(give '' or 'emergency_stop'; other commands: {general_service})")


def wait_on_clock(futures: list, wait_s: float, clock: Callable[[], float], poll_s: float = 0.05) -> None:
    """Wait for `futures` up to `wait_s` seconds of `clock` (the core's: simulated seconds in SITL), or until that
    clock has stood still for `wait_s` wall seconds (a stopped simulation must not hold a service thread)."""
    start = last = clock()
    moved_at = time.monotonic()
    while True:
        _, pending = concurrent.futures.wait(futures, timeout=poll_s)
        now = clock()
        if not pending or now - start >= wait_s:
            return
        if now > last:
            last, moved_at = now, time.monotonic()
        elif time.monotonic() - moved_at >= wait_s:
            return


def answer_vehicle_command(core: BridgeCore, count: int, wait_s: float, text: str, drone_index: int, force: bool,
                           announce: Callable[[str], None],
                           clock: Callable[[], float] = time.monotonic) -> tuple[bool, str]:
    """(success, message) of a vehicle-command call: the command sent to the drone (or, ALL_DRONES, every one of
    the `count`), then every answer awaited up to `wait_s` on the core's `clock` in the calling thread
    (`wait_on_clock`). `announce` gets the line saying what is sent."""
    try:
        command = VehicleCommand(text.strip().lower())
    except ValueError:
        return False, f"unknown command {text!r}: expected one of {', '.join(item.value for item in VehicleCommand)}"
    if drone_index != ALL_DRONES and not 1 <= drone_index <= count:
        return False, f"drone_index {drone_index}: expected 1..{count}, or 0 for all"
    target = "all drones" if drone_index == ALL_DRONES else f"drone {drone_index}"
    announce(f"vehicle command {command.value} for {target}{' (force)' if force else ''}")
    try:
        futures = core.request(drone_index, command, force)
    except (ValueError, RuntimeError) as error:
        return False, f"{command.value} refused: {error}"
    futures = futures if isinstance(futures, list) else [futures]
    wait_on_clock(futures, wait_s, clock)
    results: list[str] = []
    success = True
    for number, future in zip(range(1, count + 1) if drone_index == ALL_DRONES else [drone_index], futures):
        if not future.done():  # the core always resolves its futures; this is the belt to its braces
            success = False
            results.append(f"drone {number}: no answer within {wait_s:g} s")
            continue
        result: CommandResult = future.result()
        success = success and result.accepted
        detail = f" ({result.detail})" if result.detail else ""
        results.append(f"drone {number}: {result.outcome.value}{detail}")
    return success, f"{command.value}: " + "; ".join(results)

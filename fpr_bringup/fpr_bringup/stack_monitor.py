"""fpr-launch's window on a running stack: the simulated time, the mission's state, and PX4's take-off."""
from __future__ import annotations

import threading
import time
from typing import Callable

import numpy as np

VEHICLE_COMMAND_SERVICE = "/fpr/vehicle_command"
PX4_TAKE_OFF_COMMANDS = ("offboard_start", "arm")
PX4_TAKE_OFF_TIMEOUT_S = 600.0  # wall seconds for the PX4s to boot and accept OFFBOARD and arming
PX4_ATTITUDE_AGREEMENT_RAD = 0.1  # PX4's estimate vs the simulator's measurement (noise 1e-2) before arming


class Monitor:
    """Watches /fpr/controller_status and /clock from a private rclpy context in a background thread; with `watch_px4`
    also each drone's attitude as the simulator measures it (/droneN/state) and as PX4 estimates it (the
    bridge's /droneN/telemetry/state), and calls /fpr/vehicle_command."""

    def __init__(self, watch_px4: bool = False) -> None:
        self.watch_px4 = watch_px4
        self.simulated_eta: dict[int, np.ndarray] = {}  # drone index -> latest measured Bryant angles
        self.px4_eta: dict[int, np.ndarray] = {}  # drone index -> latest PX4 estimate, through the bridge
        self.sim_time: float | None = None  # latest simulated time, of a status or of /clock (s)
        self.step: int | None = None
        self.mission_state: str = ""
        self.mission_time: float = 0.0
        self.first: tuple[float, float] | None = None  # (wall, sim) at the last status of the first step
        self.last: tuple[float, float] | None = None  # (wall, sim) at the latest status
        self.done_event = threading.Event()
        self.updated = threading.Event()
        self._context = None
        self._executor = None
        self._node = None
        self._thread: threading.Thread | None = None
        self._vehicle_client = None

    def start(self) -> None:
        import rclpy
        from fpr_msgs.msg import ControllerStatus, DroneState
        from fpr_msgs.srv import VehicleCommand
        from rclpy.signals import SignalHandlerOptions
        from rosgraph_msgs.msg import Clock

        from fpr_control.interface.ros_interface import CONTROL_QOS

        self._context = rclpy.Context()
        rclpy.init(context=self._context, signal_handler_options=SignalHandlerOptions.NO)
        self._node = rclpy.create_node("fpr_launch_monitor", context=self._context,
                                       start_parameter_services=False, enable_rosout=False)
        self._node.create_subscription(ControllerStatus, "/fpr/controller_status", self._on_status, 10)
        self._node.create_subscription(Clock, "/clock", self._on_clock, 10)
        self._vehicle_client = self._node.create_client(VehicleCommand, VEHICLE_COMMAND_SERVICE)
        for index in (1, 2, 3) if self.watch_px4 else ():
            for topic, table in ((f"/drone{index}/state", self.simulated_eta),
                                 (f"/drone{index}/telemetry/state", self.px4_eta)):
                self._node.create_subscription(  # BEST_EFFORT: matches a publisher of either reliability
                    DroneState, topic, lambda m, i=index, t=table: t.__setitem__(i, np.array(m.eta, dtype=float)),
                    CONTROL_QOS)
        try:
            from rclpy.experimental import EventsExecutor
            self._executor = EventsExecutor(context=self._context)
        except ImportError:  # pragma: no cover - older rclpy
            from rclpy.executors import SingleThreadedExecutor
            self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self._thread = threading.Thread(target=self._spin, name="fpr-launch-monitor", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            while self._context.ok():
                self._executor.spin_once(timeout_sec=0.1)
        except Exception:  # noqa: BLE001 - shutdown races end the thread, nothing else to do
            pass

    def _advance_sim_time(self, stamp) -> float:
        """Simulated time only moves on (a status may come after a later /clock)."""
        sim = stamp.sec + stamp.nanosec * 1e-9
        if self.sim_time is None or sim > self.sim_time:
            self.sim_time = sim
        return sim

    def _on_clock(self, message) -> None:
        self._advance_sim_time(message.clock)
        self.updated.set()

    def _on_status(self, message) -> None:
        now = time.monotonic()
        sim = self._advance_sim_time(message.header.stamp)
        self.step = int(message.step)
        self.mission_state, self.mission_time = message.mission_state, float(message.mission_time)
        if self.first is None or self.first[1] == sim:  # a held first step (PX4 booting) is not simulated time
            self.first = (now, sim)
        self.last = (now, sim)
        if message.mission_state == "done":
            self.done_event.set()
        self.updated.set()

    def vehicle_command(self, command: str, timeout: float = 10.0, drone_index: int = 0) -> tuple[bool, str]:
        """(success, message) of a /fpr/vehicle_command call to the MAVLink bridge (all drones by default);
        (False, why) if the service is not there or does not answer within `timeout`."""
        from fpr_msgs.srv import VehicleCommand

        if not self._vehicle_client.wait_for_service(timeout_sec=timeout):
            return False, f"no {VEHICLE_COMMAND_SERVICE} service within {timeout:g} s (is the MAVLink bridge up?)"
        done = threading.Event()
        future = self._vehicle_client.call_async(VehicleCommand.Request(drone_index=drone_index, command=command))
        future.add_done_callback(lambda _future: done.set())
        if not done.wait(timeout):
            future.cancel()
            return False, f"{command}: no answer from {VEHICLE_COMMAND_SERVICE} within {timeout:g} s"
        response = future.result()
        return bool(response.success), response.message

    def px4_attitude_disagreement(self) -> float | None:
        """Largest |PX4's estimated angle - the simulator's measured one| (rad, wrapped) over the three drones'
        Bryant angles; None until both came for every drone."""
        if len(self.simulated_eta) < 3 or len(self.px4_eta) < 3:
            return None
        worst = 0.0
        for index in (1, 2, 3):
            difference = np.angle(np.exp(1j * (self.px4_eta[index] - self.simulated_eta[index])))
            worst = max(worst, float(np.max(np.abs(difference))))
        return worst

    def real_time_factor(self) -> float | None:
        """Simulated seconds per wall second since the first status."""
        if self.first is None or self.last is None or self.last[0] - self.first[0] < 1e-3:
            return None
        return (self.last[1] - self.first[1]) / (self.last[0] - self.first[0])

    def stop(self) -> None:
        if self._context is None:
            return
        try:
            self._context.try_shutdown()
        except Exception:  # noqa: BLE001
            pass
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        try:
            self._executor.shutdown()
            self._node.destroy_node()
        except Exception:  # noqa: BLE001
            pass
        self._context = None


def take_off_px4(monitor: Monitor, timeout: float, say: Callable[[str], None], retry_s: float = 2.0,
                 stop: threading.Event | None = None) -> str:
    """Wait until PX4's attitude estimates agree with the simulator, then offboard_start, then arm, the three
    PX4s through the bridge, each retried every `retry_s` until accepted.

    The wait: PX4 accepts arming as soon as its estimator runs, before it has aligned the heading with the
    magnetometer (measured: armed 1.3 s after boot with a heading 90 deg off, which then flew the first
    second of the mission in the wrong directions), so the three estimates (the bridge's telemetry) must agree
    with the simulator's measured angles within PX4_ATTITUDE_AGREEMENT_RAD at two checks `retry_s` apart.
    OFFBOARD first: PX4 then arms straight into the bridge's attitude setpoints, with no moment in Hold's
    position control (px4_simulator holds the plant until all three are armed, and the controllers answer
    the held state, so the setpoint stream PX4 needs before OFFBOARD is there). Returns '' once both are
    accepted, else why not after `timeout` wall seconds (or when `stop` is set). `monitor` needs watch_px4."""
    deadline = time.monotonic() + timeout
    agreed = 0
    while agreed < 2:
        disagreement = monitor.px4_attitude_disagreement()
        agreed = agreed + 1 if disagreement is not None and disagreement < PX4_ATTITUDE_AGREEMENT_RAD else 0
        if agreed == 2:
            say(f"PX4's attitude estimates agree with the simulator within {disagreement:.3f} rad")
            break
        if time.monotonic() + retry_s > deadline or (stop is not None and stop.is_set()):
            return (f"PX4's attitude estimates did not agree with the simulator within {timeout:g} s (largest "
                    f"difference {'unknown: no telemetry' if disagreement is None else f'{disagreement:.3f} rad'})")
        if stop is not None:
            stop.wait(retry_s)
        else:
            time.sleep(retry_s)
    for command in PX4_TAKE_OFF_COMMANDS:
        while True:
            left = deadline - time.monotonic()
            success, message = monitor.vehicle_command(command, timeout=max(1.0, min(30.0, left)))
            if success:
                say(message)
                break
            if time.monotonic() + retry_s > deadline or (stop is not None and stop.is_set()):
                return f"PX4 did not accept {command} within {timeout:g} s; last answer: {message}"
            if stop is not None:
                stop.wait(retry_s)
            else:
                time.sleep(retry_s)
    return ""

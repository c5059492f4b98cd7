"""The bridge on the simulation's clock (fpr_bringup.mavlink.clock, the paced stream of setpoints.py), with the shipped
limits, against a fake PX4 that lives on the test's simulated clock as a lockstep PX4 does (its heartbeat once per
simulated second, nothing while the simulated time stands), at real-time factors 0.1 and 5; and the negative cases:
the simulated time stops (with a lockstep PX4, and with a vehicle on a clock of its own), a PX4 that drops or delays
its heartbeats or its answers, controllers that stop.

The test plays the HIL physics: it moves the clock one plant step at a time, sends the step's commands, waits until
the bridge reports that step's setpoints sent (`setpoint_progress`, as fpr_sim.px4.setpoint_gate does) and sleeps the
step's wall time for the real-time factor."""
import logging
import math
import threading
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import common as mavlink2

from fpr_bringup.mavlink.clock import SimulationClock
from fpr_bringup.mavlink.commands import CommandOutcome
from fpr_bringup.mavlink.config import BridgeConfig, VehicleConfig
from fpr_bringup.mavlink.core import BridgeCore
from independent_frames import wait_until
from mavlink_fakes import THRUST_MODEL

SHIPPED = BridgeConfig(vehicles=(VehicleConfig("udpin:127.0.0.1:0", 1, THRUST_MODEL),))  # the shipped limits
DT_S = 0.004  # one plant step of the test (PX4's 250 Hz exchange); the bridge's ticks are every 5
TICK_S = 1.0 / SHIPPED.setpoint_rate_hz
OFFBOARD, ARM = mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_CMD_COMPONENT_ARM_DISARM


def thrust_of(step):
    """The commanded thrust of a step (N): it names the command in the setpoint that carries it."""
    return 20.0 + 0.01 * (step % 1000)


class LockstepPx4:
    """A PX4 on the simulated clock, on pymavlink (not the bridge's link code): `at(t)` is PX4's clock reaching t. It
    sends its heartbeat once per simulated second (PX4's 1 Hz, in lockstep), answers commands (arm, DO_SET_MODE ->
    OFFBOARD) and records the setpoints it reads. Faults: `silent_after` (no heartbeat after that time),
    `heartbeat_delay_s` (each heartbeat but the first sent that much simulated time late), `drop_acks`."""

    def __init__(self, port, silent_after=math.inf, heartbeat_delay_s=0.0, drop_acks=False):
        self.connection = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1,
                                                     dialect="common")
        self.silent_after, self.heartbeat_delay_s, self.drop_acks = silent_after, heartbeat_delay_s, drop_acks
        self.armed = self.offboard = False
        self.setpoints = []  # (time_boot_ms, thrust) as the bridge sent them
        self.commands = []  # (t, command id)
        self._beats_due = []  # simulated times at which a heartbeat goes out
        self._beaten_s = -1

    def heartbeat(self):
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
        custom = (6 << 16) if self.offboard else ((4 << 16) | (3 << 24))  # OFFBOARD, else AUTO_LOITER
        self.connection.mav.heartbeat_send(mavlink2.MAV_TYPE_QUADROTOR, mavlink2.MAV_AUTOPILOT_PX4, base, custom,
                                           mavlink2.MAV_STATE_ACTIVE)

    def at(self, t):
        if math.floor(t) > self._beaten_s:
            self._beaten_s = math.floor(t)
            if t <= self.silent_after:  # the first one on time: the link comes up
                self._beats_due.append(t + (self.heartbeat_delay_s if self._beaten_s > 0 else 0.0))
        while self._beats_due and self._beats_due[0] <= t:
            self._beats_due.pop(0)
            self.heartbeat()
        self.read(t)

    def read(self, t):
        while (message := self.connection.recv_match(blocking=False)) is not None:
            kind = message.get_type()
            if kind == "SET_ATTITUDE_TARGET":
                self.setpoints.append((message.time_boot_ms, round(message.thrust * 60.0, 4)))  # float32
            elif kind == "COMMAND_LONG":
                self.commands.append((t, message.command))
                if self.drop_acks:
                    continue
                if message.command == ARM:
                    self.armed = message.param1 == 1.0
                elif message.command == OFFBOARD:
                    self.offboard = message.param2 == 6.0
                self.connection.mav.command_ack_send(message.command, mavlink2.MAV_RESULT_ACCEPTED, 0, 0, 245, 191)

    def close(self):
        self.connection.close()


@pytest.fixture
def sim_bridge():
    """make(faults={...}, backstop_s=..., **config): a core on a SimulationClock (the shipped limits unless given)
    with its I/O thread, and a LockstepPx4 with those faults."""
    made = []

    def make(faults=None, backstop_s=SHIPPED.sim_clock_backstop_s, **config):
        clock = SimulationClock(backstop_s)
        core = BridgeCore(BridgeConfig(vehicles=SHIPPED.vehicles, configure_streams=False, **config), clock=clock)
        core.start()
        port = int(core.link_status(1).local_address.rsplit(":", 1)[1])
        px4 = LockstepPx4(port, **(faults or {}))
        made.append((core, clock, px4))
        return core, clock, px4

    yield make
    for core, clock, px4 in made:
        core.close()
        clock.close()
        px4.close()


class Plant:
    """The test's HIL physics: steps the clock, the PX4, the commands and the wait for the bridge (module docstring).
    Records every link status it sees."""

    def __init__(self, core, clock, px4, rtf):
        self.core, self.clock, self.px4, self.rtf = core, clock, px4, rtf
        self.step = 0
        self.seen = []  # (t, connected, failsafe_state) at each step

    @property
    def t(self):
        return self.step * DT_S

    def start(self):
        """PX4's first heartbeat at t = 0; the plant waits for the link, as px4_simulator waits for PX4."""
        self.clock.set(0.0)
        self.px4.at(0.0)
        assert wait_until(lambda: self.core.link_status(1).connected, 10.0)

    def run_until(self, t_end, commands=True):
        while self.t < t_end - 1e-9:
            self.step += 1
            t = self.t
            self.clock.set(t)
            self.px4.at(t)
            if commands:
                self.core.on_command(1, thrust_of(self.step), (0.0, 0.0, 0.0), stamp_s=t, step=self.step)
                assert wait_until(lambda: self.cleared(t), 10.0), self.core.setpoint_progress()
            status = self.core.link_status(1)
            self.seen.append((t, status.connected, status.failsafe_state))
            time.sleep(DT_S / self.rtf)

    def cleared(self, t):
        progress = self.core.setpoint_progress()
        return not progress.forwarding or progress.clear_until_ns > round(t * 1e9)

    def command(self, name):
        future = self.core.request(1, name)
        while not future.done():  # PX4 answers as its clock moves
            self.run_until(self.t + DT_S)
        return future.result()


def fly(sim_bridge, rtf, seconds):
    core, clock, px4 = sim_bridge()
    plant = Plant(core, clock, px4, rtf)
    plant.start()
    plant.run_until(seconds)
    return plant


@pytest.mark.slow
@pytest.mark.parametrize("rtf", [0.1, 5.0])
def test_at_any_real_time_factor_the_shipped_limits_hold_and_each_tick_carries_its_steps_command(sim_bridge, rtf):
    # At 0.1 PX4's heartbeats come 10 wall seconds apart and the commands 40 ms apart: on the wall clock the 3 s link
    # timeout would trip, and arming (1.5 s freshness) be refused; at 5 the 200 ms staleness is 40 ms of wall time.
    plant = fly(sim_bridge, rtf, 1.24)
    assert plant.command("offboard_start").accepted  # after > 1.2 s of setpoints, simulated
    assert plant.command("arm").accepted  # the last heartbeat (t = 1 s) is 0.24 simulated s old
    plant.run_until(1.32)
    assert all(connected and state == "none" for _, connected, state in plant.seen), \
        [entry for entry in plant.seen if not (entry[1] and entry[2] == "none")][:5]
    # The first command at once, then one setpoint per 20 ms tick of simulated time, sent at the tick (time_boot_ms,
    # the bridge's clock) and carrying the command of the step at it.
    per_tick = round(TICK_S / DT_S)
    steps = [1, *range(per_tick, plant.step + 1, per_tick)]
    expected = [(int(1000 * (step * DT_S)), round(thrust_of(step), 4)) for step in steps]
    assert wait_until(lambda: plant.px4.read(plant.t) or len(plant.px4.setpoints) >= len(expected), 5.0)
    assert plant.px4.setpoints == expected, (plant.px4.setpoints[:8], expected[:8])
    assert plant.core.link_status(1).heartbeat_age_s < 1.0


@pytest.mark.slow
def test_a_frozen_simulation_with_a_lockstep_px4_loses_nothing(sim_bridge):
    # The simulated time stands (the simulator waits, or was paused) and PX4 with it: silent. Longer than the link
    # timeout and the staleness in wall time: neither trips, and the clock stays on the simulation.
    plant = fly(sim_bridge, 5.0, 0.5)
    time.sleep(SHIPPED.link_timeout_s + 0.5)
    status = plant.core.link_status(1)
    assert status.connected and status.failsafe_state == "none" and not plant.clock.on_wall
    plant.run_until(0.6)
    assert plant.core.link_status(1).failsafe_state == "none"


@pytest.mark.slow
def test_a_frozen_simulation_with_a_vehicle_on_its_own_clock_ends_in_the_failsafe(sim_bridge, caplog):
    # A vehicle still beating after the simulated time stopped is not in lockstep (a real vehicle, PX4 SIH): the
    # backstop puts the bridge on the wall clock, the stale commands hover and then land it.
    core, clock, px4 = sim_bridge(backstop_s=1.0, failsafe_hover_s=0.5)
    plant = Plant(core, clock, px4, 5.0)
    plant.start()
    plant.run_until(0.3)
    px4.armed = True  # flying (a disarmed vehicle would end the failsafe landing at once)
    beating = threading.Event()

    def beat():  # its own clock: a heartbeat every 0.2 wall seconds, and its answers
        while not beating.wait(0.2):
            px4.heartbeat()
            px4.read(plant.t)

    thread = threading.Thread(target=beat, daemon=True)
    with caplog.at_level(logging.WARNING, logger="fpr_bringup.mavlink_bridge"):
        thread.start()
        try:
            assert wait_until(lambda: core.link_status(1).failsafe_state == "landing", 20.0)
        finally:
            beating.set()
            thread.join()
        assert clock.on_wall and clock.simulated_s == pytest.approx(0.3)
        assert any("stood still" in record.getMessage() for record in caplog.records)
        assert any(command == mavlink2.MAV_CMD_NAV_LAND for _, command in px4.commands)
        clock.set(0.4)  # the simulation moves again: the clock follows it, never back
        core.tick()
        assert not clock.on_wall and clock() > 0.4
        assert any("moves again" in record.getMessage() for record in caplog.records)


@pytest.mark.slow
@pytest.mark.parametrize("fault", [{"silent_after": 0.5}, {"heartbeat_delay_s": 3.5}])
def test_a_px4_dropping_or_delaying_its_heartbeat_loses_the_link_in_simulated_time(sim_bridge, fault):
    core, clock, px4 = sim_bridge(faults=fault)
    plant = Plant(core, clock, px4, 5.0)
    plant.start()
    plant.run_until(3.4)  # the last heartbeat at t = 0 (a delayed one: the next due at 4.5)
    assert all(connected for t, connected, _ in plant.seen if t <= SHIPPED.link_timeout_s), plant.seen[-1]
    plant.run_until(3.5, commands=True)
    assert wait_until(lambda: not core.link_status(1).connected, 10.0)  # with the clock standing at 3.5 s
    assert clock() == pytest.approx(3.5)


@pytest.mark.slow
def test_an_unanswered_command_times_out_after_its_retries_in_simulated_time(sim_bridge):
    core, clock, px4 = sim_bridge(faults={"drop_acks": True})
    plant = Plant(core, clock, px4, 5.0)
    plant.start()
    plant.run_until(0.1)
    future = core.request(1, "land")
    plant.run_until(0.1 + SHIPPED.ack_timeout_s * SHIPPED.command_attempts - 0.1)
    assert not future.done()
    assert [command for _, command in px4.commands].count(mavlink2.MAV_CMD_NAV_LAND) == SHIPPED.command_attempts
    while not future.done():
        plant.run_until(plant.t + DT_S)
    assert future.result().outcome is CommandOutcome.TIMEOUT


@pytest.mark.slow
def test_controllers_that_stop_trip_the_staleness_in_simulated_time(sim_bridge):
    plant = fly(sim_bridge, 5.0, 0.2)
    last = plant.t
    plant.run_until(last + SHIPPED.command_stale_ms / 1000.0 - 0.02, commands=False)
    assert plant.core.link_status(1).failsafe_state == "none"
    plant.run_until(last + SHIPPED.command_stale_ms / 1000.0 + 0.02, commands=False)
    assert wait_until(lambda: plant.core.link_status(1).failsafe_state == "stale_hover", 10.0)
    assert not plant.core.setpoint_progress().forwarding  # nothing for the plant to wait for

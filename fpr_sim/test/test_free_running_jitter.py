"""The controllers on a free-running plant whose messages come late, reordered or not at all (issue 27), in process.

The plant steps every control period on each drone's newest command (`HeldCommands`), as the
free-running simulator does; each measurement reaches the controllers after a random delay and
each drone's command reaches the plant after another, so states are skipped, commands bunch and
both arrive out of order. The controllers take only the newest state (a free-running stack's
LATEST_CONTROL_QOS), in sequence (`StepSequence`), and integrate over the stamps' intervals
(`MeasurementClock`). Deterministic: the delays are drawn from a seeded generator.
"""
import heapq

import numpy as np
import pytest

from fpr_control.controllers.attitude_controller import AttitudeController
from fpr_control.common.config_files import config_path
from fpr_control.interface.lockstep import HeldCommands, StepSequence, Verdict
from fpr_control.controllers.measurement_clock import NANOSECONDS, MeasurementClock
from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.passive_controller import PassiveController
from fpr_control.maths.trajectory import Mission
from fpr_sim.loop import report
from fpr_sim.loop.closed_loop import ClosedLoop, initial_coordinates
from fpr_sim.plant.noise import MeasurementNoise
from fpr_sim.plant.plant import Plant

STATE, COMMAND = 0, 1


def fly_with_delays(params, mission, max_delay_s, seed=0, interval_aware=True):
    """The mission flown with every message delayed by U(0, max_delay_s); the mean |error| (18,) over the states the
    controllers answered, each at its own time (the true coordinates of that step against the reference and the
    drone-angle setpoints computed for it, as Table II measures them), and the share of states answered.
    interval_aware=False hands the controllers the nominal period whatever the stamps say."""
    plant, noise = Plant(params), MeasurementNoise(params, seed)
    passive, attitude = PassiveController(params, mission), AttitudeController(params)
    clock, sequence, held = MeasurementClock(params.dt, 0.05), StepSequence(), HeldCommands(3)
    delays = np.random.default_rng(seed + 1)
    state = plant.to_internal(*initial_coordinates(params, mission))
    thrust, torque = np.zeros(3), np.zeros((3, 3))
    events, order = [], 0   # (arrival time, order, kind, payload)
    steps = int(round(mission.duration / params.dt))
    errors, answered = np.zeros((steps, 18)), 0
    for k in range(steps):
        now = k * params.dt
        while events and events[0][0] <= now:
            _, _, kind, payload = heapq.heappop(events)
            if kind == COMMAND:
                drone, step, u1, tau = payload
                if held.offer(drone, step):
                    thrust[drone], torque[drone] = u1, tau
                continue
            step, true_q, measured_q, measured_rate = payload
            if sequence.classify(step) is not Verdict.NEW:
                continue   # older than a state already answered
            answered += 1
            dt = clock.elapsed(round(step * NANOSECONDS / params.control_rate_hz)) if interval_aware else params.dt
            setpoints = passive.update(step * params.dt, measured_q, measured_rate, dt)
            u1, tau = attitude.update_stacked(measured_q[9:].reshape(3, 3), measured_rate[9:].reshape(3, 3),
                                              setpoints.buffer, dt)
            arrival = now + 0.0   # computed on arrival; each drone's command then travels on its own
            for drone in range(3):
                order += 1
                heapq.heappush(events, (arrival + delays.uniform(0.0, max_delay_s), order, COMMAND,
                                        (drone, step, float(u1[drone]), tau[drone].copy())))
            errors[answered - 1, :9] = true_q[:9] - setpoints.reference[0]
            errors[answered - 1, 9:] = true_q[9:] - setpoints.eta.ravel()
        q, q_dot = plant.to_paper(state)
        measured = noise.apply(q, q_dot)
        order += 1
        heapq.heappush(events, (now + delays.uniform(0.0, max_delay_s), order, STATE, (k, q, *measured)))
        plant.step(state, thrust, torque, out=state)
        held.step_integrated(k)
    return np.abs(errors[:answered]).mean(axis=0), answered / steps


@pytest.fixture(scope="module")
def short_mission():
    return Mission.from_yaml(config_path("mission_short.yaml"))


def test_messages_delayed_by_up_to_2_ms_keep_the_short_mission_within_the_papers_bounds(short_mission):
    """Delays of 0-2 ms on every state and every command (an eighth of the states overtaken and skipped): the
    errors stay within the bounds of Table II (measured 0.22 / 0.42 of them)."""
    means, answered = fly_with_delays(RobotParameters(), short_mission, 2e-3)
    assert 0.5 < answered < 0.95, answered
    assert means[:9].max() < report.PASSIVE_BOUND, means[:9]
    assert means[9:].max() < report.ATTITUDE_BOUND, means[9:]


def test_with_delays_up_to_5_ms_integrating_over_the_stamps_intervals_keeps_the_passive_errors_in_bounds(
        short_mission):
    """Delays of 0-5 ms (two states in five skipped): the passive errors stay within the bound (measured 0.42 of
    it) where integrating over the nominal period instead gives 1.5 times it; the drone angles reach 1.1-1.2
    times theirs (5 ms of latency each way in an attitude loop tuned for 1 ms)."""
    means, answered = fly_with_delays(RobotParameters(), short_mission, 5e-3)
    nominal, _ = fly_with_delays(RobotParameters(), short_mission, 5e-3, interval_aware=False)
    assert 0.4 < answered < 0.8, answered
    assert means[:9].max() < report.PASSIVE_BOUND < nominal[:9].max(), (means[:9], nominal[:9])
    assert means[9:].max() < 1.5 * report.ATTITUDE_BOUND, means[9:]


def test_without_delays_the_loop_tracks_as_the_lockstep_one_does(short_mission):
    """No delay: every state is answered (its command acts from the next step, as a free-running simulator's) and
    the passive errors are those of the in-process lockstep loop within a fifth: the harness itself degrades
    nothing."""
    means, answered = fly_with_delays(RobotParameters(), short_mission, 0.0)
    assert answered == pytest.approx(1.0, abs=2.0 / len(np.arange(0.0, short_mission.duration, 1e-3)))
    record, _ = ClosedLoop(RobotParameters(), short_mission, seed=0).run()
    lockstep = np.abs(record.errors()).mean(axis=0)
    np.testing.assert_allclose(means[:9].max(), lockstep[:9].max(), rtol=0.2)
    assert means[9:].max() < 0.5 * report.ATTITUDE_BOUND

"""SimulatorCore without ROS: a step is taken on its three answers only, held at max_steps, ended beyond the limits."""
import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.interface.lockstep import RESET_STEP_GAP
from fpr_control.maths.trajectory import Mission
from fpr_sim.loop.simulator_core import (FIRST_COMMAND_RESEND_S, HELD_CLOCK_PERIOD_S, SETTLE_S, LockstepTiming,
                                         OutputSchedule, ResendTimer, SimulatorCore, StartGate, StepOutcome)
from fpr_sim.plant.plant import PlantError

PARAMS = RobotParameters.from_yaml(config_path("params.yaml"))
MISSION = Mission.from_yaml(config_path("mission_paper.yaml"))
HOVER = PARAMS.max_thrust / 2


def answer_all(core, step=None, thrust=HOVER) -> list[bool]:
    """Each drone's command answering `step` (default: the current one); what offer_command said to each."""
    step = core.step if step is None else step
    return [core.offer_command(i, step, thrust, (0.0, 0.0, 0.01 * i), (0.1 * i, 0.0, 0.0)) for i in (1, 2, 3)]


def test_lockstep_takes_a_step_on_its_three_answers_only_and_ignores_answers_to_older_states():
    core = SimulatorCore(PARAMS, MISSION)
    assert answer_all(core) == [False, False, True]
    start = core.state.copy()
    assert core.advance() is StepOutcome.TAKEN and core.step == core.steps_taken == 1
    assert not np.array_equal(core.state, start)
    assert answer_all(core, step=0) == [False] * 3  # a re-sent answer to step 0: already used
    assert core.answers.missing == [1, 2, 3]
    with pytest.raises(ValueError, match="not yet published"):
        core.offer_command(2, 5, HOVER, (0, 0, 0), (0, 0, 0))
    assert core.answers.ahead == 1
    with pytest.raises(ValueError, match="thrust nan outside"):
        core.offer_command(1, 1, float("nan"), (0, 0, 0), (0, 0, 0))
    assert core.torque[2].tolist() == [0.0, 0.0, 0.03] and core.thrust.tolist() == [HOVER] * 3


def test_a_max_steps_run_holds_at_its_last_step_and_its_telemetry_goes_out_there():
    core = SimulatorCore(PARAMS, MISSION, max_steps=2)
    assert core.telemetry_forced() is False
    core.sequence_start = True
    assert core.telemetry_forced() is True and core.telemetry_forced() is False  # the opening is used up
    for _ in range(2):
        assert answer_all(core)[-1]
        core.advance()
    assert core.held and core.step == 2
    assert answer_all(core) == [False] * 3  # complete, but nothing more to take
    assert core.telemetry_forced() is True


def test_free_running_holds_each_drones_newest_command_and_never_asks_for_a_lockstep_advance():
    core = SimulatorCore(PARAMS, MISSION, lockstep=False)
    assert answer_all(core) == [False] * 3 and core.held_commands.complete
    assert core.offer_command(1, 0, HOVER + 1.0, (0, 0, 0), (0, 0, 0)) is False  # not newer: not taken
    assert core.thrust[0] == HOVER
    assert dict(core.diagnostic_values())["mode"] == "free-running"
    assert {"achieved_rate_hz", "missed_deadlines", "command_age_steps"} <= dict(core.diagnostic_values()).keys()
    assert "achieved_rate_hz" not in dict(SimulatorCore(PARAMS, MISSION).diagnostic_values())


def test_a_step_beyond_the_limits_ends_the_run_and_nothing_steps_after_it():
    def refuse() -> bool:
        raise PlantError("leg 2 at its stop")

    core = SimulatorCore(PARAMS, MISSION, integrate=refuse)
    answer_all(core)
    assert core.advance() is StepOutcome.REFUSED and core.step == 0
    assert core.failure == "the run ends at step 0 (0.000 s): plant step 0 refused: leg 2 at its stop"
    core.end_run("a second reason")
    assert "a second reason" not in core.failure  # the first reason stays
    assert answer_all(core) == [False] * 3


def test_a_held_plant_answers_the_same_step_again():
    core = SimulatorCore(PARAMS, MISSION, integrate=lambda: False)
    answer_all(core)
    assert core.advance() is StepOutcome.HELD and core.step == core.steps_taken == 0
    assert core.answers.missing == [1, 2, 3] and answer_all(core)[-1]  # answered again


def test_the_plant_log_goes_out_in_blocks_and_before_a_reset_which_opens_a_sequence_far_ahead():
    blocks = []
    core = SimulatorCore(PARAMS, MISSION, plant_log_steps=2, send_plant_log=lambda *block: blocks.append(block))
    for _ in range(3):
        answer_all(core)
        core.advance()
    assert [(first, count) for first, count, _ in blocks] == [(0, 2)]
    assert np.asarray(blocks[0][2]["thrust"]).reshape(2, 3).tolist() == [[HOVER] * 3] * 2
    with pytest.raises(ValueError, match="implausible state"):
        core.reset(np.full(18, 50.0), np.zeros(18))
    assert core.step == 3 and len(blocks) == 1  # nothing changed
    core.reset(*core.initial)
    assert [(first, count) for first, count, _ in blocks] == [(0, 2), (2, 1)]
    assert core.step == 3 + RESET_STEP_GAP and core.sequence_start
    assert answer_all(core, step=2) == [False] * 3 and answer_all(core)[-1]


def test_the_schedule_says_which_outputs_a_step_carries():
    schedule = OutputSchedule(truth_every=2, telemetry_every=3, pose_every=4, path_every=5, marker_every=6)
    assert schedule.due(12, forced=False) == (True, True, True, False, True)
    assert schedule.due(7, forced=True) == (True, True, False, False, False)


def test_the_timer_re_sends_reports_once_per_step_with_a_grace_for_the_first_and_paces_the_held_clock():
    timer = ResendTimer(LockstepTiming(resend_after_s=0.1, command_timeout_s=1.0, startup_grace_s=5.0), now=0.0)
    assert not timer.resend_due(0.05) and timer.resend_due(0.1)
    assert timer.first_command_resend_due(FIRST_COMMAND_RESEND_S)
    assert timer.lateness(2.0, step=0, first_step=True, missing=[2]) == ""  # within the startup grace
    report = timer.lateness(2.0, step=0, first_step=False, missing=[2])
    assert report == "step 0: no command from drone(s) [2] for 2.00 s; its state is re-sent every 0.1 s"
    assert timer.lateness(3.0, step=0, first_step=False, missing=[2]) == ""  # reported once
    timer.sent(10.0)
    assert timer.waiting_since == timer.sent_at == 10.0
    assert not timer.held_clock_due(10.0 + HELD_CLOCK_PERIOD_S / 2)
    later = 10.0 + 1.01 * HELD_CLOCK_PERIOD_S
    assert timer.held_clock_due(later) and timer.sent_at == later and not timer.held_clock_due(later)


def test_the_start_waits_for_the_controllers_to_stay_connected():
    gate = StartGate()
    assert not gate.update(True, 0.0) and not gate.update(True, SETTLE_S)
    assert not gate.update(False, SETTLE_S + 0.1)  # a break: the settling starts over
    assert not gate.update(True, 1.0) and gate.update(True, 1.0 + 1.01 * SETTLE_S)
    assert gate.update(False, 5.0)  # started for good

"""MissionSupervisor: states, mission time in steps, Table II statistics, against hand-computed sequences."""
import numpy as np
import pytest

from fpr_control.controllers.mission_supervisor import MissionSupervisor


def test_a_mission_runs_from_its_first_state_and_ends_after_its_duration_in_steps():
    supervisor = MissionSupervisor(dt=0.001)
    supervisor.begin(duration=0.003)
    ended = []
    for step in range(100, 106):
        supervisor.on_state(step)
        ended.append(supervisor.on_answer(np.zeros(9)))
    # started at step 100: mission time 0.003 s at step 103, where it ends; later answers change nothing
    assert ended == [False, False, False, True, False, False]
    assert supervisor.state == "done" and supervisor.start_step == 100
    assert supervisor.mission_time == pytest.approx(0.005)


def test_statistics_are_the_mean_and_largest_absolute_errors_while_running():
    supervisor = MissionSupervisor(dt=0.01)
    supervisor.begin(duration=10.0)
    errors = [np.full(9, -1.0), np.arange(9.0), np.full(9, 0.5)]
    for step, error in enumerate(errors):
        supervisor.on_state(step)
        supervisor.on_answer(error)
    np.testing.assert_allclose(supervisor.mean_abs_error, (1.0 + np.arange(9.0) + 0.5) / 3)
    np.testing.assert_allclose(supervisor.error_max, np.maximum(np.arange(9.0), 1.0))
    supervisor.hold()
    supervisor.on_state(3)
    assert not supervisor.on_answer(np.full(9, 100.0)) and supervisor.error_count == 3  # not running: not counted
    supervisor.begin(duration=1.0)
    assert supervisor.state == "pending" and supervisor.error_count == 0 and not supervisor.error_max.any()


def test_idle_until_a_goal_and_a_bad_state_name_is_refused():
    supervisor = MissionSupervisor(dt=0.001, state="idle")
    assert not supervisor.has_state and supervisor.mission_time == 0.0
    supervisor.on_state(7)
    assert supervisor.state == "idle" and supervisor.has_state and supervisor.start_step is None
    with pytest.raises(ValueError, match="expected one of"):
        MissionSupervisor(dt=0.001, state="flying")

"""Contact phases of a mission: parsing, their table, and the refusal of a push the drones cannot produce."""
import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.contact_mission import (ContactSchedule, check_contact_schedule, load_contact_mission)
from fpr_control.controllers.contact_monitor import ContactMonitor, contact_events
from fpr_control.controllers.mission_supervisor import MissionSupervisor
from fpr_control.maths.trajectory import Mission, MissionError

PROBE = RobotParameters(tool_geometry="sphere", tool_tip_position=(0.25, 0.0, -0.1), tool_radius=0.01)
START = {"x": 0.0, "y": 0.0, "z": 0.0, "phi_p": 0.0, "theta_p": 0.0, "psi_p": 0.0, "q1": -0.7854, "q2": -0.7854,
         "q3": -0.7854}


def push_mission(force, direction=(1.0, 0.0, 0.0)):
    document = {"start": START, "segments": [
        {"to": {"x": 0.1}, "duration": 2.0},
        {"to": {}, "duration": 2.0, "contact": {"force": force, "direction": list(direction)}},
        {"to": {}, "duration": 1.0, "contact": {"force": 0.0, "direction": list(direction)}},
        {"to": {"x": 0.0}, "duration": 2.0}]}
    return Mission.from_dict(document), ContactSchedule.from_segments(document["segments"])


def test_the_shipped_wall_push_mission_has_its_phases_and_can_be_flown():
    mission, schedule = load_contact_mission(config_path("mission_wall_push.yaml"))
    forces = [phase.force if phase else None for phase in schedule.phases]
    assert forces == [None, None, 5.0, 5.0, 5.0, 0.0, None, None]
    table = schedule.table()
    np.testing.assert_array_equal(table[2:6, 1:3], [[0.0, 5.0], [5.0, 5.0], [5.0, 5.0], [5.0, 0.0]])   # ramps
    check_contact_schedule(mission, schedule, RobotParameters.from_yaml(config_path("params.yaml"),
                                                                        config_path("tool_probe.yaml")))


def test_a_push_the_drones_cannot_produce_is_refused_naming_the_segment_and_the_drone():
    check_contact_schedule(*push_mission(20.0), PROBE)
    with pytest.raises(MissionError, match=r"segment 2 at t = .*pushing 400 N.*drone \d.*drone.max_thrust = 60 N"):
        check_contact_schedule(*push_mission(400.0), PROBE)
    # pushing down harder than the weight asks the drones to pull down, which eq. (28) cannot fly
    with pytest.raises(MissionError, match=r"segment 2 .*upward thrust .* below drone.min_thrust_z"):
        check_contact_schedule(*push_mission(75.0, (0.0, 0.0, -1.0)), PROBE)


@pytest.mark.parametrize("contact, message", [
    ({"force": 5.0}, "needs a 'direction'"), ({"force": -1.0, "direction": [1, 0, 0]}, "must be in"),
    ({"force": 5.0, "direction": [1, 0, 0], "stifness": 3.0}, "expected a mapping of force, direction, stiffness"),
    ({"force": "much", "direction": [1, 0, 0]}, "segment 1, contact")])
def test_a_malformed_phase_is_refused(contact, message):
    with pytest.raises(MissionError, match=message):
        ContactSchedule.from_segments([{"to": {}, "duration": 1.0, "contact": contact}])


def test_the_monitor_reports_lost_unexpected_and_excessive_contact_after_they_last():
    document = {"start": START, "segments": [
        {"to": {"x": 0.1}, "duration": 2.0},
        {"to": {}, "duration": 1.0, "contact": {"force": 5.0, "direction": [1.0, 0.0, 0.0]}},   # ramp up
        {"to": {}, "duration": 2.0, "contact": {"force": 5.0, "direction": [1.0, 0.0, 0.0]}},   # hold, 3-5 s
        {"to": {}, "duration": 1.0, "contact": {"force": 0.0, "direction": [1.0, 0.0, 0.0]}},   # ramp down
        {"to": {"x": 0.0}, "duration": 2.0}]}
    mission, schedule = Mission.from_dict(document), ContactSchedule.from_segments(document["segments"])
    times = np.arange(0.0, 8.0, 1e-3)
    wrenches = np.zeros((len(times), 6))
    wrenches[(times >= 2.5) & (times < 5.5), 0] = -5.0            # the wall pushes back along -n
    wrenches[(times >= 4.0) & (times < 4.2), 0] = 0.0             # lost for 0.2 s
    wrenches[(times >= 4.5) & (times < 4.52), 0] = 0.0            # 20 ms: noise, not reported
    wrenches[(times >= 4.7) & (times < 4.8), 0] = -30.0           # hit hard
    wrenches[(times >= 7.0) & (times < 7.1), 1] = 3.0             # touched in a free segment
    events = contact_events(PROBE, mission.tables.ends, schedule.table(), times, wrenches)
    assert [(round(e["start"], 3), round(e["end"], 3), e["worst"]) for e in events["contact_lost"]] == [
        (4.0, 4.199, 0.0)]   # not at the ramps' ends, where the setpoint is below twice the threshold
    assert [(round(e["start"], 3), round(e["end"], 3)) for e in events["unexpected_contact"]] == [(7.0, 7.099)]
    assert [(round(e["start"], 3), e["worst"]) for e in events["excessive_force"]] == [(4.7, 30.0)]
    assert ContactMonitor(PROBE, mission.tables.ends, schedule.table()).summary() == {
        "contact_lost": [], "unexpected_contact": [], "excessive_force": []}


def test_the_mission_supervisor_feeds_its_monitor_while_running_only():
    mission, schedule = push_mission(5.0)
    supervisor = MissionSupervisor(1e-3)
    supervisor.begin(mission.duration, ContactMonitor(PROBE, mission.tables.ends, schedule.table()))
    lost = np.zeros(6)   # nothing felt while the phase pushes 5 N
    assert supervisor.on_contact(lost) == []   # pending: not running yet
    reported = []
    for step in range(3500):
        supervisor.on_state(step)
        reported += supervisor.on_contact(lost)
        supervisor.on_answer(np.zeros(9))
    assert [event.kind for event in reported] == ["contact_lost"]
    assert supervisor.contact is not None and supervisor.contact.active() == reported

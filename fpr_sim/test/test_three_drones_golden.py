"""N = 3 stays what it was: the paper's and the short mission's in-process runs (noise and drag on, seed 0) give the
numbers recorded on main before the N-drone work (fpr_sim/test/golden/three_drones.json), bit for bit."""
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import ParameterError, RobotParameters
from fpr_control.controllers.contact_mission import check_contact_schedule, load_contact_mission
from fpr_control.maths.trajectory import Mission, MissionError
from fpr_sim.loop.closed_loop import ClosedLoop

GOLDEN = json.loads((Path(__file__).parent / "golden" / "three_drones.json").read_text())


def _digest(record, state) -> str:
    digest = hashlib.sha256()
    for name in ("time", "coordinates", "reference", "attitude_setpoint", "thrust", "torque", "saturated"):
        digest.update(np.ascontiguousarray(getattr(record, name)).tobytes())
    digest.update(np.ascontiguousarray(state).tobytes())
    return digest.hexdigest()


@pytest.mark.parametrize("mission_file", ["mission_short.yaml", "mission_paper.yaml"])
def test_three_drones_reproduce_mains_run_bit_for_bit(mission_file):
    golden = GOLDEN[mission_file]
    params = RobotParameters.from_yaml(config_path("params.yaml"))
    loop = ClosedLoop(params, Mission.from_yaml(config_path(mission_file)), seed=0)
    record, _ = loop.run()
    assert len(record.time) == golden["steps"]
    assert loop.state.tolist() == golden["final_state"]
    assert np.abs(record.errors()).mean(axis=0).tolist() == golden["error_means"]
    assert _digest(record, loop.state) == golden["digest"]


def test_a_three_leg_mission_is_refused_for_four_drones_until_adapted():
    params = RobotParameters().replace(drone_count=4)
    mission = Mission.from_yaml(config_path("mission_short.yaml"))
    with pytest.raises(ValueError, match="drone_count = 4"):
        ClosedLoop(params, mission)
    assert ClosedLoop(params, mission.for_drones(4)).state.size == 2 * (6 + 4 * 4) + 1 + 4   # adapted, it builds


@pytest.mark.parametrize("plant_overrides", [{"actuator.time_constant": [0.03] * 3},
                                             {"sensing.rate_hz": 120.0}])
def test_the_three_drone_rotors_and_sensing_are_refused_at_four_drones(plant_overrides):
    params = RobotParameters().replace(drone_count=4)
    mission = Mission.from_yaml(config_path("mission_short.yaml")).for_drones(4)
    with pytest.raises(ParameterError, match="three drones only"):
        ClosedLoop(params, mission, plant_overrides=plant_overrides)


def test_contact_phases_are_refused_at_four_drones_with_a_mission_error():
    mission, schedule = load_contact_mission(config_path("mission_wall_push.yaml"))
    params = RobotParameters().replace(drone_count=4)
    with pytest.raises(MissionError, match="3 drones only"):
        check_contact_schedule(mission.for_drones(4), schedule, params)

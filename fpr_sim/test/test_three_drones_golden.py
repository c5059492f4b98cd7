"""N = 3 stays what it was: the paper's and the short mission's in-process runs (noise and drag on, seed 0) give the
numbers recorded on main before the N-drone work (fpr_sim/test/golden/three_drones.json), bit for bit."""
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.trajectory import Mission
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


def test_the_in_process_loop_refuses_other_drone_counts_clearly():
    params = RobotParameters().replace(drone_count=4)
    with pytest.raises(ValueError, match="drone_count = 4"):
        ClosedLoop(params, Mission.from_yaml(config_path("mission_short.yaml")))

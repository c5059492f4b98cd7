"""Interaction control in the closed loop: a static push against closed forms, the believed world only, the default
bit for bit."""
import hashlib

import numpy as np
import pytest

from fpr_control.common.config_files import config_path
from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.contact_mission import ContactSchedule
from fpr_control.controllers.passive_controller import PassiveController
from fpr_control.maths.rotations import bryant_rotation
from fpr_control.maths.trajectory import Mission
from fpr_sim.loop.closed_loop import ClosedLoop
from fpr_sim.plant.scene import Scene

STIFFNESS, RADIUS, AHEAD, BELOW, WALL = 5.0e3, 0.01, 0.25, 0.1, 0.30
PROBE = RobotParameters(tool_geometry="sphere", tool_tip_position=(AHEAD, 0.0, -BELOW), tool_radius=RADIUS,
                        tool_mass=0.05, tool_center_of_mass=(0.15, 0.0, -0.06))
START = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.7854, -0.7854, -0.7854]


def wall(x=WALL, friction=0.3):
    return Scene.from_dict({"contact": {"stiffness": STIFFNESS, "damping": 5.0e3, "exponent": 1.0, "friction": friction,
                                        "friction_velocity": 1e-3},
                            "planes": [{"point": [x, 0.0, 0.0], "normal": [-1.0, 0.0, 0.0]}]})


def push(force=5.0, stiffness=0.0, standoff=0.005, hold=8.0, direction=(1.0, 0.0, 0.0)):
    """Approach to `standoff` of the wall, ramp the push up over 2 s, hold it (a force phase, or a compliant phase
    when `direction` is None)."""
    contact = {"force": force, "direction": list(direction), "stiffness": stiffness} if direction else \
        {"stiffness": stiffness}
    touch = WALL - AHEAD - RADIUS
    segments = [{"to": {"x": touch - standoff}, "duration": 3.0},
                {"to": {"x": touch}, "duration": 2.0, "contact": contact},
                {"to": {}, "duration": hold, "contact": contact}]
    document = {"start": START, "segments": segments}
    return Mission.from_dict(document), ContactSchedule.from_segments(segments)


def tool_centre(q):
    return q[:3] + bryant_rotation(q[3:6]) @ np.array([AHEAD, 0.0, -BELOW])


def test_a_static_push_settles_where_the_closed_form_says():
    """F = k d at the penetration the pose gives, F = the setpoint, and the drones' extra thrust along x is F."""
    mission, schedule = push(5.0)
    loop = ClosedLoop(PROBE, mission, noise=False, drag=False, scene=wall(), contact=schedule)
    record, _ = loop.run()
    q, q_dot = loop.coordinates()
    depth = tool_centre(q)[0] + RADIUS - WALL
    force = -record.contact_wrench[-1, 0]
    assert abs(q_dot[0]) < 2e-4   # at rest along n (the friction lets the tool creep along the wall at ~0.2 mm/s)
    assert force == pytest.approx(5.0, rel=5e-3)
    assert force == pytest.approx(STIFFNESS * depth, rel=1e-3)
    thrusts = sum(u * bryant_rotation(eta)[:, 2] for u, eta in zip(record.thrust[-1], q[9:].reshape(3, 3)))
    assert thrusts[0] == pytest.approx(force, rel=5e-3)   # what the creep leaves of rest
    assert record.contact_estimate[-1, 0] == pytest.approx(-force, rel=0.02)   # the estimate, without a sensor


def test_the_controller_reads_no_true_world_quantity():
    """A wall moved by a plant override changes the plant only: fed the same measurements, the controllers of both
    loops give the same outputs, bit for bit."""
    mission, schedule = push(5.0, hold=1.0)
    here = ClosedLoop(PROBE, mission, scene=wall(), contact=schedule)
    moved = ClosedLoop(PROBE, mission, scene=wall(), contact=schedule, plant_overrides={"scene.offset": [0.004, 0, 0]})
    assert moved.plant.scene.planes[0].point[0] == pytest.approx(WALL + 0.004)
    record, _ = here.run()
    ours, theirs = here.passive, moved.passive
    ours.reset(), theirs.reset()
    for k in range(0, len(record.time), 7):
        q, q_dot = record.coordinates[k], np.roll(record.coordinates[k], 1) * 0.01
        a, b = ours.update(record.time[k], q, q_dot), theirs.update(record.time[k], q, q_dot)
        np.testing.assert_array_equal(a.buffer, b.buffer)
        np.testing.assert_array_equal(ours.interaction.state, theirs.interaction.state)


# sha256 of the coordinates, thrusts, torques and attitude setpoints of the short mission (seed 3, noise and drag),
# as main gave them before interaction control (fe84190): the default parameters, and with the probe of
# tool_probe.yaml (whose wrench estimate then runs, and must change nothing).
DIGESTS = {"params.yaml": "35f24495f579b67af46fc0b6f059e4af8769f488924dfc96a568e0f3f2f02bdd",
           "tool_probe.yaml": "c7f9ae7c88b3bfdea64eed852a225d14d1a52bdc4d7a714a5929dbb932e6b545"}


@pytest.mark.parametrize("overlay", sorted(DIGESTS))
def test_without_contact_phases_the_controller_is_bit_identical_to_the_paper_s(overlay):
    files = [config_path("params.yaml")] + ([config_path(overlay)] if overlay != "params.yaml" else [])
    params = RobotParameters.from_yaml(*files)
    loop = ClosedLoop(params, Mission.from_yaml(config_path("mission_short.yaml")), seed=3)
    record, _ = loop.run()
    digest = hashlib.sha256()
    for array in (record.coordinates, record.thrust, record.torque, record.attitude_setpoint):
        digest.update(np.ascontiguousarray(array).tobytes())
    assert digest.hexdigest() == DIGESTS[overlay]
    assert (overlay == "params.yaml") == (not record.contact_estimate.any())   # estimated only with a tool
    assert PassiveController(params, loop.mission).interaction.active[0] == (overlay != "params.yaml")


def test_with_a_tool_and_an_empty_scene_the_estimate_stays_at_zero():
    """Hovering (no noise, drag on but no motion): nothing touches, nothing is felt."""
    mission = Mission.from_dict({"start": START, "segments": [{"to": {}, "duration": 3.0}]})
    loop = ClosedLoop(PROBE, mission, noise=False)
    record, _ = loop.run()
    assert np.abs(record.contact_estimate).max() < 1e-6

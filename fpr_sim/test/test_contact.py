"""The tool-scene contact inside the plant's step (src/contact.hpp), against closed forms and conservation laws."""
import math

import numpy as np
import pinocchio as pin
import pytest

from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.rotations import bryant_rotation
from fpr_control.maths.trajectory import Mission
from fpr_sim.loop.closed_loop import ClosedLoop
from fpr_sim.plant.plant import NQ, STATE_SIZE, Plant
from fpr_sim.plant.scene import EMPTY_SCENE, Scene

STIFFNESS, DAMPING, FRICTION, EPS = 2e4, 2e3, 0.3, 1e-3
SPHERE_BELOW = 0.1   # the sphere tool's centre, below O_p (m)
RADIUS = 0.01


def law(exponent=1.0, damping=DAMPING):
    return {"stiffness": STIFFNESS, "damping": damping, "exponent": exponent, "friction": FRICTION,
            "friction_velocity": EPS}


def floor(height, exponent=1.0, damping=DAMPING) -> Scene:
    return Scene.from_dict({"contact": law(exponent, damping),
                            "planes": [{"point": [0.0, 0.0, height], "normal": [0.0, 0.0, 1.0]}]})


def sphere_tool(params=None, **changes) -> RobotParameters:
    return (params or RobotParameters()).replace(tool_geometry="sphere", tool_tip_position=(0.0, 0.0, -SPHERE_BELOW),
                                                 tool_radius=RADIUS, **changes)


def robot_at_rest(plant, z=0.0):
    q = np.zeros(18)
    q[2] = z
    q[6:9] = -math.pi / 4
    return plant.to_internal(q)


def free_fall(plant, state, steps):
    """Zero thrust, no drag: the robot falls as one body until its tool meets the scene; yields each state."""
    for _ in range(steps):
        state = plant.step(state, np.zeros(3), np.zeros((3, 3)), drag=False)
        yield state


def sphere_centre(plant, state):
    truth = plant.ground_truth(state)
    return truth.platform_position + truth.platform_rotation @ np.array([0.0, 0.0, -SPHERE_BELOW])


# ---------------------------------------------------------------------- nothing to touch changes nothing
@pytest.mark.parametrize("params, scene", [(RobotParameters(), EMPTY_SCENE), (sphere_tool(), EMPTY_SCENE),
                                           (RobotParameters(), floor(0.0))])
def test_no_tool_or_an_empty_scene_leaves_the_step_bit_identical(params, scene):
    reference, plant = Plant(RobotParameters()), Plant(params, scene)
    x, y = robot_at_rest(reference), robot_at_rest(plant)
    u1, tau = np.array([20.0, 25.0, 23.0]), np.full((3, 3), 0.01)
    for _ in range(50):
        x, y = reference.step(x, u1, tau), plant.step(y, u1, tau)
    assert np.array_equal(x, y)
    assert not plant.contact_wrench().any()


def test_a_tool_with_mass_is_part_of_the_platform_and_a_massless_one_is_not():
    bare = pin.computeTotalMass(Plant().model)
    assert pin.computeTotalMass(Plant(sphere_tool()).model) == bare
    assert pin.computeTotalMass(Plant(sphere_tool(tool_mass=0.2)).model) == pytest.approx(bare + 0.2, abs=1e-12)


# ---------------------------------------------------------------------- the law at one state
def body_state(position, velocity) -> np.ndarray:
    """An internal state whose platform is at `position` with `velocity`, level and not turning."""
    state = np.zeros(STATE_SIZE)
    state[:3], state[NQ:NQ + 3] = position, velocity
    return state


@pytest.mark.parametrize("exponent", [1.0, 1.5])
def test_the_normal_force_is_hunt_crossley_and_never_pulls(exponent):
    plant = Plant(sphere_tool(), floor(0.0, exponent))
    depth = 0.003
    centre_height = RADIUS - depth
    for rate in (0.0, 0.05, -0.05, -10.0):   # d_dot = -v_z: approaching, leaving, leaving fast
        wrench = plant.contact_wrench_at(body_state([0.0, 0.0, centre_height + SPHERE_BELOW], [0.0, 0.0, -rate]))
        expected = max(0.0, STIFFNESS * depth ** exponent + DAMPING * depth ** exponent * rate)
        np.testing.assert_allclose(wrench[:3], [0.0, 0.0, expected], rtol=1e-12, atol=1e-12)
        # Applied at the sphere's lowest point, straight below the tool frame's origin: no moment about it.
        np.testing.assert_allclose(wrench[3:], 0.0, atol=1e-12)
    assert not plant.contact_wrench_at(body_state([0.0, 0.0, RADIUS + SPHERE_BELOW + 1e-6], [0, 0, -1])).any()


def test_friction_is_regularised_coulomb_against_the_slip():
    plant = Plant(sphere_tool(), floor(0.0, damping=0.0))
    depth, slip = 0.002, np.array([0.003, -0.004, 0.0])
    wrench = plant.contact_wrench_at(body_state([0.0, 0.0, RADIUS - depth + SPHERE_BELOW], slip))
    normal = STIFFNESS * depth
    expected = -FRICTION * normal * slip / math.sqrt(slip.dot(slip) + EPS ** 2)
    np.testing.assert_allclose(wrench[:3], [expected[0], expected[1], normal], rtol=1e-12)
    # At the contact point, RADIUS below the tool's origin: moment (0, 0, -RADIUS) x F about it.
    np.testing.assert_allclose(wrench[3:], np.cross([0.0, 0.0, -RADIUS], wrench[:3]), atol=1e-12)


def slide(push, steps=3000, dt=1e-3, mass=1.0, gravity=9.81):
    """A free body of `mass` under gravity and a horizontal `push` on the floor, driven by the plant's contact law
    (RK4 on position and velocity): returns the last velocity and the contact force."""
    plant = Plant(sphere_tool(), floor(0.0))
    rest = RADIUS - mass * gravity / STIFFNESS + SPHERE_BELOW   # the static penetration under the weight

    def acceleration(p, v):
        return (plant.contact_wrench_at(body_state(p, v))[:3] + [push, 0.0, -mass * gravity]) / mass

    p, v = np.array([0.0, 0.0, rest]), np.zeros(3)
    for _ in range(steps):
        a1 = acceleration(p, v)
        a2 = acceleration(p + dt / 2 * v, v + dt / 2 * a1)
        a3 = acceleration(p + dt / 2 * v + dt ** 2 / 4 * a1, v + dt / 2 * a2)
        a4 = acceleration(p + dt * v + dt ** 2 / 2 * a2, v + dt * a3)
        p, v = p + dt * v + dt ** 2 / 6 * (a1 + a2 + a3), v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
    return v, plant.contact_wrench_at(body_state(p, v))[:3]


def test_a_push_below_mu_n_sticks_and_one_above_slides_at_mu_n():
    weight = 9.81
    grip = FRICTION * weight
    velocity, force = slide(0.5 * grip)
    # Regularised friction creeps at v = eps F / sqrt((mu N)^2 - F^2): about 0.58 eps here, then holds.
    assert velocity[0] == pytest.approx(EPS * 0.5 / math.sqrt(1 - 0.25), rel=1e-3)
    assert force[0] == pytest.approx(-0.5 * grip, rel=1e-6) and force[2] == pytest.approx(weight, rel=1e-6)
    velocity, force = slide(2.0 * grip)
    assert velocity[0] == pytest.approx(3.0 * (2.0 * grip - grip), rel=1e-3)   # a = (F - mu N) / m for 3 s
    assert force[0] == pytest.approx(-grip, rel=1e-4)


# ---------------------------------------------------------------------- in the robot's dynamics
def bounce():
    """The whole robot, no thrust, falls 5 cm onto its sphere tool: (its energy plus the contact's elastic energy
    k d^2 / 2 after each step, whether the tool touches then, the energy at the start)."""
    scene = floor(-SPHERE_BELOW - RADIUS - 0.05)
    plant = Plant(sphere_tool(), scene)
    state = robot_at_rest(plant)
    start = plant.energy(state)
    floor_height = scene.planes[0].point[2]
    totals, touching = [], []
    for state in free_fall(plant, state, 1500):
        depth = max(0.0, RADIUS - (sphere_centre(plant, state)[2] - floor_height))
        totals.append(plant.energy(state) + STIFFNESS * depth ** 2 / 2)
        touching.append(depth > 0.0)
    return np.array(totals), np.array(touching), start


def flights(totals, touching):
    """The totals of each flight (the runs of steps out of contact), in order."""
    return np.split(totals, np.flatnonzero(np.diff(touching)) + 1)[::2]


def test_a_dropped_tool_bounces_losing_energy_and_never_gaining_any():
    """Energy plus elastic energy may only fall: constant between contacts, and each bounce loses some."""
    totals, touching, start = bounce()
    assert touching.any() and not touching.all()
    # RK4's own error, largest (~2e-4 J) over the steps where the contact begins or ends (the force's kink inside
    # a step), is far below what a contact loses (~1 J).
    assert np.diff(totals).max() < 1e-3
    assert totals[-1] < start - 0.1
    each = flights(totals, touching)
    assert len(each) >= 2 and all(np.ptp(flight) < 1e-5 for flight in each)
    assert all(later[0] < earlier[-1] - 1e-3 for earlier, later in zip(each, each[1:]))


def held_on_floor():
    """The controllers hold the robot for 15 s (no noise, no drag) where its probe is 2 mm into a Hertzian floor:
    (the final rates, the probe's penetration, the recorded contact force, the weight less the thrusts)."""
    params = sphere_tool(tool_mass=0.05, tool_center_of_mass=(0.0, 0.0, -0.05))
    start = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -math.pi / 4, -math.pi / 4, -math.pi / 4]
    mission = Mission.from_dict({"start": start, "segments": [{"to": {}, "duration": 15.0}]})
    floor_height = -SPHERE_BELOW - RADIUS + 0.002
    loop = ClosedLoop(params, mission, noise=False, drag=False, scene=floor(floor_height, exponent=1.5))
    record, _ = loop.run()
    np.testing.assert_array_equal(record.contact_wrench[-1], loop.plant.contact_wrench())
    q, qdot = loop.coordinates()
    centre_height = q[2] + (bryant_rotation(q[3:6]) @ [0.0, 0.0, -SPHERE_BELOW])[2]
    thrusts = sum(u * bryant_rotation(eta)[:, 2] for u, eta in zip(record.thrust[-1], q[9:].reshape(3, 3)))
    left_over = [0.0, 0.0, params.total_mass * params.gravity] - thrusts
    return qdot, RADIUS - (centre_height - floor_height), record.contact_wrench[-1, :3], left_over


def test_a_sphere_resting_on_a_floor_settles_where_the_closed_form_says():
    """At rest the contact force is k d^1.5 for the penetration the pose gives, and it is what the thrusts and the
    weight leave over."""
    qdot, depth, force, left_over = held_on_floor()
    assert np.abs(qdot).max() < 1e-3   # the observers' last slow mode is still dying out
    assert force[2] == pytest.approx(STIFFNESS * depth ** 1.5, rel=1e-3)
    np.testing.assert_allclose(force, left_over, atol=2e-3)


def test_a_plant_override_moves_the_scene_of_the_plant_and_nothing_the_controllers_are_built_with():
    """scene.offset is the true world's: lifted 10 cm, a floor out of reach comes under the hovering probe."""
    params = sphere_tool()
    mission = Mission.from_dict({"start": [0.0] * 6 + [-math.pi / 4] * 3, "segments": [{"to": {}, "duration": 1.0}]})
    scene = floor(-SPHERE_BELOW - RADIUS - 0.098)
    still = ClosedLoop(params, mission, noise=False, scene=scene)
    moved = ClosedLoop(params, mission, noise=False, scene=scene, plant_overrides={"scene.offset": [0.0, 0.0, 0.1]})
    assert moved.plant.scene.planes[0].point[2] == pytest.approx(scene.planes[0].point[2] + 0.1, abs=1e-15)
    assert moved.passive.params is moved.attitude.params is params and params.scene_offset == (0.0, 0.0, 0.0)
    assert moved.plant.params.scene_offset == (0.0, 0.0, 0.1)
    still_record, moved_record = still.run()[0], moved.run()[0]
    assert not still_record.contact_wrench.any() and moved_record.contact_wrench[:, 2].max() > 1.0


PEG_RADIUS, PEG_LENGTH, HOLE_RADIUS, HOLE_DEPTH, CHAMFER = 0.01, 0.1, 0.012, 0.05, 0.002
PEG_BELOW = 0.15   # the peg's end face, below O_p


def peg_in_hole(face_above_entry, lateral_velocity, tilt):
    """The robot, no thrust, with a peg pointing down, its end face `face_above_entry` above the entry of a
    chamfered hole (negative: inside it) and 1 mm off its axis; the platform pitched by `tilt`."""
    params = RobotParameters().replace(tool_geometry="peg", tool_tip_position=(0.0, 0.0, -PEG_BELOW),
                                       tool_tip_orientation=(math.pi, 0.0, 0.0), tool_radius=PEG_RADIUS,
                                       tool_length=PEG_LENGTH)
    q = np.zeros(18)
    q[4], q[6:9] = tilt, -math.pi / 4
    qdot = np.zeros(18)
    qdot[0] = lateral_velocity
    face = bryant_rotation(q[3:6]) @ [0.0, 0.0, -PEG_BELOW]
    entry = face + [0.001, 0.0, -face_above_entry]
    scene = Scene.from_dict({"contact": law(), "holes": [
        {"entry": entry.tolist(), "axis": [0.0, 0.0, 1.0], "radius": HOLE_RADIUS, "depth": HOLE_DEPTH,
         "chamfer": CHAMFER, "block_size": [0.2, 0.1]}]})
    plant = Plant(params, scene)
    return plant, plant.to_internal(q, qdot), entry


PEG_CASES = [(0.01, 0.0, 0.0), (0.01, 0.0, 0.03), (-0.01, 0.3, 0.0)]


def peg_depths(face_above_entry, lateral_velocity, tilt):
    """`peg_in_hole` run 0.8 s: (how far the peg got into the wall, into the bottom, the largest contact force)."""
    plant, state, entry = peg_in_hole(face_above_entry, lateral_velocity, tilt)
    into_wall, into_bottom, largest = -1.0, -1.0, 0.0
    for state in free_fall(plant, state, 800):
        truth = plant.ground_truth(state)
        axis = truth.platform_rotation @ [0.0, 0.0, -1.0]   # z_t: down along the peg
        face = truth.platform_position + PEG_BELOW * axis
        for centre in (face, face - PEG_LENGTH * axis):   # its end faces' centres; no rim reaches farther than r
            # Below the chamfer and what the entry face may be pressed in by, the wall alone bears.
            if CHAMFER + 0.005 < entry[2] - centre[2] < HOLE_DEPTH:
                into_wall = max(into_wall, np.linalg.norm((centre - entry)[:2]) + PEG_RADIUS - HOLE_RADIUS)
        into_bottom = max(into_bottom, entry[2] - HOLE_DEPTH - face[2])
        largest = max(largest, np.linalg.norm(plant.contact_wrench()[:3]))
    return into_wall, into_bottom, largest


@pytest.mark.parametrize("face_above_entry, lateral_velocity, tilt", PEG_CASES)
def test_a_peg_in_a_hole_with_clearance_never_crosses_its_walls_or_bottom(face_above_entry, lateral_velocity, tilt):
    """Dropped into the hole, or thrown sideways against its wall from inside it, at the plant's 1 kHz."""
    into_wall, into_bottom, largest = peg_depths(face_above_entry, lateral_velocity, tilt)
    assert largest > 10.0   # it did touch
    # 7 kg at up to 1.1 m/s on a face of 12 rim points of 20 kN/m each: some 6 mm into the bottom, never through.
    assert into_bottom < 0.01
    # The wall may take in at most what the whole robot's sideways kinetic energy compresses it by,
    # M v^2 / 2 = k d^2 / 2 (less: the legs' inertia is not all behind the peg), plus a millimetre for a drop.
    assert into_wall < max(lateral_velocity, 0.05) * math.sqrt(RobotParameters().total_mass / STIFFNESS) + 0.001

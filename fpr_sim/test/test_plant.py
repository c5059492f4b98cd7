"""Tests of the plant against expectations built independently of its code.

The reference quantities here come from closed forms written in this file (body poses as
functions of the paper coordinates, Newton-Euler for the whole robot, a hand-derived
static balance, eq. 21 of the paper), from finite differences of those closed forms, and
from `fpr_control.maths.rotations` (the shared Bryant conventions, tested on their own). None
goes through the plant's Pinocchio model except where the quantity is the model's own
(its energy).
"""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.rotations import (angular_velocity_matrix, angular_velocity_matrix_rate, bryant_angles,
                                   bryant_rotation)
from fpr_sim.plant import joint_charts, plant_kernels
from fpr_sim.plant.plant import STATE_SIZE, Plant, PlantError

G = 9.81
OFFSET = (0.03, -0.02, 0.05)
E_Z = np.array([0.0, 0.0, 1.0])


# ----------------------------------------------------------------------------- helpers
def random_configuration(rng, platform_tilt=0.4, drone_tilt=0.4):
    q = np.empty(18)
    q[:3] = rng.uniform(-1.0, 1.0, 3)
    q[3:5] = rng.uniform(-platform_tilt, platform_tilt, 2)
    q[5] = rng.uniform(-math.pi, math.pi)
    q[6:9] = rng.uniform(-1.45, -0.1, 3)
    for i in range(3):
        q[9 + 3 * i:11 + 3 * i] = rng.uniform(-drone_tilt, drone_tilt, 2)
        q[11 + 3 * i] = rng.uniform(-math.pi, math.pi)
    return q


def random_rates(rng, scale=1.0):
    return scale * np.concatenate([rng.normal(size=3) * 0.5, rng.normal(size=3) * 0.5,
                                   rng.normal(size=3), rng.normal(size=9)])


def random_inputs(rng):
    return rng.uniform(5.0, 30.0, 3), rng.normal(size=(3, 3)) * 0.2


# The drone frame D in its joint's frame J (plant.py's convention): x_D = y_J, y_D = z_J, z_D = x_J.
G_DRONE = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])


def reference_accelerations(plant, state, u1, tau, drag):
    """The plant's 18 internal accelerations by Pinocchio's Python ABA, the drone wrenches built here from their
    definitions: thrust u1 along z_D and the drag -A v_com (eq. 42) at the centre of mass c, torques tau in D."""
    model, data = plant.model, plant.data
    plant.to_paper(state)   # loads the state's charts into the model
    q, v = state[:18], state[18:36]
    pin.forwardKinematics(model, data, q, v)
    offsets = plant.params.joint_offsets()   # each drone's own
    fext = pin.StdVec_Force()
    for _ in range(model.njoints):
        fext.append(pin.Force.Zero())
    for i in range(3):
        c = offsets[i]
        joint = model.getJointId(f"drone{i + 1}")
        velocity = data.v[joint]
        v_com = G_DRONE.T @ velocity.linear + np.cross(G_DRONE.T @ velocity.angular, c)
        force = np.array([0.0, 0.0, u1[i]]) - (plant.params.drag_matrix @ v_com if drag else 0.0)
        fext[joint] = pin.Force(G_DRONE @ force, G_DRONE @ (np.cross(c, force) + tau[i]))
    return pin.aba(model, data, q, v, np.zeros(18), fext)


def leg_geometry(params, i):
    g = params.attachment_angles[i]
    u = np.array([math.cos(g), math.sin(g), 0.0])
    r = np.array([-math.sin(g), math.cos(g), 0.0])
    return u, r


def bodies(params, q):
    """Closed-form world poses of all seven bodies: (mass, centre of mass, R body->world, inertia)."""
    p = np.asarray(q[:3])
    rp = bryant_rotation(q[3:6])
    out = [(params.platform_mass, p, rp, params.platform_inertia_matrix)]
    offsets = np.asarray(params.joint_offset) + np.reshape(params.joint_offset_per_drone, (3, 3))
    masses = params.drone_mass * np.asarray(params.drone_mass_scale)
    inertias = np.asarray(params.drone_inertia) * np.reshape(params.drone_inertia_scale, (3, 3))
    for i in range(3):
        u, r = leg_geometry(params, i)
        x_leg = math.cos(q[6 + i]) * u - math.sin(q[6 + i]) * E_Z
        leg_rotation = rp @ np.column_stack([x_leg, r, np.cross(x_leg, r)])
        attachment = params.platform_radius * u
        out.append((params.leg_mass, p + rp @ (attachment + 0.5 * params.leg_length * x_leg), leg_rotation,
                    params.leg_inertia_matrix))
    for i in range(3):
        rd = bryant_rotation(q[9 + 3 * i:12 + 3 * i])
        out.append((masses[i], leg_tip(params, q, i) + rd @ offsets[i], rd, np.diag(inertias[i])))
    return out


def leg_tip(params, q, i):
    """O_i in the world: p + R_p (R_i + l_leg (cos q_i u_i - sin q_i z_p)) (docs/conventions.md)."""
    u, _ = leg_geometry(params, i)
    local = params.platform_radius * u + params.leg_length * (math.cos(q[6 + i]) * u - math.sin(q[6 + i]) * E_Z)
    return q[:3] + bryant_rotation(q[3:6]) @ local


def vee(m):
    return 0.5 * np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])


def body_kinematics(params, q, qdot, qddot, h=1e-4):
    """Per body: mass, x, v, a, R, I, omega and omega_dot (body frame) by central differences
    along the path q(t) = q + t qdot + t^2/2 qddot, whose first two derivatives at 0 are exact."""
    samples = [bodies(params, q + t * qdot + 0.5 * t * t * qddot) for t in (-h, 0.0, h)]
    out = []
    for (m, xm, rm, inertia), (_, x0, r0, _), (_, xp, rpl, _) in zip(*samples):
        r_dot = (rpl - rm) / (2 * h)
        r_ddot = (rpl - 2 * r0 + rm) / (h * h)
        out.append(dict(m=m, x=x0, v=(xp - xm) / (2 * h), a=(xp - 2 * x0 + xm) / (h * h), R=r0, I=inertia,
                        w=vee(r0.T @ r_dot), w_dot=vee(r0.T @ r_ddot)))
    return out


def drone_drag_forces(params, kin):
    """Eq. (42) for each drone, in the world: R_i (-A R_i^T v_i), v_i the centre-of-mass velocity."""
    a = params.drag_matrix
    return [b["R"] @ (-a @ (b["R"].T @ b["v"])) for b in kin[4:]]


def plant_step_paper(plant, q, qdot, u1, tau, steps, drag=True, dt=None):
    state = plant.to_internal(q, qdot)
    for _ in range(steps):
        state = plant.step(state, u1, tau, dt=dt, drag=drag)
    return state


@pytest.fixture(scope="module")
def params():
    return RobotParameters()


@pytest.fixture(scope="module")
def plant(params):
    return Plant(params)


@pytest.fixture(scope="module")
def offset_plant():
    return Plant(RobotParameters(joint_offset=OFFSET, drag=(0.4, 1.0, 2.5)))


# Each drone its own mass, inertia and joint offset (drone.mass_scale, .inertia_scale, .joint_offset_per_drone).
PER_DRONE = {"drone_mass_scale": (0.9, 1.0, 1.15), "drone_inertia_scale": (1.3, 0.8, 1.0, 1.0, 1.0, 1.0, 0.7, 1.2, 1.1),
             "joint_offset_per_drone": (0.0, 0.0, 0.0, -0.03, 0.01, 0.0, 0.0, 0.04, -0.02)}


@pytest.fixture(scope="module")
def per_drone_plant():
    return Plant(RobotParameters(joint_offset=OFFSET, drag=(0.4, 1.0, 2.5), **PER_DRONE))


@pytest.fixture
def plants(plant, offset_plant, per_drone_plant):
    return {"zero_offset": plant, "offset_and_anisotropic_drag": offset_plant, "per_drone": per_drone_plant}


# ----------------------------------------------------------------------- free fall
@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), OFFSET])
def test_free_fall_from_any_attitude(offset):
    params = RobotParameters(joint_offset=offset)
    plant = Plant(params)
    rng = np.random.default_rng(1)
    configurations = [random_configuration(rng) for _ in range(6)]
    extreme = random_configuration(rng, platform_tilt=1.4, drone_tilt=1.3)
    extreme[4] = 1.35           # platform tilted past 60 deg: its internal chart 1
    configurations.append(extreme)
    expected = np.zeros(18)
    expected[2] = -G
    for q in configurations:
        qddot = plant.forward_dynamics(q, np.zeros(18), np.zeros(3), np.zeros((3, 3)))
        np.testing.assert_allclose(qddot, expected, atol=1e-9)
        # Platform and leg-tip accelerations, from the closed form of O_i: g.
        kin = body_kinematics(params, q, np.zeros(18), qddot)
        for body in kin:
            np.testing.assert_allclose(body["a"], [0.0, 0.0, -G], atol=1e-6)
        for i in range(3):
            tip = [leg_tip(params, q + 0.5 * t * t * qddot, i) for t in (-1e-4, 0.0, 1e-4)]
            np.testing.assert_allclose((tip[2] - 2 * tip[1] + tip[0]) / 1e-8, [0.0, 0.0, -G], atol=1e-6)


# ------------------------------------------------------------------------- energy
@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), OFFSET])
def test_energy_of_unforced_undamped_plant_is_conserved_for_10_s(offset):
    plant = Plant(RobotParameters(joint_offset=offset))
    rng = np.random.default_rng(7)
    q = random_configuration(rng)
    qdot = random_rates(rng)
    state = plant.to_internal(q, qdot)
    e0 = plant.energy(state)
    k0 = plant.kinetic_energy(state)
    assert k0 > 1.0 and abs(e0) > 1.0
    zero_u, zero_tau = np.zeros(3), np.zeros((3, 3))
    worst = 0.0
    charts_seen = {tuple(state[36:])}
    for k in range(10_000):                         # 10 s at params.dt = 1 ms
        plant.step(state, zero_u, zero_tau, drag=False, out=state)
        if k % 10 == 9:
            worst = max(worst, abs(plant.energy(state) - e0))
            charts_seen.add(tuple(state[36:]))
    assert worst / abs(e0) < 1e-6
    assert worst / k0 < 1e-6
    # The free, tumbling motion also exercised the chart changes.
    assert len(charts_seen) > 1


def test_a_tumbling_drone_crosses_its_chart_singularity_without_harm():
    # Drone 1 spins at 6 rad/s about its own x axis: its z axis sweeps through r_1 (the
    # singular direction of chart 0) twice a second. No gravity, no inputs.
    params = RobotParameters(gravity=0.0)
    free = Plant(params)
    q = np.zeros(18)
    q[6:9] = -math.pi / 4
    qdot = np.zeros(18)
    qdot[9] = 6.0                      # phi_1 rate: omega = T eta_dot = (6, 0, 0) at eta = 0
    state = free.to_internal(q, qdot)
    e0 = free.energy(state)
    switches = 0
    closest = 0.0
    for k in range(2000):
        new = free.step(state, np.zeros(3), np.zeros((3, 3)), drag=False)
        switches += int(new[37] != state[37])
        state = new
        if k % 5 == 0:
            z_drone = free.ground_truth(state).drone_rotations[0][:, 2]
            closest = max(closest, abs(z_drone @ np.array([0.0, 1.0, 0.0])))   # r_1 = y
    assert closest > 0.999          # it went through chart 0's singular direction
    assert switches >= 1
    assert abs(free.energy(state) - e0) / e0 < 1e-8
    # With zero offset the drone keeps spinning freely: omega_1 stays (6, 0, 0) in its frame.
    truth = free.ground_truth(state)
    np.testing.assert_allclose(truth.drone_angular_velocities[0], [6.0, 0.0, 0.0], atol=1e-8)


# ---------------------------------------------------------------------- static hover
def hover_state(params, leg_angle=-math.pi / 4, platform_yaw=0.5, drone_yaws=(0.3, -1.0, 2.0)):
    """Static hover by a hand force balance: level platform, equal leg angles.

    Symmetry: each thrust lies in the vertical plane of its leg, t_i = t_r u_i + t_z z. The
    vertical balance of the whole robot gives t_z = M g / 3; the moment balance of leg i about
    its joint axis r_i (tip force t_i - m_d g z, leg weight at mid-leg) gives
    c (t_z - m_d g) + s t_r = c m_l g / 2, with c = cos q_i, s = sin q_i. The drones tilt
    so that z_i is along t_i (eqs. 28-29), their yaw is free, and u1_i = |t_i|.
    """
    total = params.platform_mass + 3 * (params.leg_mass + params.drone_mass)
    t_z = total * G / 3
    c, s = math.cos(leg_angle), math.sin(leg_angle)
    t_r = c * (0.5 * params.leg_mass * G + params.drone_mass * G - t_z) / s
    q = np.zeros(18)
    q[:3] = (0.2, -0.3, 1.5)
    q[5] = platform_yaw
    q[6:9] = leg_angle
    yaw = bryant_rotation(np.array([0.0, 0.0, platform_yaw]))
    u1 = np.empty(3)
    for i in range(3):
        u, _ = leg_geometry(params, i)
        t = t_r * (yaw @ u) + t_z * E_Z
        u1[i] = np.linalg.norm(t)
        q[9 + 3 * i] = -math.atan2(t[1], t[2])
        q[10 + 3 * i] = math.asin(t[0] / u1[i])
        q[11 + 3 * i] = drone_yaws[i]
        np.testing.assert_allclose(bryant_rotation(q[9 + 3 * i:12 + 3 * i]) @ E_Z, t / u1[i], atol=1e-15)
    return q, u1


def test_shared_values_given_per_drone_build_the_same_plant_bit_for_bit():
    """Per-drone values all equal to a shared one step exactly as that shared value (the per-drone keys' defaults
    change nothing), with drag and wind."""
    shared = Plant(RobotParameters(drone_mass=1.5 * 1.1, drone_inertia=(0.015 * 0.9, 0.015, 0.03),
                                   joint_offset=(0.01, -0.02, 0.005), drag=(0.4, 1.0, 2.5)))
    per_drone = Plant(RobotParameters(drone_mass_scale=(1.1,) * 3, drone_inertia_scale=(0.9, 1.0, 1.0) * 3,
                                      joint_offset_per_drone=(0.01, -0.02, 0.005) * 3, drag=(0.4, 1.0, 2.5)))
    rng = np.random.default_rng(41)
    for _ in range(3):
        q, qdot = random_configuration(rng), random_rates(rng)
        u1, tau = random_inputs(rng)
        after = [p.step(p.to_internal(q, qdot), u1, tau, wind=np.array([1.0, -2.0, 0.5])) for p in (shared, per_drone)]
        np.testing.assert_array_equal(*after)
        np.testing.assert_array_equal(shared.ground_truth(after[0]).drone_positions,
                                      per_drone.ground_truth(after[1]).drone_positions)


def test_static_hover_thrusts_hold_the_robot_still(plant, params):
    q, u1 = hover_state(params)
    # The balance is not trivial: the thrusts tilt outwards by ~14.6 deg at q_i = -pi/4.
    assert 0.2 < abs(q[9]) + abs(q[10]) < 0.4
    tau = np.zeros((3, 3))
    np.testing.assert_allclose(plant.forward_dynamics(q, np.zeros(18), u1, tau), np.zeros(18), atol=1e-9)
    np.testing.assert_allclose(plant.forward_dynamics(q, np.zeros(18), u1, tau, drag=True), np.zeros(18),
                               atol=1e-9)
    state = plant.to_internal(q)
    for _ in range(1000):                               # 1 s
        plant.step(state, u1, tau, out=state)
    q_end, qdot_end = plant.to_paper(state)
    np.testing.assert_allclose(q_end, q, atol=1e-9)
    np.testing.assert_allclose(qdot_end, np.zeros(18), atol=1e-9)
    # ... and a wrong thrust does not.
    assert np.abs(plant.forward_dynamics(q, np.zeros(18), 1.01 * u1, tau)).max() > 0.05


def test_hover_charts_are_well_conditioned(plant, params):
    q, _ = hover_state(params)
    state = plant.to_internal(q)
    np.testing.assert_array_equal(state[36:], np.zeros(4))
    margins = plant.chart_margins(state)
    assert margins[0] == pytest.approx(1.0)
    np.testing.assert_allclose(margins[1:], 1.0, atol=1e-12)   # drone z perpendicular to r_i


# --------------------------------------------------------------- drone attitude, eq. 21
def eq21_eta_ddot(params, eta, eta_dot, tau):
    inertia = params.drone_inertia_matrix
    t = angular_velocity_matrix(eta)
    omega = t @ eta_dot
    omega_dot = np.linalg.solve(inertia, tau - np.cross(omega, inertia @ omega))
    return np.linalg.solve(t, omega_dot - angular_velocity_matrix_rate(eta, eta_dot) @ eta_dot)


@pytest.mark.parametrize("drag", [False, True])
def test_drone_attitude_follows_eq21_independently_of_the_rest(plant, params, drag):
    rng = np.random.default_rng(3)
    for _ in range(10):
        q = random_configuration(rng, drone_tilt=0.8)
        qdot = random_rates(rng, scale=2.0)
        u1, tau = random_inputs(rng)
        qddot = plant.forward_dynamics(q, qdot, u1, tau, drag=drag)
        for i in range(3):
            k = slice(9 + 3 * i, 12 + 3 * i)
            np.testing.assert_allclose(qddot[k], eq21_eta_ddot(params, q[k], qdot[k], tau[i]), atol=1e-9)


def test_drone_angular_acceleration_matches_euler_without_using_t_dot(plant, params):
    # d/dt (T(eta) eta_dot) along the path, by finite differences, is Euler's omega_dot (eq. 18).
    rng = np.random.default_rng(4)
    q = random_configuration(rng)
    qdot = random_rates(rng, scale=2.0)
    u1, tau = random_inputs(rng)
    qddot = plant.forward_dynamics(q, qdot, u1, tau)
    inertia = params.drone_inertia_matrix
    h = 1e-5
    for i in range(3):
        k = slice(9 + 3 * i, 12 + 3 * i)

        def omega(t):
            return angular_velocity_matrix(q[k] + t * qdot[k] + 0.5 * t * t * qddot[k]) @ (qdot[k] + t * qddot[k])

        w = omega(0.0)
        expected = np.linalg.solve(inertia, tau[i] - np.cross(w, inertia @ w))
        np.testing.assert_allclose((omega(h) - omega(-h)) / (2 * h), expected, atol=1e-6)


def test_joint_offset_couples_the_attitude_dynamics(offset_plant):
    # With the joint away from the centre of mass, eq. (21) no longer holds: the test above can fail.
    rng = np.random.default_rng(5)
    q = random_configuration(rng)
    qdot = random_rates(rng)
    u1, tau = random_inputs(rng)
    qddot = offset_plant.forward_dynamics(q, qdot, u1, tau)
    residual = max(np.abs(qddot[9 + 3 * i:12 + 3 * i]
                          - eq21_eta_ddot(offset_plant.params, q[9 + 3 * i:12 + 3 * i], qdot[9 + 3 * i:12 + 3 * i],
                                          tau[i])).max() for i in range(3))
    assert residual > 1e-2


# --------------------------------------------------------------- Newton-Euler and drag
def newton_euler_residuals(params, q, qdot, qddot, u1, tau, drag):
    """Rate of linear and angular momentum (about the world origin) minus the external wrench."""
    kin = body_kinematics(params, q, qdot, qddot)
    gravity = params.gravity_vector
    momentum_rate = sum(b["m"] * b["a"] for b in kin)
    angular_rate = sum(b["m"] * np.cross(b["x"], b["a"])
                       + b["R"] @ (b["I"] @ b["w_dot"] + np.cross(b["w"], b["I"] @ b["w"])) for b in kin)
    force = sum(b["m"] * gravity for b in kin)
    moment = sum(np.cross(b["x"], b["m"] * gravity) for b in kin)
    drags = drone_drag_forces(params, kin) if drag else [np.zeros(3)] * 3
    for i, drone in enumerate(kin[4:]):
        f = drone["R"] @ np.array([0.0, 0.0, u1[i]]) + drags[i]     # thrust along z_i through the com
        force = force + f
        moment = moment + np.cross(drone["x"], f) + drone["R"] @ tau[i]
    return momentum_rate - force, angular_rate - moment


@pytest.mark.parametrize("which", ["zero_offset", "offset_and_anisotropic_drag", "per_drone"])
@pytest.mark.parametrize("drag", [False, True])
def test_whole_robot_obeys_newton_euler(plants, which, drag):
    p = plants[which]
    rng = np.random.default_rng(11)
    for k in range(5):
        q = random_configuration(rng)
        if k == 4:
            q[4] = 1.2                  # platform tilted past 60 deg: its internal chart 1
            assert p.to_internal(q)[36] == 1.0
        qdot = random_rates(rng)
        u1, tau = random_inputs(rng)
        qddot = p.forward_dynamics(q, qdot, u1, tau, drag=drag)
        force_residual, moment_residual = newton_euler_residuals(p.params, q, qdot, qddot, u1, tau, drag)
        np.testing.assert_allclose(force_residual, 0.0, atol=2e-5)
        np.testing.assert_allclose(moment_residual, 0.0, atol=2e-5)


@pytest.mark.parametrize("which", ["zero_offset", "offset_and_anisotropic_drag", "per_drone"])
def test_drag_is_minus_a_v_in_the_drone_frame(plants, which):
    # No thrust: the change of the whole robot's momentum rate that drag causes is sum_i R_i (-A v_i),
    # v_i the drone's centre-of-mass velocity in its own frame.
    p = plants[which]
    rng = np.random.default_rng(12)
    for _ in range(3):
        q = random_configuration(rng)
        qdot = random_rates(rng, scale=2.0)
        zero_u, zero_tau = np.zeros(3), np.zeros((3, 3))
        with_drag = p.forward_dynamics(q, qdot, zero_u, zero_tau, drag=True)
        without = p.forward_dynamics(q, qdot, zero_u, zero_tau, drag=False)
        kin_with = body_kinematics(p.params, q, qdot, with_drag)
        kin_without = body_kinematics(p.params, q, qdot, without)
        momentum_change = sum(b["m"] * (bw["a"] - b["a"]) for b, bw in zip(kin_without, kin_with))
        expected = sum(drone_drag_forces(p.params, kin_with))
        assert np.linalg.norm(expected) > 0.5
        np.testing.assert_allclose(momentum_change, expected, atol=1e-5)


def test_drag_on_a_translating_robot(params):
    # Everything moving at v (no rotation), no gravity, no thrust: each drone feels -R_i A R_i^T v.
    a = (0.4, 1.0, 2.5)
    p = Plant(params.replace(gravity=0.0, drag=a))
    rng = np.random.default_rng(13)
    q = random_configuration(rng, drone_tilt=0.6)
    qdot = np.zeros(18)
    qdot[:3] = (1.0, -2.0, 0.5)
    qddot = p.forward_dynamics(q, qdot, np.zeros(3), np.zeros((3, 3)), drag=True)
    kin = body_kinematics(p.params, q, qdot, qddot)
    expected = sum(b["R"] @ (-np.diag(a) @ (b["R"].T @ qdot[:3])) for b in kin[4:])
    np.testing.assert_allclose(sum(b["m"] * b["a"] for b in kin), expected, atol=1e-5)


# ------------------------------------------------------------ conversions, ground truth
@pytest.mark.parametrize("which", ["zero_offset", "offset_and_anisotropic_drag", "per_drone"])
def test_round_trip_and_ground_truth_closed_forms(plants, which):
    p = plants[which]
    params = p.params
    rng = np.random.default_rng(21)
    cases = [(random_configuration(rng), random_rates(rng)) for _ in range(8)]
    q_tilted = random_configuration(rng)
    q_tilted[4] = -1.3          # platform chart 1
    cases.append((q_tilted, random_rates(rng)))
    for q, qdot in cases:
        state = p.to_internal(q, qdot)
        assert state.shape == (STATE_SIZE,)
        q2, qdot2 = p.to_paper(state)
        np.testing.assert_allclose(q2, q, atol=1e-12)
        np.testing.assert_allclose(qdot2, qdot, atol=1e-12)
        truth = p.ground_truth(state)
        np.testing.assert_allclose(truth.q, q, atol=1e-12)
        np.testing.assert_allclose(truth.qdot, qdot, atol=1e-12)
        kin = body_kinematics(params, q, qdot, np.zeros(18))
        np.testing.assert_allclose(truth.platform_position, q[:3], atol=1e-15)
        np.testing.assert_allclose(truth.platform_rotation, bryant_rotation(q[3:6]), atol=1e-14)
        np.testing.assert_allclose(truth.platform_velocity, qdot[:3], atol=1e-15)
        np.testing.assert_allclose(truth.platform_angular_velocity,
                                   angular_velocity_matrix(q[3:6]) @ qdot[3:6], atol=1e-12)
        for i in range(3):
            k = slice(9 + 3 * i, 12 + 3 * i)
            rd = bryant_rotation(q[k])
            np.testing.assert_allclose(truth.joint_positions[i], leg_tip(params, q, i), atol=1e-14)
            np.testing.assert_allclose(truth.drone_positions[i], kin[4 + i]["x"], atol=1e-14)
            np.testing.assert_allclose(truth.drone_rotations[i], rd, atol=1e-14)
            np.testing.assert_allclose(truth.drone_velocities[i], kin[4 + i]["v"], atol=1e-7)
            np.testing.assert_allclose(truth.drone_angular_velocities[i],
                                       angular_velocity_matrix(q[k]) @ qdot[k], atol=1e-12)
            np.testing.assert_allclose(bryant_angles(truth.drone_rotations[i]), q[k], atol=1e-12)
            quaternion = truth.drone_quaternions()[i]
            np.testing.assert_allclose(_quaternion_matrix(quaternion), rd, atol=1e-14)
        np.testing.assert_allclose(_quaternion_matrix(truth.platform_quaternion()), truth.platform_rotation,
                                   atol=1e-14)


def _quaternion_matrix(xyzw):
    x, y, z, w = xyzw
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_paper_rates_and_accelerations_match_finite_differences_of_the_internal_motion(offset_plant):
    # Along the internal motion x(t) = (xq + t xv + t^2/2 xa), the paper coordinates' derivatives
    # must be the plant's qdot and forward_dynamics' qddot.
    p = offset_plant
    rng = np.random.default_rng(22)
    for _ in range(4):
        q = random_configuration(rng)
        qdot = random_rates(rng)
        u1, tau = random_inputs(rng)
        state = p.to_internal(q, qdot)
        xa = reference_accelerations(p, state, u1, tau, drag=True)

        def paper(t):
            moved = state.copy()
            moved[:18] = state[:18] + t * state[18:36] + 0.5 * t * t * xa
            moved[18:36] = state[18:36] + t * xa
            return p.to_paper(moved, near=q)

        h = 1e-4
        (qm, _), (q0, qd0), (qp, _) = paper(-h), paper(0.0), paper(h)
        np.testing.assert_allclose((qp - qm) / (2 * h), qd0, atol=1e-7)
        np.testing.assert_allclose((qp - 2 * q0 + qm) / (h * h), p.forward_dynamics(q, qdot, u1, tau, drag=True),
                                   atol=2e-5)


def test_to_paper_unwraps_drone_angles_near_a_reference(plant):
    q = np.zeros(18)
    q[6:9] = -0.5
    q[11] = 3.0
    state = plant.to_internal(q)
    near = q.copy()
    near[11] = 3.0 + 2 * math.pi * 2
    q_near, _ = plant.to_paper(state, near=near)
    assert q_near[11] == pytest.approx(3.0 + 4 * math.pi)
    assert plant.to_paper(state)[0][11] == pytest.approx(3.0)


def test_to_paper_drone_kernel_equals_the_shared_bryant_conventions():
    # to_paper converts the drones' joint frames in one compiled kernel; it must give
    # fpr_control.maths.rotations' bryant_angles and T(eta)^-1 (here by a linear solve), with unwrapping.
    rng = np.random.default_rng(24)
    for _ in range(200):
        eta = np.column_stack([rng.uniform(-math.pi, math.pi, 3), rng.uniform(-1.5, 1.5, 3),
                               rng.uniform(-math.pi, math.pi, 3)])
        rotation = bryant_rotation(eta)                                  # R_D (3, 3, 3)
        omega = rng.normal(size=(3, 3)) * 3.0                            # omega_D (3, 3)
        joint_rotation = np.ascontiguousarray(rotation[:, :, [2, 0, 1]])  # R_J = R_D G^T
        joint_velocity = np.hstack([rng.normal(size=(3, 3)), omega[:, [2, 0, 1]]])   # (v, omega_J = G omega_D)
        expected = bryant_angles(rotation)

        def convert(near):
            q, qdot = np.empty(18), np.empty(18)
            plant_kernels._paper_coordinates(np.zeros(40), joint_rotation, joint_velocity,
                                             np.zeros(18) if near is None else np.r_[np.zeros(9), near.ravel()],
                                             near is not None, q, qdot)
            return q[9:].reshape(3, 3), qdot[9:].reshape(3, 3)

        angles, rates = convert(None)
        np.testing.assert_allclose(angles, expected, rtol=0, atol=1e-15)
        np.testing.assert_allclose(rates, np.linalg.solve(angular_velocity_matrix(expected), omega[..., None])[..., 0],
                                   rtol=1e-12, atol=1e-12)
        near = eta + 2 * math.pi * rng.integers(-3, 4, (3, 3)) + rng.uniform(-3.0, 3.0, (3, 3))
        unwrapped, unwrapped_rates = convert(near)
        np.testing.assert_allclose(bryant_rotation(unwrapped), rotation, atol=1e-14)
        np.testing.assert_array_equal(unwrapped[:, 1], angles[:, 1])
        assert np.abs(unwrapped[:, ::2] - near[:, ::2]).max() <= math.pi + 1e-12
        np.testing.assert_allclose(unwrapped_rates, rates, rtol=1e-12, atol=1e-12)   # psi + 2 pi k


@pytest.mark.parametrize("which", ["zero_offset", "offset_and_anisotropic_drag", "per_drone"])
def test_to_paper_equals_ground_truth_which_uses_the_shared_conventions(plants, which):
    # ground_truth converts with bryant_angles and a batched solve of T; to_paper with its scalar path.
    p = plants[which]
    rng = np.random.default_rng(25)
    for k in range(20):
        q = random_configuration(rng, platform_tilt=1.5, drone_tilt=1.4)
        state = p.to_internal(q, random_rates(rng, scale=2.0))
        for _ in range(k % 3):
            state = p.step(state, *random_inputs(rng))
        near = q + 2 * math.pi * rng.integers(-2, 3, 18)
        for reference in (None, near):
            truth = p.ground_truth(state, near=reference)
            q_paper, qdot_paper = p.to_paper(state, near=reference)
            np.testing.assert_allclose(q_paper, truth.q, rtol=0, atol=1e-13)
            np.testing.assert_allclose(qdot_paper, truth.qdot, rtol=1e-12, atol=1e-12)


def test_a_change_of_chart_changes_nothing_physical(offset_plant):
    p = offset_plant
    rng = np.random.default_rng(23)
    q = random_configuration(rng)
    qdot = random_rates(rng)
    u1, tau = random_inputs(rng)
    a = p.to_internal(q, qdot)
    b = a.copy()
    for slot in range(4):
        joint_charts.switch_chart(b, slot)
    np.testing.assert_array_equal(b[36:], np.ones(4))
    assert np.abs(b[:36] - a[:36]).max() > 0.1
    for x, y in zip(p.to_paper(a), p.to_paper(b)):
        np.testing.assert_allclose(x, y, atol=1e-12)
    assert p.energy(a) == pytest.approx(p.energy(b), rel=1e-13)
    for _ in range(200):
        a = p.step(a, u1, tau)
        b = p.step(b, u1, tau)
    for x, y in zip(p.to_paper(a), p.to_paper(b)):
        np.testing.assert_allclose(x, y, atol=1e-9)


# --------------------------------------------------------------------------- integrator
def test_rk4_is_fourth_order(offset_plant):
    p = offset_plant
    rng = np.random.default_rng(31)
    q = random_configuration(rng)
    qdot = random_rates(rng)
    u1, tau = random_inputs(rng)
    duration = 0.24
    reference = plant_step_paper(p, q, qdot, u1, tau, 480, dt=duration / 480)
    errors = []
    for n in (12, 24, 48):
        end = plant_step_paper(p, q, qdot, u1, tau, n, dt=duration / n)
        errors.append(np.abs(end[:36] - reference[:36]).max())
    assert errors[0] > 1e-8
    for coarse, fine in zip(errors, errors[1:]):
        assert 12.0 < coarse / fine < 20.0


@pytest.mark.parametrize("which", ["offset_and_anisotropic_drag", "per_drone"])
@pytest.mark.parametrize("drag", [False, True])
def test_compiled_step_is_textbook_rk4_on_the_python_aba(plants, which, drag):
    # The C++ step (fpr_sim/src/plant_step.cpp) against classical RK4 written here on Pinocchio's Python ABA with
    # the drone wrenches built here (reference_accelerations).
    p = plants[which]
    rng = np.random.default_rng(33)
    for _ in range(5):
        state = p.to_internal(random_configuration(rng), random_rates(rng))
        u1, tau = random_inputs(rng)
        h = 2e-3

        def derivative(x):
            return np.concatenate([x[18:36], reference_accelerations(p, x, u1, tau, drag)])

        def moved(by):
            x = state.copy()
            x[:36] += by
            return x

        k1 = derivative(state)
        k2 = derivative(moved(0.5 * h * k1))
        k3 = derivative(moved(0.5 * h * k2))
        k4 = derivative(moved(h * k3))
        expected = state[:36] + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        np.testing.assert_allclose(p.step(state, u1, tau, dt=h, drag=drag)[:36], expected, rtol=0, atol=1e-12)


def test_step_defaults_to_params_dt_and_does_not_touch_its_input(plant, params):
    rng = np.random.default_rng(32)
    state = plant.to_internal(random_configuration(rng), random_rates(rng))
    before = state.copy()
    u1, tau = random_inputs(rng)
    new = plant.step(state, u1, tau)
    np.testing.assert_array_equal(state, before)
    np.testing.assert_array_equal(new, plant.step(state, u1, tau, dt=params.dt))
    out = state.copy()
    assert plant.step(out, u1, tau, out=out) is out
    np.testing.assert_array_equal(out, new)
    assert not np.array_equal(plant.step(state, u1, tau, drag=False), new)


def test_simulate_is_repeated_steps(plant):
    rng = np.random.default_rng(34)
    state = plant.to_internal(random_configuration(rng), random_rates(rng))
    u1, tau = random_inputs(rng)
    expected = state
    for _ in range(25):
        expected = plant.step(expected, u1, tau)
    np.testing.assert_array_equal(plant.simulate(state, u1, tau, 25), expected)


# ------------------------------------------------------------------------- bad input
@pytest.mark.parametrize("u1, tau", [
    (np.array([1.0, np.nan, 1.0]), np.zeros((3, 3))),
    (np.ones(3), np.array([[0.0, 0.0, np.inf], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])),
    (np.array([1.0, -0.1, 1.0]), np.zeros((3, 3))),
    (np.ones(4), np.zeros((3, 3))),
    (np.ones(3), np.zeros(9)),
])
def test_bad_inputs_are_refused_and_leave_the_state_alone(plant, u1, tau):
    state = plant.to_internal(hover_state(plant.params)[0])
    before = state.copy()
    with pytest.raises(ValueError):
        plant.step(state, u1, tau, out=state)
    np.testing.assert_array_equal(state, before)
    with pytest.raises(ValueError):
        plant.forward_dynamics(np.zeros(18), np.zeros(18), u1, tau)


def test_bad_states_and_steps_are_refused(plant):
    q, u1 = hover_state(plant.params)
    state = plant.to_internal(q)
    tau = np.zeros((3, 3))
    with pytest.raises(ValueError):
        plant.step(state[:36], u1, tau)
    bad_chart = state.copy()
    bad_chart[37] = 0.5
    with pytest.raises(ValueError):
        plant.step(bad_chart, u1, tau)
    for dt in (0.0, -1e-3, float("nan")):
        with pytest.raises(ValueError):
            plant.step(state, u1, tau, dt=dt)
    with pytest.raises(ValueError):
        plant.to_internal(np.full(18, np.nan))
    diverging = state.copy()
    diverging[18:36] = 1e160
    with pytest.raises(PlantError):
        plant.step(diverging, u1, tau, out=diverging)
    assert diverging[18] == 1e160
    # The plant is still usable afterwards.
    np.testing.assert_allclose(plant.to_paper(plant.step(state, u1, tau))[0], q, atol=1e-12)

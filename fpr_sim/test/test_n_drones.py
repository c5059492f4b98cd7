"""N drones (geometry.drone_count = 4 and 6) in the pure core: the plant built from N conserves energy without inputs
or drag, holds a closed-form static hover, and its passive accelerations are those of the reduced model of eq. (22)
over 6 + N coordinates (the decoupling of section III-C for N legs)."""
import numpy as np
import pytest

from fpr_control.common.parameters import RobotParameters
from fpr_control.controllers.thrust_allocation import allocate_thrusts
from fpr_control.controllers.thrust_mapping import attitude_for_thrusts
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.rotations import bryant_rotation
from fpr_sim.plant.plant import Plant, coordinate_names

COUNTS = [4, 6]


@pytest.fixture(scope="module", params=COUNTS)
def models(request):
    params = RobotParameters().replace(drone_count=request.param)
    return params, Plant(params), ReducedModel(params)


def random_state(rng, count):
    q = np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5, 3), rng.uniform(-1.4, -0.2, count),
                        rng.uniform(-0.6, 0.6, 3 * count)])
    return q, rng.normal(scale=0.7, size=6 + 4 * count)


def test_the_plant_has_6_plus_4n_coordinates(models):
    params, plant, _ = models
    n = params.drone_count
    assert plant.model.nq == 6 + 4 * n and len(coordinate_names(n)) == 6 + 4 * n
    assert coordinate_names(3) == coordinate_names(3)[:6] + ("q1", "q2", "q3") + coordinate_names(3)[9:]
    q, q_dot = random_state(np.random.default_rng(1), n)
    back_q, back_rates = plant.to_paper(plant.to_internal(q, q_dot))
    np.testing.assert_allclose(back_q, q, atol=1e-12)
    np.testing.assert_allclose(back_rates, q_dot, atol=1e-10)


def test_energy_is_conserved_without_inputs_or_drag(models):
    params, plant, _ = models
    n = params.drone_count
    q, q_dot = random_state(np.random.default_rng(2), n)
    state = plant.to_internal(q, 0.3 * q_dot)
    start = plant.energy(state)
    for _ in range(300):   # 0.3 s of free motion: RK4's error at 1 ms is far below the bound
        state = plant.step(state, np.zeros(n), np.zeros((n, 3)), drag=False)
    assert abs(plant.energy(state) - start) < 1e-6 * max(1.0, abs(start))


def test_static_hover_holds_with_the_closed_form_thrusts(models):
    """Level platform, every leg at q: each drone's thrust t_i = a u_i + b z with b = m_total g / N (vertical
    balance) and a = cos q (m_leg g / 2 - (b - m_drone g)) / sin q (the leg's moment about its revolute axis);
    the reduced model's allocation finds it, and with the drones tilted along it the full plant stays at rest."""
    params, plant, reduced = models
    n, g, leg = params.drone_count, params.gravity, -0.6
    b = params.total_mass * g / n
    a = np.cos(leg) * (params.leg_mass * g / 2.0 - (b - params.drone_mass * g)) / np.sin(leg)
    gamma = np.asarray(params.attachment_angles)
    expected = np.stack([a * np.cos(gamma), a * np.sin(gamma), np.full(n, b)], axis=1)
    q_p = np.concatenate([[0.0, 0.0, 1.0, 0.0, 0.0, 0.0], np.full(n, leg)])
    forces = reduced.generalized_forces(q_p, np.zeros(6 + n), np.zeros(6 + n))
    thrusts = allocate_thrusts(reduced.jacobian(q_p), forces, params.min_thrust_z, params.max_thrust)
    np.testing.assert_allclose(thrusts.reshape(n, 3), expected, rtol=1e-9, atol=1e-9)
    angles = attitude_for_thrusts(expected, params.min_thrust_z, params.max_thrust, 0.0)[2]
    q = np.concatenate([q_p, angles.ravel()])
    accelerations = plant.forward_dynamics(q, np.zeros(6 + 4 * n), np.linalg.norm(expected, axis=1), np.zeros((n, 3)))
    np.testing.assert_allclose(accelerations, 0.0, atol=1e-9)


def test_plant_passive_accelerations_match_the_reduced_model(models):
    params, plant, reduced = models
    n = params.drone_count
    rng = np.random.default_rng(3)
    for _ in range(10):
        q, q_dot = random_state(rng, n)
        thrust, torque = rng.uniform(5, 40, n), rng.normal(scale=0.3, size=(n, 3))
        world_thrusts = (bryant_rotation(q[6 + n:].reshape(n, 3))[:, :, 2] * thrust[:, None]).ravel()  # eq. (23)
        expected = reduced.forward_dynamics(q[:6 + n], q_dot[:6 + n], world_thrusts)
        np.testing.assert_allclose(plant.forward_dynamics(q, q_dot, thrust, torque)[:6 + n], expected, atol=1e-8)


def test_a_wrong_drone_count_is_refused_naming_both_keys():
    with pytest.raises(ValueError, match="attachment_angles has 3 angles"):
        RobotParameters(drone_count=4, attachment_angles=(0.0, 1.0, 2.0))
    with pytest.raises(ValueError, match="share an attachment"):
        RobotParameters(drone_count=4, attachment_angles=(0.0, 1.0, 1.0, 2.0))
    with pytest.raises(ValueError, match="drone_count"):
        RobotParameters.from_flat({**RobotParameters().to_flat(), "geometry.drone_count": 9})
    assert RobotParameters().attachment_angles == (0.0, 2.0 * np.pi / 3.0, -2.0 * np.pi / 3.0)


def test_noise_and_attitude_controllers_follow_n():
    """The measurement noise draws 6 + 4N coordinates and rates per step within its amplitude; the attitude
    controllers are N, and at a level setpoint with zero errors each gives u1 = z_i . t_i^d (eq. 30), no torque."""
    from fpr_control.controllers.attitude_controller import AttitudeController
    from fpr_sim.plant.noise import MeasurementNoise
    params = RobotParameters().replace(drone_count=6)
    noise_q, noise_rate = MeasurementNoise(params, seed=1).sample()
    assert noise_q.shape == noise_rate.shape == (30,) and np.abs(noise_q).max() <= params.noise_amplitude
    attitude = AttitudeController(params)
    setpoints = np.zeros((4, 6, 3))
    setpoints[0, :, 2] = np.arange(20.0, 26.0)
    thrust, torque = attitude.update_stacked(np.zeros((6, 3)), np.zeros((6, 3)), setpoints)
    np.testing.assert_allclose(thrust, np.arange(20.0, 26.0))
    np.testing.assert_allclose(torque, 0.0, atol=1e-12)


@pytest.mark.parametrize("count", COUNTS)
def test_n_drones_fly_the_adapted_paper_mission_in_process(count):
    """The closed loop at N (noise and drag on, the drag unknown to the controller): the first 3 s of the paper
    mission adapted to N legs stay within the paper's bounds, every drone lifting its share."""
    from fpr_control.common.config_files import config_path
    from fpr_control.maths.trajectory import Mission
    from fpr_sim.loop import report
    from fpr_sim.loop.closed_loop import ClosedLoop
    params = RobotParameters.from_yaml(config_path("params.yaml")).replace(drone_count=count)
    loop = ClosedLoop(params, Mission.from_yaml(config_path("mission_paper.yaml")).for_drones(count), seed=0)
    record, _ = loop.run(3.0)
    summary = report.summarise(record, 0, 1.0, params)
    assert len(summary["mean_abs_error"]) == 6 + 4 * count
    assert report.within_paper_bounds(summary)
    assert record.thrust.shape == (3000, count) and record.thrust.min() > 0.5 * params.total_mass * 9.81 / count

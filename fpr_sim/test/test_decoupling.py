"""Section III-C held between the two models: the plant's passive accelerations equal M^-1 (J^T t - c) of the reduced
model."""
import numpy as np
import pytest

from fpr_control.common.parameters import RobotParameters
from fpr_control.maths.reduced_model import ReducedModel
from fpr_control.maths.rotations import bryant_rotation
from fpr_sim.plant.plant import Plant


@pytest.fixture(scope="module")
def models():
    params = RobotParameters()
    return params, Plant(params), ReducedModel(params)


def random_state(rng):
    q = np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5, 3), rng.uniform(-1.4, -0.2, 3),
                        rng.uniform(-0.6, 0.6, 9)])
    return q, rng.normal(scale=0.7, size=18)


def test_plant_passive_accelerations_match_the_reduced_model(models):
    params, plant, reduced = models
    rng = np.random.default_rng(3)
    for _ in range(25):
        q, q_dot = random_state(rng)
        thrust, torque = rng.uniform(5, 40, 3), rng.normal(scale=0.3, size=(3, 3))
        world_thrusts = (bryant_rotation(q[9:].reshape(3, 3))[:, :, 2] * thrust[:, None]).ravel()  # eq. (23)
        expected = reduced.forward_dynamics(q[:9], q_dot[:9], world_thrusts)
        np.testing.assert_allclose(plant.forward_dynamics(q, q_dot, thrust, torque)[:9], expected, atol=1e-8)


def test_drone_torques_do_not_reach_the_passive_architecture(models):
    """With the joints at the drone centres of mass, torques change no passive acceleration (eqs. 21-22)."""
    _, plant, _ = models
    rng = np.random.default_rng(4)
    q, q_dot = random_state(rng)
    thrust = rng.uniform(5, 40, 3)
    calm = plant.forward_dynamics(q, q_dot, thrust, np.zeros((3, 3)))
    twisted = plant.forward_dynamics(q, q_dot, thrust, rng.normal(size=(3, 3)))
    np.testing.assert_allclose(twisted[:9], calm[:9], atol=1e-10)
    assert np.abs(twisted[9:] - calm[9:]).max() > 1.0


def test_an_offset_joint_breaks_the_decoupling(models):
    """The paper's caveat (section II): a joint away from the centre of mass couples drone rotation back."""
    params, _, _ = models
    offset = Plant(params.replace(joint_offset=(0.0, 0.0, 0.05)))
    rng = np.random.default_rng(5)
    q, q_dot = random_state(rng)
    thrust = rng.uniform(5, 40, 3)
    calm = offset.forward_dynamics(q, q_dot, thrust, np.zeros((3, 3)))
    twisted = offset.forward_dynamics(q, q_dot, thrust, rng.normal(size=(3, 3)))
    assert np.abs(twisted[:9] - calm[:9]).max() > 1e-3

"""Shared fixtures of fpr_control's tests."""
import numpy as np
import pytest

from fpr_control.parameters import RobotParameters


@pytest.fixture
def params() -> RobotParameters:
    return RobotParameters()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20180101)


def random_passive_state(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A non-singular q_p (legs in the nominal workspace) and a random q_p_dot."""
    q = np.concatenate([rng.uniform(-1, 1, 3), rng.uniform(-0.6, 0.6, 3), rng.uniform(-1.4, -0.2, 3)])
    return q, rng.normal(size=9)

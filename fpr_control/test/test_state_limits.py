"""The limits of a plausible state (fpr_control.state_limits): what is refused, and what is named."""
import math

import numpy as np
import pytest

from fpr_control.state_limits import state_violation


def hover():
    return np.concatenate([[0.0] * 6, [-0.7854] * 3, [0.0] * 9]), np.zeros(18)


def test_a_hover_and_a_brisk_flight_are_plausible():
    q, q_dot = hover()
    assert state_violation(q, q_dot) is None
    q_dot[:] = 5.0
    q[9:] = 0.5
    assert state_violation(q, q_dot) is None


@pytest.mark.parametrize("vector, index, value, words", [
    ("q_dot", 12, 1e5, "phi2_dot = 100000"),
    ("q_dot", 0, -60.0, "x_dot = -60"),
    ("q", 2, 2e3, "z = 2000"),
    ("q", 13, math.pi / 2, "theta2 = 1.5708"),
    ("q", 4, -math.pi / 2, "theta_p"),
    ("q", 6, -1.6, "q1 = -1.6"),
    ("q", 11, 4.0, "psi1 = 4"),
    ("q", 7, float("nan"), "q2 = nan"),
    ("q_dot", 17, float("inf"), "psi3_dot = inf"),
])
def test_implausible_values_are_named(vector, index, value, words):
    q, q_dot = hover()
    {"q": q, "q_dot": q_dot}[vector][index] = value
    assert words in state_violation(q, q_dot)

"""The limits of a plausible state (fpr_control.interface.state_limits): what is refused, and what is named."""
import math

import numpy as np
import pytest

from fpr_control.interface.state_limits import _LIMITS, state_violation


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


def limit_by_limit(q, q_dot) -> bool:
    """The oracle: every entry of _LIMITS checked on its own, as the module docstring states them."""
    vectors = {"q": q, "q_dot": q_dot}
    return all(np.all(np.abs(vectors[v][i]) < bound) if excluded else np.all(np.abs(vectors[v][i]) <= bound)
               for v, i, bound, excluded, _ in _LIMITS)


def test_the_one_pass_check_agrees_with_each_limit_on_states_at_and_around_the_bounds():
    rng = np.random.default_rng(3)
    bounds = np.array([1000.0] * 3 + [math.pi] * 15), np.array([50.0] * 3 + [100.0] * 15)
    bounds[0][[4, 10, 13, 16]] = math.pi / 2
    bounds[0][6:9] = math.pi / 2 + 1e-9
    refused = 0
    for _ in range(3000):
        # Each coordinate near its bound: below, at, just above, or far beyond it (and now and then NaN).
        q, q_dot = (bound * rng.choice([0.5, 0.999999, 1.0, 1.000001, 3.0], 18, p=[0.9, 0.03, 0.03, 0.03, 0.01])
                    * rng.choice([-1.0, 1.0], 18) for bound in bounds)
        if rng.random() < 0.01:
            q[rng.integers(18)] = float("nan")
        expected = limit_by_limit(q, q_dot)
        assert (state_violation(q, q_dot) is None) == expected, (q, q_dot)
        refused += not expected
    assert 300 < refused < 2900  # both outcomes well represented


@pytest.mark.parametrize("shape", [(18,), (6, 3)])
def test_within_magnitude_accepts_the_limit_and_refuses_beyond_it_nan_and_inf(shape, rng):
    from fpr_control.interface.state_limits import within_magnitude

    values = rng.uniform(-1.0, 1.0, shape)
    assert within_magnitude(values, 1.0)
    for bad, expected in ((1.0, True), (-1.0, True), (1.0 + 1e-12, False), (float("nan"), False),
                          (float("-inf"), False)):
        trial = values.copy()
        trial.flat[rng.integers(trial.size)] = bad
        assert within_magnitude(trial, 1.0) is expected == bool(np.all(np.abs(trial) <= 1.0)), bad

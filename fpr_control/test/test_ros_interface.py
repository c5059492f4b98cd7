"""The message checks of fpr_control.interface.ros_interface: what each refuses, and the field it names."""
import numpy as np
import pytest

pytestmark = pytest.mark.ros  # ros_interface imports rclpy

SETPOINT_FIELDS = ("thrust_world", "eta", "eta_dot", "eta_ddot", "measured_eta", "measured_eta_dot")


def test_finite_vector_keeps_a_plausible_field_and_refuses_each_kind_of_bad_one():
    from fpr_control.interface.ros_interface import INPUT_LIMIT, finite_vector

    assert np.array_equal(finite_vector([1.0, -INPUT_LIMIT, INPUT_LIMIT], 3, "eta"), [1.0, -INPUT_LIMIT, INPUT_LIMIT])
    for values, words in (([1.0, 2.0], "eta has 2 values, expected 3"), ([0.0, np.nan, 0.0], "NaN or infinite"),
                          ([np.inf, 0.0, 0.0], "NaN or infinite"), ([0.0, 0.0, -2 * INPUT_LIMIT], "beyond")):
        with pytest.raises(ValueError, match=words):
            finite_vector(values, 3, "eta")


def test_finite_rows_names_the_first_refused_field_and_passes_a_plausible_block():
    from fpr_control.interface.ros_interface import INPUT_LIMIT, finite_rows

    block = np.arange(18.0).reshape(6, 3)
    finite_rows(block, SETPOINT_FIELDS)  # nothing raised
    for rows, value in (((4,), np.nan), ((0, 3), 2 * INPUT_LIMIT), ((2, 5), -np.inf)):
        bad = block.copy()
        bad[list(rows), 1] = value
        with pytest.raises(ValueError, match=f"^{SETPOINT_FIELDS[rows[0]]} holds"):  # the first of them is named
            finite_rows(bad, SETPOINT_FIELDS)

"""StepBlock collects consecutive steps' rows and hands them out flat; unpack_blocks reads them back by step."""
from types import SimpleNamespace

import numpy as np
import pytest

from fpr_control.interface.step_log import PLANT_LOG_COLUMNS, PLANT_LOG_OPTIONAL, StepBlock, unpack_blocks

WIDTHS = {"a": 2, "b": 3}


def rows(step):
    return np.array([step, -step], dtype=float), np.arange(3, dtype=float) + 10 * step


def test_a_block_fills_with_consecutive_steps_and_hands_out_row_major_columns():
    block = StepBlock(3, WIDTHS)
    for step in (7, 8):
        assert block.continues(step)
        block.add(step, *rows(step))
    assert not block.full and not block.continues(10) and block.continues(9)
    block.add(9, *rows(9))
    assert block.full
    with pytest.raises(ValueError, match="does not continue"):
        block.add(10, *rows(10))  # full: the caller sends it first
    first, count, columns = block.take()
    assert (first, count) == (7, 3)
    assert list(columns["a"]) == [7, -7, 8, -8, 9, -9]
    assert list(columns["b"]) == [70, 71, 72, 80, 81, 82, 90, 91, 92]
    assert block.count == 0 and block.continues(123)  # empty: any step starts the next block
    block.add(123, *rows(123))
    assert block.take()[:2] == (123, 1)
    with pytest.raises(ValueError, match="does not continue"):
        block.add(5, *rows(5)) or block.add(7, *rows(7))  # a gap
    with pytest.raises(ValueError):
        StepBlock(0, WIDTHS)


def test_the_rows_taken_are_copies_the_next_steps_do_not_overwrite():
    block = StepBlock(2, WIDTHS)
    block.add(0, *rows(0))
    block.add(1, *rows(1))
    _, _, columns = block.take()
    block.add(2, *rows(2))
    assert list(columns["a"]) == [0, 0, 1, -1]


def test_unpacked_blocks_give_each_step_once_the_first_received_winning():
    def message(first, count, shift=0.0):
        block = StepBlock(count, WIDTHS)
        for step in range(first, first + count):
            a, b = rows(step)
            block.add(step, a + shift, b)
        first, count, columns = block.take()
        return SimpleNamespace(first_step=first, count=count, **columns)

    steps, columns = unpack_blocks([message(4, 3), message(0, 4), message(3, 2, shift=100.0)], WIDTHS)
    assert steps.tolist() == [0, 1, 2, 3, 4, 5, 6]
    assert columns["a"][:, 0].tolist() == [0, 1, 2, 3, 4, 5, 6]  # step 3's first row, not the shifted copy
    assert columns["b"].shape == (7, 3) and columns["b"][5].tolist() == [50, 51, 52]
    empty_steps, empty = unpack_blocks([], PLANT_LOG_COLUMNS)
    assert empty_steps.size == 0 and empty["torque"].shape == (0, 9)
    short = message(0, 2)
    short.b = short.b[:-1]
    with pytest.raises(ValueError, match="'b' holds 5 values"):
        unpack_blocks([short], WIDTHS)


def test_an_optional_column_left_empty_reads_as_zeros_and_a_required_one_is_refused():
    """The plant log's contact wrench is empty when the plant cannot touch anything: its rows are zeros then."""
    message = SimpleNamespace(first_step=7, count=2, a=[1.0, -1.0, 2.0, -2.0], b=[])
    steps, columns = unpack_blocks([message], WIDTHS, optional=("b",))
    assert steps.tolist() == [7, 8] and columns["b"].tolist() == [[0.0] * 3] * 2
    assert columns["a"].tolist() == [[1.0, -1.0], [2.0, -2.0]]
    with pytest.raises(ValueError, match="'b' holds 0 values"):
        unpack_blocks([message], WIDTHS)
    assert PLANT_LOG_OPTIONAL == ("contact_wrench",) and PLANT_LOG_COLUMNS["contact_wrench"] == 6

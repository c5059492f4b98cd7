"""Blocks of per-step rows (the plant log, the reference log): filled a step at a time, sent as one message, read back
by step.

A recorder that evaluates a run needs every step, but a message per step and topic costs the
1 kHz loop (each is one more delivery and wake-up in the recorder). So the nodes collect the rows
of consecutive steps in a StepBlock and send them as one message (fpr_msgs/PlantLog,
fpr_msgs/ReferenceLog: `first_step`, `count` and one flat row-major array per column);
`unpack_blocks` turns received messages back into per-step rows.
"""
from __future__ import annotations

import array
from typing import Iterable, Mapping

import numpy as np


class StepBlock:
    """Rows of consecutive steps, a fixed number of columns of fixed widths, up to `steps` rows."""

    def __init__(self, steps: int, widths: Mapping[str, int]) -> None:
        if steps < 1:
            raise ValueError(f"a block holds at least 1 step, got {steps}")
        self.capacity = int(steps)
        self.names = tuple(widths)
        self._columns = tuple(np.empty((self.capacity, int(width))) for width in widths.values())
        self.first_step = 0
        self.count = 0

    def continues(self, step: int) -> bool:
        """Whether `step` may be the next row (the block is empty, or it is the step after the last row)."""
        return self.count == 0 or step == self.first_step + self.count

    @property
    def full(self) -> bool:
        return self.count == self.capacity

    def add(self, step: int, *rows) -> None:
        """One step's rows, in column order; ValueError if the step does not continue the block or it is full
        (the caller sends the block first)."""
        if self.full or not self.continues(step):
            raise ValueError(f"step {step} does not continue a block of {self.count} rows from step "
                             f"{self.first_step} (capacity {self.capacity})")
        if self.count == 0:
            self.first_step = int(step)
        for column, row in zip(self._columns, rows, strict=True):
            column[self.count] = row
        self.count += 1

    def take(self) -> tuple[int, int, dict[str, array.array]]:
        """(first step, rows, column name -> flat row-major array.array('d')) of the rows held; empties the block."""
        count = self.count
        flat = {name: array.array("d", column[:count].tobytes()) for name, column in zip(self.names, self._columns)}
        self.count = 0
        return self.first_step, count, flat


def unpack_blocks(messages: Iterable, widths: Mapping[str, int],
                  optional: Iterable[str] = ()) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Per-step rows of block messages (anything with first_step, count and the named flat columns): the steps in
    ascending order and, per column, a (steps, width) array. The first row received for a step wins (as for
    per-step topics); ValueError for a message whose arrays do not hold `count` rows. A column named in
    `optional` may be empty (or missing, as in a recording made before it existed) instead: its rows are zeros."""
    rows: dict[int, tuple[np.ndarray, ...]] = {}
    optional = frozenset(optional)
    for message in messages:
        count, first = int(message.count), int(message.first_step)
        columns = []
        for name, width in widths.items():
            values = np.asarray(getattr(message, name, ()) if name in optional else getattr(message, name),
                                dtype=float)
            if values.size == 0 and name in optional:
                values = np.zeros(count * width)
            if values.size != count * width:
                raise ValueError(f"a block from step {first} says {count} rows but its '{name}' holds "
                                 f"{values.size} values (expected {count * width})")
            columns.append(values.reshape(count, width))
        for row in range(count):
            rows.setdefault(first + row, tuple(column[row] for column in columns))
    steps = np.array(sorted(rows), dtype=np.int64)
    return steps, {name: (np.array([rows[int(s)][index] for s in steps]) if steps.size else np.empty((0, width)))
                   for index, (name, width) in enumerate(widths.items())}


# The columns of fpr_msgs/PlantLog and fpr_msgs/ReferenceLog, with their widths per row.
PLANT_LOG_COLUMNS = {"q": 18, "q_dot": 18, "thrust": 3, "torque": 9, "eta_desired": 9, "contact_wrench": 6}
# Empty in a message when the plant cannot touch anything (no tool, or an empty scene): its rows are zeros.
PLANT_LOG_OPTIONAL = ("contact_wrench",)
REFERENCE_LOG_COLUMNS = {"q_p": 9, "q_p_dot": 9, "q_p_ddot": 9}

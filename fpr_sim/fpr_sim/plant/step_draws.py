"""Seeded random draws of the true world, indexed by control step: one stream of a run's seed per purpose.

The measurement noise (`noise.MeasurementNoise`) draws from `numpy.random.default_rng(seed)`; the
sensing and the wind must not take numbers from that stream (every run of before would change), so
each draws from its own child of the seed, `SeedSequence(seed, spawn_key=(purpose,))`. Their draws
do not depend on the state, so they are made ahead, a block of steps at a time, and read by step
index: a compiled loop that stops early and goes on reads the same numbers as one that does not.
"""
from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["StepDraws", "purpose_generator", "SENSING_STREAM", "WIND_STREAM"]

SENSING_STREAM, WIND_STREAM = 1, 2   # spawn keys: never reorder, a run's numbers depend on them
BLOCK_STEPS = 1024


def purpose_generator(seed: int | None, purpose: int) -> np.random.Generator:
    """The Generator of one purpose of a run's seed (None: fresh entropy, not reproducible)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(purpose,)))


class StepDraws:
    """Rows of draws, one per control step from step 0, made `BLOCK_STEPS` at a time by `draw_block(count)`.

    draw_block(count) -> (count, width) array: the next rows of the stream (it may keep its own state,
    e.g. a filter's). Steps are read forward only: a block once passed is gone.
    """

    def __init__(self, draw_block: Callable[[int], np.ndarray]) -> None:
        self._draw_block = draw_block
        self._first = 0
        self._block = draw_block(BLOCK_STEPS)

    def rows(self, first_step: int, count: int) -> np.ndarray:
        """The rows of steps first_step .. first_step + n - 1, 1 <= n <= count (up to the end of a block)."""
        if first_step < self._first:
            raise ValueError(f"step {first_step} is behind the draws (from step {self._first}): steps go forward")
        while first_step >= self._first + len(self._block):
            self._first += len(self._block)
            self._block = self._draw_block(BLOCK_STEPS)
        start = first_step - self._first
        return self._block[start:start + max(int(count), 1)]

    def row(self, step: int) -> np.ndarray:
        """The row of one step."""
        return self.rows(step, 1)[0]

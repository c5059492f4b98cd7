"""Seeded measurement noise on the robot state (paper section V).

The paper adds "a white noise of amplitude 1e-2 (m or rad)" to the state measurements. It is
modelled here as bounded uniform white noise:

    q_measured[k]    = q[k]    + n_k,  n_k ~ U[-a, a),    a   = params.noise_amplitude
    qdot_measured[k] = qdot[k] + m_k,  m_k ~ U[-a_r, a_r), a_r = params.rate_noise_amplitude

every sample independent of every other (across the 18 coordinates, the 18 rates and time):
zero mean, standard deviation a / sqrt(3), never beyond the amplitude. The draws come from a
numpy `Generator` (PCG64) seeded at construction, so a run is reproducible from its seed.
"""
from __future__ import annotations

import math

import numpy as np

from fpr_control.common.parameters import RobotParameters

__all__ = ["MeasurementNoise"]

BLOCK_STEPS = 1024


def _amplitudes(value, name: str, size: int) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    array = np.full(size, float(array)) if array.ndim == 0 else array.copy()
    if array.shape != (size,):
        raise ValueError(f"{name} must be a number or {size} numbers, got shape {array.shape}")
    if not np.all(np.isfinite(array)) or np.any(array < 0.0):
        raise ValueError(f"{name} must be finite and >= 0, got {array.tolist()}")
    return array


class MeasurementNoise:
    """Uniform white measurement noise on (q, qdot); see the module docstring.

    params: the amplitudes' source (params.noise_amplitude, params.rate_noise_amplitude;
    default RobotParameters()); seed: an int, None (fresh entropy, not reproducible) or a
    numpy Generator (which is read ahead, a block of draws at a time); amplitude, rate_amplitude: override the
    parameters' half-widths with a
    number or with one number per coordinate (6 + 4N for N = params.drone_count drones: 18 for three).
    """

    def __init__(self, params: RobotParameters | None = None, seed: int | np.random.Generator | None = None, *,
                 amplitude=None, rate_amplitude=None) -> None:
        if params is not None and not isinstance(params, RobotParameters):
            raise TypeError(f"params must be a RobotParameters, got {type(params).__name__}")
        params = params if params is not None else RobotParameters()
        self.size = size = 6 + 4 * params.drone_count   # coordinates (and as many rates) per draw
        self.amplitude = _amplitudes(params.noise_amplitude if amplitude is None else amplitude, "amplitude", size)
        self.rate_amplitude = _amplitudes(params.rate_noise_amplitude if rate_amplitude is None else rate_amplitude,
                                          "rate_amplitude", size)
        bounds = np.concatenate([self.amplitude, self.rate_amplitude])
        self._width = 2.0 * bounds
        self._low = -bounds
        self.reset(seed)

    def reset(self, seed: int | np.random.Generator | None = None) -> None:
        """Restart the noise sequence from `seed` (same seed, same sequence)."""
        self.seed = seed if not isinstance(seed, np.random.Generator) else None
        self._rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        self._block = np.empty((0, 2 * self.size))
        self._next = 0

    def sample(self) -> tuple[np.ndarray, np.ndarray]:
        """One draw of the noise: (n_q, n_qdot), each of shape (6 + 4N,).

        Draws come from the generator in blocks of `BLOCK_STEPS` samples, one numpy call per
        block instead of per step; a PCG64 stream gives the same numbers either way.
        """
        if self._next == len(self._block):
            self._refill()
        draw = self._block[self._next]
        self._next += 1
        return draw[:self.size], draw[self.size:]

    def _refill(self) -> None:
        self._block = self._rng.random((BLOCK_STEPS, 2 * self.size)) * self._width + self._low   # U[-a, a) per entry
        self._next = 0

    def next_rows(self, count: int) -> np.ndarray:
        """The next draws, at most `count` and at least one, consumed: rows (n, 2 (6 + 4N)) of n_q then n_qdot.

        The same sequence as `sample`, a block at a time, for a compiled loop."""
        if self._next == len(self._block):
            self._refill()
        rows = self._block[self._next:self._next + max(int(count), 1)]
        self._next += len(rows)
        return rows

    def unread(self, count: int) -> None:
        """Give back the last `count` draws of `next_rows`, which the caller did not use."""
        if not 0 <= count <= self._next:
            raise ValueError(f"cannot give back {count} draws, {self._next} were read from this block")
        self._next -= count

    def apply(self, q, qdot) -> tuple[np.ndarray, np.ndarray]:
        """Noisy copies (q + n_q, qdot + n_qdot) of the true coordinates and rates; the inputs are not modified."""
        q = np.asarray(q, dtype=float)
        qdot = np.asarray(qdot, dtype=float)
        if q.shape != (self.size,) or qdot.shape != (self.size,):
            raise ValueError(f"q and qdot must have shape ({self.size},), got {q.shape} and {qdot.shape}")
        noise_q, noise_qdot = self.sample()
        return q + noise_q, qdot + noise_qdot

    @property
    def standard_deviation(self) -> tuple[np.ndarray, np.ndarray]:
        """a / sqrt(3) per coordinate and per rate."""
        return self.amplitude / math.sqrt(3.0), self.rate_amplitude / math.sqrt(3.0)

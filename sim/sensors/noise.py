"""Random errors of an inertial sensor: white noise and a random-walk bias.

Conventions (SI, per axis):

* White noise of density N (units/sqrt(Hz)) sampled at ``rate_hz`` has per-sample
  standard deviation ``sigma = N * sqrt(rate_hz)``. Its Allan deviation is
  ``N / sqrt(tau)`` (IEEE Std 952: N is the angle / velocity random walk coefficient),
  its two-sided PSD is ``N^2`` and its one-sided PSD ``2 N^2``.
* A bias random walk of coefficient K (units/sqrt(s)) steps by ``K * sqrt(dt) * w``
  each sample, w ~ N(0, 1), so ``Var[b(t)] = K^2 t`` and the Allan deviation of the
  bias is ``K * sqrt(tau / 3)`` (slope +1/2).

Every draw comes from a `numpy.random.Generator` handed in by the caller. The model
spawns two child generators from it, one for the white noise and one for the walk, so
the two streams do not depend on how a run is split into calls: n draws of shape (1, 3)
equal one draw of shape (n, 3) from the same stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class NoiseState:
    """A `NoiseModel`'s state: each random stream's `bit_generator.state` (None without
    one) and the random-walk bias (3,) in the output's units."""

    noise: dict | None
    walk: dict | None
    bias: np.ndarray


def white_noise_sigma(noise_density: float | np.ndarray, rate_hz: float) -> np.ndarray:
    """Per-sample standard deviation of white noise of density N at rate_hz: N*sqrt(fs)."""
    return np.asarray(noise_density, dtype=float) * math.sqrt(rate_hz)


class NoiseModel:
    """Three-axis white noise plus random-walk bias, streaming.

    Args:
        noise_density: (3,) white-noise density, units/sqrt(Hz).
        random_walk: (3,) bias random-walk coefficient, units/sqrt(s).
        rate_hz: output rate in Hz (sample interval 1/rate_hz).
        rng: source of every draw; required when either parameter is nonzero.
        owner: name used in error messages.

    Raises:
        ValueError: a nonzero parameter and no rng (the model never seeds itself, so
            that every run is reproducible from a seed the caller chose).
    """

    def __init__(
        self,
        noise_density: np.ndarray,
        random_walk: np.ndarray,
        rate_hz: float,
        rng: np.random.Generator | None,
        owner: str = "sensor",
    ) -> None:
        self.sigma = white_noise_sigma(noise_density, rate_hz)
        self.walk_step = np.asarray(random_walk, dtype=float) * math.sqrt(1.0 / rate_hz)
        self.has_noise = bool(np.any(self.sigma > 0.0))
        self.has_walk = bool(np.any(self.walk_step > 0.0))
        if (self.has_noise or self.has_walk) and rng is None:
            raise ValueError(
                f"{owner}: noise_density or random_walk is nonzero but no rng was given; "
                "pass rng=numpy.random.default_rng(seed)"
            )
        if rng is not None and not isinstance(rng, np.random.Generator):
            raise TypeError(f"{owner}: rng must be a numpy.random.Generator, got {type(rng)}")
        self._noise_rng: np.random.Generator | None = None
        self._walk_rng: np.random.Generator | None = None
        if rng is not None:
            self._noise_rng, self._walk_rng = _children(rng)
        self._start = self._snapshot()
        self.bias = np.zeros(3)  # current random-walk bias, units of the output

    def _snapshot(self) -> tuple[dict | None, dict | None]:
        return tuple(  # type: ignore[return-value]
            None if g is None else g.bit_generator.state
            for g in (self._noise_rng, self._walk_rng)
        )

    def state(self) -> NoiseState:
        """The model's state now (both streams' positions, the walk's bias), for `restore`:
        a few us, where a deepcopy of the two Generators costs some 50 times more."""
        noise, walk = self._snapshot()
        return NoiseState(noise, walk, self.bias.copy())

    def restore(self, state: NoiseState) -> None:
        """Put the model back to `state` (from `state()`): the next draws are the ones
        that followed it."""
        for g, s in zip((self._noise_rng, self._walk_rng), (state.noise, state.walk),
                        strict=True):
            if g is not None and s is not None:
                g.bit_generator.state = s
        self.bias = state.bias.copy()

    def reset(self) -> None:
        """Rewind both random streams and zero the walk: the next run repeats the first."""
        for g, state in zip((self._noise_rng, self._walk_rng), self._start, strict=True):
            if g is not None and state is not None:
                g.bit_generator.state = state
        self.bias = np.zeros(3)

    def walk(self, n: int) -> np.ndarray:
        """Random-walk bias for the next n samples, shape (n, 3) (zeros if K = 0)."""
        if not self.has_walk:
            return np.zeros((n, 3))
        steps = self._walk_rng.standard_normal((n, 3)) * self.walk_step  # type: ignore[union-attr]
        # cumsum over [b_prev, steps...] adds in the same order as one-at-a-time stepping,
        # so a run split into calls reproduces the single call bit for bit.
        path = np.cumsum(np.vstack([self.bias[None, :], steps]), axis=0)[1:]
        self.bias = path[-1].copy() if n else self.bias
        return path

    def white(self, n: int) -> np.ndarray:
        """White noise for the next n samples, shape (n, 3) (zeros if N = 0)."""
        if not self.has_noise:
            return np.zeros((n, 3))
        return self._noise_rng.standard_normal((n, 3)) * self.sigma  # type: ignore[union-attr]


def _children(rng: np.random.Generator) -> tuple[np.random.Generator, np.random.Generator]:
    """Two independent generators derived deterministically from rng."""
    try:
        a, b = rng.spawn(2)
    except (AttributeError, TypeError, ValueError):
        # A generator without a SeedSequence cannot spawn: seed children from its stream.
        seeds = rng.integers(0, 2**63 - 1, size=2)
        a, b = (np.random.default_rng(int(s)) for s in seeds)
    return a, b


def allan_deviation(
    samples: np.ndarray, rate_hz: float, m: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Overlapping Allan deviation of a rate-like record (IEEE Std 952 / 1554 form).

    Args:
        samples: shape (n,) or (n, k); each column is a record sampled at rate_hz.
        rate_hz: sampling rate in Hz.
        m: cluster sizes in samples (1 <= m <= (n - 1) // 2); default: about 10 per
            decade from 1 to (n - 1) // 2.

    Returns:
        (tau_s, adev): averaging times in s, shape (len(m),), and the Allan deviation in
        the units of the samples, shape (len(m),) or (len(m), k).
    """
    y = np.asarray(samples, dtype=float)
    squeeze = y.ndim == 1
    if squeeze:
        y = y[:, None]
    n = y.shape[0]
    m_max = (n - 1) // 2
    if m_max < 1:
        raise ValueError(f"allan_deviation: need at least 3 samples, got {n}")
    if m is None:
        m = np.unique(np.logspace(0, np.log10(m_max), num=max(2, int(10 * np.log10(m_max)) + 1))
                      .astype(int))
    m = np.asarray(m, dtype=int)
    if np.any(m < 1) or np.any(m > m_max):
        raise ValueError(f"allan_deviation: cluster sizes must lie in 1..{m_max}")
    dt = 1.0 / rate_hz
    theta = np.vstack([np.zeros((1, y.shape[1])), np.cumsum(y, axis=0) * dt])  # integral
    adev = np.empty((m.size, y.shape[1]))
    for i, mi in enumerate(m):
        tau = mi * dt
        d = theta[2 * mi:] - 2.0 * theta[mi:-mi] + theta[: -2 * mi]
        adev[i] = np.sqrt(np.mean(d**2, axis=0) / (2.0 * tau**2))
    taus = m * dt
    return taus, (adev[:, 0] if squeeze else adev)

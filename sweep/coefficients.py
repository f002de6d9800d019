"""The augmented matrices of a batch of runs on the fast path's nodes (`sweep.fast`).

Two sources, one interface (`CoefficientTables.on` -> `NodeMatrices`, balanced):

- `AffineCoefficients`: X(t) = B0(t) + sum_f theta_f B_f(t) for every run, from
  `build_model` at the sweep's base scenario and one probe per varied field: one small
  matrix product per node for all runs instead of a model build and a coefficient
  evaluation per run (build_model of the elastic vehicle alone costs about 1 ms);
- `PerRunCoefficients`: each run's own model (any field varied).

Either can hand out a block `rows` x `rows` (the rigid states after burnout), after
checking that those rows read no other state (`NotReducibleError` otherwise).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from sim.integrate import balance_ratio
from sim.model import AttitudeModel

Array = NDArray[np.float64]


class NodeMatrices(Protocol):
    """Every run's augmented matrices on a fixed set of nodes, in a balanced basis."""

    @property
    def ratio(self) -> Array:
        """X_balanced = X * ratio, ratio[i, j] = s_j / s_i."""
        ...

    def get(self, lo: int, hi: int, out: Array) -> None:
        """Nodes lo .. hi-1 of every run, balanced, into `out` (R, hi - lo, m, m)."""
        ...


class CoefficientTables(Protocol):
    """The augmented matrices [[A, b], [0, 0]] of every run of a batch."""

    def on(self, t_s: Array, rows: NDArray[np.int64] | None = None) -> NodeMatrices:
        """On the times `t_s`: all of X, or the block `rows` x `rows` (after checking that
        those rows read no other state: NotReducibleError)."""
        ...


class NotReducibleError(Exception):
    """The rigid rows read a modal state on a coarse node: integrate the full state."""


def _block(X: Array, rows: NDArray[np.int64] | None) -> Array:
    if rows is None:
        return X
    others = np.setdiff1d(np.arange(X.shape[-1]), rows)
    if np.any(X[..., rows[:, None], others[None, :]]):
        raise NotReducibleError
    return X[..., rows[:, None], rows[None, :]]


@dataclass(frozen=True)
class _AffineNodes:
    tables: Array  # (1 + F, n, m, m), balanced
    weights: Array  # (R, 1 + F)
    ratio: Array

    def get(self, lo: int, hi: int, out: Array) -> None:
        B = self.tables[:, lo:hi]
        # einsum rather than a matmul: a BLAS call here spawns threads that compete
        # with the sweep's workers (3-10 times slower on the shared 2-core host).
        np.einsum("rf,fk->rk", self.weights, B.reshape(B.shape[0], -1),
                  out=out.reshape(out.shape[0], -1), optimize=False)


@dataclass(frozen=True)
class AffineCoefficients:
    """X(t) = B0(t) + sum_f theta_f B_f(t) for every run: `models[0]` at the base values,
    `models[1 + f]` at field f moved by `steps[f]`; `theta` (R, F) the runs' offsets."""

    models: tuple[AttitudeModel, ...]
    steps: Array
    theta: Array
    # The last tables computed, (times, tables): a request for a prefix of those times
    # (the fine steps are a prefix of the plan's nodes) is a slice, not a re-evaluation.
    _cache: list[tuple[Array, Array]] = dataclasses.field(
        default_factory=list, repr=False, compare=False)

    def tables(self, t_s: Array) -> Array:
        """B0, B_1 .. B_F at `t_s`: (1 + F, n, d+1, d+1)."""
        for t_all, B_all in self._cache:
            if t_s.size <= t_all.size and np.array_equal(t_all[: t_s.size], t_s):
                return B_all[:, : t_s.size]
        X = np.stack([m.augmented_matrices(t_s) for m in self.models])
        X[1:] = (X[1:] - X[0]) / self.steps[:, None, None, None]
        self.remember(t_s, X)
        return X

    def remember(self, t_s: Array, tables: Array) -> None:
        """Keep `tables` (what `tables(t_s)` gives) for later requests of `t_s` or a
        prefix of it: the fine, check, first, coarse and flow nodes of one sweep."""
        self._cache[:] = [*self._cache[-5:], (t_s, tables)]

    def restricted(self, fields_kept: NDArray[np.int64]) -> AffineCoefficients:
        """The same model with only the fields `fields_kept` (the others' tables are zero)."""
        out = AffineCoefficients(
            (self.models[0], *(self.models[1 + f] for f in fields_kept)),
            self.steps[fields_kept], self.theta[:, fields_kept])
        out._cache[:] = [(t, B[np.concatenate([[0], 1 + fields_kept])]) for t, B in self._cache]
        return out

    def on(self, t_s: Array, rows: NDArray[np.int64] | None = None) -> _AffineNodes:
        B = _block(self.tables(t_s), rows)
        # Balancing from a bound on every run's entries: |B0| + sum_f max|theta_f| |B_f|.
        reach = np.concatenate([[1.0], np.max(np.abs(self.theta), axis=0, initial=0.0)])
        ratio = balance_ratio(np.max(np.tensordot(reach, np.abs(B), axes=1), axis=0))
        w = np.concatenate([np.ones((self.theta.shape[0], 1)), self.theta], axis=1)
        return _AffineNodes(B * ratio, w, ratio)

    def runs(self, t_s: Array) -> Array:
        """Every run's X at `t_s`, unbalanced: (R, n, d+1, d+1)."""
        nodes = self.on(t_s)
        out = np.empty((self.theta.shape[0], t_s.size, *nodes.ratio.shape))
        nodes.get(0, t_s.size, out)
        return out / nodes.ratio


@dataclass(frozen=True)
class _PerRunNodes:
    X: Array  # (R, n, m, m), balanced
    ratio: Array

    def get(self, lo: int, hi: int, out: Array) -> None:
        out[...] = self.X[:, lo:hi]


@dataclass(frozen=True)
class PerRunCoefficients:
    """Each run's own model (any field varied)."""

    models: tuple[AttitudeModel, ...]

    def on(self, t_s: Array, rows: NDArray[np.int64] | None = None) -> _PerRunNodes:
        X = np.stack([_block(m.augmented_matrices(t_s), rows) for m in self.models])
        ratio = balance_ratio(np.max(np.abs(X), axis=(0, 1)))
        return _PerRunNodes(X * ratio, ratio)


"""The fast path's time grid (`sweep.fast`): where the fine steps end, and how long each
coarse step after that may be.

Fine steps (the full state, at most FINE_MAX_STEP_S) until the modes no longer act on the
rigid motion; then coarse steps on the rigid states alone. Their shortest length, the
`coarse` step, is COARSE_STEP_RAD over the fastest rigid rate of the whole flight, the
step the Hermite output between nodes was measured with (docs/sweep.md). Where no metric
reads a sample between nodes, a step doubles while every output interval it spans allows
it (LONG_STEP_RAD over that interval's own rate): as the air thins the rigid rates fall to
the gyroscopic Ixx p / I (0.16 rad/s here), so the late flight needs few steps. In the
last window the metrics read (the exo cone and its growth fit, in vacuum) the steps stay
long and the samples between their nodes come from the exact flow of the step's own
generator (`sweep.sparse`): for the torque-free rigid body the closed form.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import NDArray

from sim.coning import GROWTH_WINDOW_S, PAPER_EXTRAPOLATION_T_S
from sim.integrate import balance_ratio
from sim.model import Layout
from sweep.metrics import FREQUENCY_TIME_S

Array = NDArray[np.float64]

FINE_MAX_STEP_S = 5e-3  # largest step while the modes act on the rigid motion (measured)
COARSE_STEP_RAD = 0.5  # coarse step times the fastest rigid rate, rad (measured: docs/sweep.md)
COARSE_MAX_STEP_S = 0.05
LONG_STEP_RAD = 0.25  # long steps: this over the interval's own rate (measured: docs/sweep.md)
LONG_MAX_STEP_S = 1.0  # the longest coarse step where no metric reads between nodes (s)
_RIGID = ("pitch", "yaw", "pitch_rate", "yaw_rate")


def _rigid_set(layout: Layout) -> NDArray[np.int64]:
    """The rigid states and the augmented constant, in state order."""
    return np.array(sorted({getattr(layout, n) for n in _RIGID} | {layout.dim}))


@dataclass(frozen=True)
class FastPlan:
    """Time grid of a fast batch: fine steps up to output sample `split`, coarse after.

    `n_samples` output intervals of `dt_s` (s); `fine_sub` Magnus steps per interval
    before the split; after it, coarse steps on the rigid states alone, from output
    sample `bounds[i]` to `bounds[i + 1]` (bounds[0] = split, bounds[-1] = n_samples).
    `coarse` is the shortest coarse step (output intervals): every step is that long
    where the metrics read samples between nodes (Hermite output), and a power of two
    times it where the coefficients allow (`make_fast_plan`); from `flow_from` on, the
    samples between nodes come from each step's exact flow. `split == n_samples`: the
    full state throughout.
    """

    n_samples: int
    dt_s: float
    fine_sub: int
    split: int
    coarse: int
    bounds: tuple[int, ...] = ()
    flow_from: int = -1  # first sample of the flow window (a node), -1: none

    def safe_tail(self) -> NDArray[np.int64]:
        """The nodes of the flow window stepped as the other read windows (`coarse`
        intervals), for when the flow's check refuses it: flow_from .. n_samples."""
        return np.append(np.arange(self.flow_from, self.n_samples, self.coarse),
                         self.n_samples)

    def fine_steps(self) -> tuple[Array, Array]:
        """Start times and lengths (s) of the fine steps."""
        h = self.dt_s / self.fine_sub
        k = np.arange(self.split * self.fine_sub)
        return cast(Array, k * h), np.full(k.size, h)

    def coarse_bounds(self) -> NDArray[np.int64]:
        """Output sample indices of the coarse nodes (split .. n_samples)."""
        if self.bounds:
            return np.asarray(self.bounds, dtype=np.int64)
        k = np.arange(self.split, self.n_samples, self.coarse)
        return np.append(k, self.n_samples)

    def coarse_steps(self) -> tuple[Array, Array]:
        """Start times and lengths (s) of the coarse steps."""
        b = self.coarse_bounds()
        return (b[:-1] * self.dt_s).astype(np.float64), np.diff(b) * self.dt_s


def _balanced_norms(X: Array, sweeps: int = 3) -> Array:
    """The 1-norm of each matrix of X (..., m, m) after its own diagonal (Osborne)
    balancing: about its spectral radius, the rate a step must resolve."""
    A = np.abs(X)
    m = A.shape[-1]
    d = np.ones(A.shape[:-1])
    off = 1.0 - np.eye(m)
    for _ in range(sweeps):
        for i in range(m):
            row = np.sum(A[..., i, :] * off[i] * d, axis=-1) / d[..., i]
            col = np.sum(A[..., :, i] * off[i] / d, axis=-1) * d[..., i]
            f = np.where((row > 0) & (col > 0),
                         np.sqrt(np.where(col > 0, row, 1.0) / np.where(col > 0, col, 1.0)),
                         1.0)
            d[..., i] *= f
    B = A * d[..., None, :] / d[..., :, None]
    return cast(Array, np.max(np.sum(B, axis=-2), axis=-1))


def _relative_change(blk: Array, dt: float) -> Array:
    """The fastest relative change of an entry over each output interval, (F, intervals):
    |dX_ij / dt| / |X_ij| from the interval's two nodes and the next interval's first
    (the last interval: its own two)."""
    nxt = np.concatenate([blk[:, 2::2], blk[:, -1:]], axis=1)  # the next interval's node 1
    pairs = ((blk[:, 0::2], blk[:, 1::2]), (blk[:, 1::2], nxt))
    out = np.zeros((*blk.shape[:1], blk.shape[1] // 2))
    for a, b in pairs:
        size = np.maximum(np.abs(a), np.abs(b))
        r = np.divide(np.abs(b - a), size, out=np.zeros_like(size), where=size > 0)
        out = np.maximum(out, np.max(r, axis=(-2, -1)) / (dt / 2))
    return out


def _long_bounds(split: int, n: int, coarse: int, longest: int, allowed: Array,
                 dense: NDArray[np.bool_], node_at: int = -1) -> tuple[int, ...]:
    """Coarse node indices from `split` to `n`: steps of `coarse` intervals, doubled
    (up to `longest` intervals) while every interval a step spans allows that length
    (`allowed[j]`, in intervals, (n,)) and it touches no `dense` interval; a node at
    `node_at` (if > split)."""
    b = [split]
    k = split
    while k < n:
        L = coarse
        end = node_at if k < node_at else n
        while True:
            L2 = 2 * L
            if (k + L2 > end or longest < L2
                    or np.any(dense[k : k + L2]) or np.min(allowed[k : k + L2]) < L2):
                break
            L = L2
        k = min(k + L, end)
        b.append(k)
    return tuple(b)




def make_fast_plan(layout: Layout, duration_s: float, rate_hz: float,
                   tables: Iterable[Array],
                   dense_s: Sequence[tuple[float, float]] | None = None,
                   flow_from_s: float | None = None) -> FastPlan:
    """The plan for runs whose matrices are combinations of `tables`.

    Each table is (2 n, d+1, d+1) on the Gauss nodes of the output intervals (`n` of them,
    one step each): a run's X, or a term of the affine model; or only its rigid rows
    (`_rigid_set`), (2 n, 5, d+1), all the plan reads. The split is the first
    output sample after which no table lets the rigid rows read a modal state; the coarse
    step is COARSE_STEP_RAD over the fastest rate after it: the balanced norm of the rigid
    block (its natural frequency) or the fastest relative change of a coefficient.

    `dense_s`: the time intervals (s) where the metrics read samples between nodes.
    There the coarse step stays that; elsewhere it doubles while every interval of the
    step allows it: COARSE_STEP_RAD over the interval's own rate (the balanced norm of
    its rigid block at both nodes, or the fastest relative change of an entry), at most
    LONG_MAX_STEP_S. As the air thins the rigid rates fall to the gyroscopic Ixx p / I
    (0.16 rad/s here), so the late flight needs few steps. None: one step length after
    the split (every interval dense). `flow_from_s`: from there to the end, long steps
    too, with the samples between nodes from each step's exact flow (`sweep.sparse`;
    the window of the exo cone, in vacuum); the plan keeps that window at `coarse` steps
    as `safe_bounds`, for when the flow's check refuses it.
    """
    dt = 1.0 / rate_hz
    n = round(duration_s * rate_hz)
    sub = max(1, math.ceil(dt / FINE_MAX_STEP_S - 1e-9))
    rigid = _rigid_set(layout)
    pattern: NDArray[np.bool_] | None = None
    blocks = []
    for X in tables:
        rows = X[:, rigid, :] if X.shape[-2] == X.shape[-1] else X  # the rigid rows
        nz = (rows != 0).reshape(n, 2, *rows.shape[-2:]).any(axis=1)
        pattern = nz if pattern is None else (pattern | nz)
        blocks.append(rows[:, :, rigid])
    assert pattern is not None, "no tables"
    others = np.setdiff1d(np.arange(layout.dim + 1), rigid)
    reads = np.any(pattern[:, :, others], axis=(1, 2))  # (n,)
    later = np.nonzero(reads)[0]
    split = int(later[-1]) + 1 if later.size else 0
    if split >= n:
        return FastPlan(n, dt, sub, n, 1)
    blk = np.stack(blocks)[:, 2 * split:]  # (F, nodes, 5, 5)
    M = np.max(np.abs(blk), axis=(0, 1))
    rate_norm = float(np.max(np.sum(M * balance_ratio(M), axis=0)))
    change = np.abs(np.diff(blk, axis=1)) / (dt / 2)  # nodes about dt/2 apart
    size = np.max(np.abs(blk), axis=1, keepdims=True)
    rate_change = float(np.max(np.divide(change, size, out=np.zeros_like(change),
                                         where=size > 0), initial=0.0))
    h = min(COARSE_MAX_STEP_S, COARSE_STEP_RAD / max(rate_norm, rate_change, 1e-9))
    coarse = max(1, int(h / dt + 1e-9))
    if dense_s is None:
        return FastPlan(n, dt, sub, split, coarse)
    # Each interval's own rate, from its two nodes (every table: the probes' extremes).
    norms = np.max(_balanced_norms(blk), axis=0).reshape(-1, 2).max(axis=1)  # (n - split,)
    rel = np.max(_relative_change(blk, dt), axis=0)
    rate = np.maximum(norms, rel)
    allowed = np.zeros(n)
    allowed[split:] = LONG_STEP_RAD / np.maximum(rate, 1e-9) / dt
    # A step's allowance is the smallest over its intervals (checked in _long_bounds).
    t_mid = (np.arange(n) + 0.5) * dt
    dense = np.zeros(n, dtype=bool)
    for a, b in dense_s:
        dense |= (t_mid >= a - dt) & (t_mid <= b + dt)
    longest = max(coarse, int(LONG_MAX_STEP_S / dt + 1e-9))
    if flow_from_s is None:
        return FastPlan(n, dt, sub, split, coarse,
                        _long_bounds(split, n, coarse, longest, allowed, dense))
    k_flow = min(n, max(split, math.floor(flow_from_s / dt)))
    dense[k_flow:] = False
    bounds = _long_bounds(split, n, coarse, longest, allowed, dense, node_at=k_flow)
    return FastPlan(n, dt, sub, split, coarse, bounds, k_flow)



WINDOW_MARGIN = 2.0  # the windows read around a sample: this many roll half-periods


def metric_windows_s(duration_s: float, roll_rate_rad_s: Array) -> list[tuple[float, float]]:
    """The time intervals (s) where the metrics read samples between nodes
    (`sweep.sparse`): the yaw-frequency window at 2 s, the roll period about 6 s (the
    paper's extrapolation) and the last GROWTH_WINDOW_S plus a roll period (the exo cone
    and its growth fit), each widened by WINDOW_MARGIN roll half-periods at the slowest
    roll rate of `roll_rate_rad_s` (any shape; runs drawn slower than it by more than
    that margin read a coarser Hermite output in those windows)."""
    pos = roll_rate_rad_s[roll_rate_rad_s > 0]
    half = math.pi / float(np.min(pos)) if pos.size else duration_s
    w = WINDOW_MARGIN * half
    return [(FREQUENCY_TIME_S - 0.5, FREQUENCY_TIME_S + 0.5),
            (PAPER_EXTRAPOLATION_T_S - w, PAPER_EXTRAPOLATION_T_S + w),
            (duration_s - GROWTH_WINDOW_S - 2 * half - w, duration_s)]



"""The fast path's output: states at the step nodes, and the metrics from the few samples
they read (`sweep.fast`).

Integrating a 60 s flight at 200 Hz gives 12 000 samples per run, but the metrics of
`sweep.metrics.run_metrics` read only a few of them exactly: the total angle at its peak,
at the 5 deg crossing and at the end; the yaw angle in the 1 s frequency window at 2 s;
the pitch and yaw rates within half a roll period of 6 s (the paper's extrapolation) and
over the last 5 s of the run (the exo cone and its growth fit). `NodeOutput` keeps the
states at the step nodes (every sample up to the fine/coarse split, then the coarse
nodes) and evaluates any sample on demand by the same cubic Hermite interpolation the
dense output used (the same numbers, bit for bit); `node_metrics` asks it for those
samples only:

- the peak and the 5 deg crossing: on the fine samples and the nodes, and inside a
  coarse step only when the interpolant's bound there, max(|y0|, |y1|) + (4/27) h
  (|y0'| + |y1'|) (the Hermite basis: h00 + h01 = 1, |h10|, |h11| <= 4/27), reaches the
  run's largest value so far or the spec. A run with such a step gets its whole row (the
  dense output), so its peak and crossing are exactly the dense ones;
- the exo cone: `sim.coning.exo_cone`'s definitions on blocks of samples around the
  windows it reads, vectorised over the runs (the roll-period mean by local cumulative
  trapezoid sums, the growth as the least-squares slope of ln(theta)). One difference
  from `exo_cone`: the growth fit's `theta > 0` condition is checked on the fit window,
  not from vacuum on (theta is zero only where the mean transverse rate vanishes exactly).
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.analysis import oscillation_frequency_hz
from sim.coning import GROWTH_WINDOW_S, PAPER_EXTRAPOLATION_T_S, VACUUM_FRACTION
from sweep.metrics import FREQUENCY_TIME_S, SPEC_LIMIT_DEG, ConeInputs, RunMetrics

Array = NDArray[np.float64]
_BOUND_SLACK = 1e-12  # relative: the bound test must not drop a step by a rounding
FLOW_RATE_SPREAD = 2.0  # bound on max|rate| / max(node rates) within a flow step


@dataclass(frozen=True)
class FlowStep:
    """A coarse step whose samples between nodes come from its exact flow: the balanced
    rigid state `z0` (m, R) at its first node, the one-interval map `E1` (m, m, R) =
    exp(Omega / L) of its Magnus exponent over L output intervals, and `scale` (4,) the
    balancing of pitch, yaw and their rates (state = z[rows] * scale)."""

    step: int
    z0: Array
    E1: Array
    rows: NDArray[np.int64]
    scale: Array

    def samples(self, count: int, runs: NDArray[np.int64] | slice) -> Array:
        """The states after 1 .. count intervals: (count, 4, R')."""
        z = self.z0[:, runs]
        E = self.E1[:, :, runs]
        out = np.empty((count, 4, z.shape[1]))
        for i in range(count):
            z = np.einsum("ijr,jr->ir", E, z)
            out[i] = z[self.rows] * self.scale[:, None]
        return out


_TIME_CHUNK = 1024  # samples per pass over a run's coefficient curves


@dataclass(frozen=True)
class ConeSeries:
    """The roll rate (rad/s), restoring (N m/rad) and damping (N m s/rad) of R runs on
    the output grid, without forming every run's curves at once: run r's curve of
    coefficient `name` is base[name] + weights[r] @ terms[name] ((n,), (F, n), (R, F):
    the affine model of `sweep.fast`), or rows[name][r] ((R, n), any model). The
    vehicle's polar and transverse inertia (kg m^2)."""

    ixx_kg_m2: float
    itrans_kg_m2: float
    weights: Array | None = None
    base: dict[str, Array] | None = None
    terms: dict[str, Array] | None = None
    rows: dict[str, Array] | None = None

    @staticmethod
    def of(cone: ConeInputs) -> ConeSeries:
        names = ("roll_rate_rad_s", "stiffness_n_m_rad", "damping_n_m_s_rad")
        return ConeSeries(cone.ixx_kg_m2, cone.itrans_kg_m2,
                          rows={k: np.asarray(getattr(cone, k), dtype=float) for k in names})

    @property
    def runs(self) -> int:
        return int(self.weights.shape[0] if self.weights is not None
                   else next(iter(self.rows.values())).shape[0])  # type: ignore[union-attr]

    def at(self, name: str, k: NDArray[np.int64]) -> Array:
        """Coefficient `name` of every run at the sample indices `k` ((M,) or (R, M))."""
        if self.rows is not None:
            arr = self.rows[name]
            return (arr[:, k] if k.ndim == 1 else np.take_along_axis(arr, k, axis=1))
        assert self.weights is not None and self.base is not None and self.terms is not None
        kk = k if k.ndim == 1 else k[0]
        if k.ndim == 2 and not np.all(k == kk[None, :]):
            return np.stack([self.at(name, k[r])[r] for r in range(k.shape[0])])
        return self.base[name][kk][None, :] + self.weights @ self.terms[name][:, kk]

    def size(self) -> int:
        if self.rows is not None:
            return int(next(iter(self.rows.values())).shape[1])
        assert self.base is not None
        return int(next(iter(self.base.values())).size)

    def chunks(self, name: str) -> Iterator[tuple[int, Array]]:
        """(first sample, values (R, L)) over the record in pieces of _TIME_CHUNK."""
        n = self.size()
        for a in range(0, n, _TIME_CHUNK):
            yield a, self.at(name, np.arange(a, min(n, a + _TIME_CHUNK)))


@dataclass(frozen=True)
class NodeOutput:
    """Pitch, yaw (rad) and their rates (rad/s, non-rolling frame) of R runs.

    `fine` (4, R, split + 1): every sample 0 .. split. `node_k` (N + 1,): the sample
    indices of the coarse nodes (node_k[0] = split, node_k[-1] = n), `node_x`
    (N + 1, 4, R) the states there; both empty when the fine steps reach the end.
    Output interval `dt_s` (s), `n` intervals.
    """

    dt_s: float
    n: int
    fine: Array
    node_k: NDArray[np.int64]
    node_x: Array
    flow: tuple[FlowStep, ...] = ()

    @property
    def split(self) -> int:
        return self.fine.shape[2] - 1

    @property
    def runs(self) -> int:
        return self.fine.shape[1]

    def at(self, k: NDArray[np.int64], rows: NDArray[np.int64] | slice = slice(None)) -> Array:
        """(4, R', len(k)): the states at the sample indices `k` of the runs `rows`, from
        the fine samples, the Hermite interpolant between coarse nodes (the angles:
        the cubic in the node angles and rates; the rates: its derivative) or, inside
        a flow step, its exact flow."""
        k = np.asarray(k, dtype=np.int64)
        fine = self.fine[:, rows]
        out = np.empty((4, fine.shape[1], k.size))
        early = k <= self.split
        out[:, :, early] = fine[:, :, k[early]]
        late = np.nonzero(~early)[0]
        if late.size == 0:
            return out
        kk = k[late]
        nk = self.node_k
        step = np.minimum(np.searchsorted(nk, kk, side="right") - 1, nk.size - 2)
        t0 = nk[step] * self.dt_s
        hs = (nk[step + 1] - nk[step]) * self.dt_s
        u = (kk * self.dt_s - t0) / hs
        at = self.node_x[:, :, rows]  # (N + 1, 4, R')
        h00, h01 = (1 + 2 * u) * (1 - u) ** 2, u * u * (3 - 2 * u)
        h10, h11 = u * (1 - u) ** 2 * hs, u * u * (u - 1) * hs
        w = [x[:, None] for x in (h00, h10, h01, h11)]
        g = [x[:, None] for x in ((6 * u * u - 6 * u) / hs, 3 * u * u - 4 * u + 1,
                                  3 * u * u - 2 * u)]
        for c in (0, 1):
            out[c][:, late] = (w[0] * at[step, c] + w[1] * at[step, c + 2]
                               + w[2] * at[step + 1, c] + w[3] * at[step + 1, c + 2]).T
            out[c + 2][:, late] = (g[0] * (at[step, c] - at[step + 1, c])
                                   + g[1] * at[step, c + 2] + g[2] * at[step + 1, c + 2]).T
        for fs in self.flow:
            off = kk - nk[fs.step]
            inside = np.nonzero((step == fs.step) & (off > 0) & (kk < nk[fs.step + 1]))[0]
            if inside.size:
                got = fs.samples(int(np.max(off[inside])), rows)  # (count, 4, R')
                out[:, :, late[inside]] = got[off[inside] - 1].transpose(1, 2, 0)
        return out

    def dense(self) -> Array:
        """Every sample: (4, R, n + 1)."""
        return self.at(np.arange(self.n + 1))


def _peak_and_crossing(out: NodeOutput, t: Array, spec_deg: float
                       ) -> tuple[Array, Array, Array, Array]:
    """Peak total angle (deg), its time, the last sample's angle and the first time above
    `spec_deg` (NaN if never) of every run: dense only for the runs whose coarse steps'
    bounds could hold a larger value or a crossing."""
    R = out.runs
    a_f = np.degrees(np.hypot(out.fine[0], out.fine[1]))  # (R, split + 1)
    if out.node_k.size:
        x = out.node_x  # (N + 1, 4, R)
        a_n = np.degrees(np.hypot(x[:, 0], x[:, 1])).T[:, 1:]  # (R, N): nodes after split
        r_n = np.degrees(np.hypot(x[:, 2], x[:, 3])).T  # (R, N + 1)
        a_all = np.degrees(np.hypot(x[:, 0], x[:, 1])).T
        h = np.diff(out.node_k) * out.dt_s
        bound = (np.maximum(a_all[:, :-1], a_all[:, 1:])
                 + (4.0 / 27.0) * h * (r_n[:, :-1] + r_n[:, 1:]))
        for fs in out.flow:  # the flow: |y| <= max(|y0|, |y1|) + h/2 max|y'|; the rate
            j = fs.step     # changes by under FLOW_RATE_SPREAD over such a step
            bound[:, j] = (np.maximum(a_all[:, j], a_all[:, j + 1]) + 0.5 * h[j]
                           * FLOW_RATE_SPREAD * np.maximum(r_n[:, j], r_n[:, j + 1]))
        best = np.maximum(np.max(a_f, axis=1), np.max(a_n, axis=1, initial=-np.inf))
        crossed = np.any(a_f > spec_deg, axis=1)
        slack = 1.0 - _BOUND_SLACK
        dense = (np.any(bound >= best[:, None] * slack, axis=1)
                 | (~crossed & np.any(bound >= spec_deg * slack, axis=1)))
        a_sparse = np.concatenate([a_f, a_n], axis=1)
        k_sparse = np.concatenate([np.arange(out.split + 1), out.node_k[1:]])
    else:
        dense = np.zeros(R, dtype=bool)
        a_sparse, k_sparse = a_f, np.arange(out.split + 1)
    peak, peak_t, exit_, exceed = (np.empty(R) for _ in range(4))
    rows = np.nonzero(dense)[0]
    d = out.at(np.arange(out.n + 1), rows) if rows.size else None
    for r in range(R):
        if dense[r]:
            assert d is not None
            j = int(np.searchsorted(rows, r))
            a, ks = np.degrees(np.hypot(d[0, j], d[1, j])), None
        else:
            a, ks = a_sparse[r], k_sparse
        i = int(np.argmax(a))
        peak[r] = a[i]
        peak_t[r] = t[i if ks is None else ks[i]]
        exit_[r] = a[-1]
        above = np.nonzero(a > spec_deg)[0]
        if above.size == 0:
            exceed[r] = math.nan
            continue
        i = int(above[0])
        if ks is not None:  # a crossing is always on the fine samples then (see above)
            assert ks[i] == i
        if i == 0:
            exceed[r] = float(t[0])
        else:
            frac = (spec_deg - a[i - 1]) / (a[i] - a[i - 1])
            exceed[r] = float(t[i - 1] + frac * (t[i] - t[i - 1]))
    return peak, peak_t, exit_, exceed


def _vacuum_time(t: Array, cone: ConeSeries) -> Array:
    """`sim.coning.vacuum_time_s` of every run (NaN where not reached), a piece of the
    record at a time."""
    R, n = cone.runs, t.size
    last_above = np.full(R, -1)
    below_end = np.ones(R, dtype=bool)
    for name in ("stiffness_n_m_rad", "damping_n_m_s_rad"):
        ref = np.abs(cone.at(name, np.zeros(1, dtype=np.int64)))  # (R, 1)
        for a, vals in cone.chunks(name):
            below = (ref == 0) | (np.abs(vals) <= VACUUM_FRACTION * ref)
            above = ~below
            idx = vals.shape[1] - 1 - np.argmax(above[:, ::-1], axis=1)
            last_above = np.where(np.any(above, axis=1), np.maximum(last_above, a + idx),
                                  last_above)
            if a + vals.shape[1] == n:
                below_end &= below[:, -1]
    tv = np.where(last_above >= 0, t[np.minimum(last_above + 1, n - 1)], t[0])
    return np.where(below_end, tv, np.nan)


def _window_means(out: NodeOutput, t: Array, cone: ConeSeries, centres: NDArray[np.int64],
                  lo_k: int,
                  hi_k: int) -> Array:
    """The cone half-angle's argument at sample indices `centres` (R, M): the mean of the
    (pitch, yaw) rate over the roll period centred there, clipped to the record, as
    `sim.coning.cone_half_angle_deg` computes it; (2, R, M). Reads samples lo_k .. hi_k,
    which must hold every window."""
    kb = np.arange(lo_k, hi_k + 1)
    x = out.at(kb)
    tb = t[kb]
    dt = float(np.median(np.diff(t)))
    pc = np.abs(cone.at("roll_rate_rad_s", centres))
    with np.errstate(divide="ignore"):
        half = np.where(pc > 0, np.pi / np.maximum(pc, 1e-300), 0.0)
    tc = t[centres]
    lo = np.clip(tc - half, t[0], t[-1])
    hi = np.clip(tc + half, t[0], t[-1])
    span = hi - lo
    ok = span > dt / 2
    if np.any(ok & ((lo < tb[0]) | (hi > tb[-1]))):
        raise AssertionError("a roll-period window reaches outside the samples read")
    # Where lo and hi fall among the samples read (as np.interp: the interval holding them).
    at_x = []
    for xq in (lo, hi):
        j = np.clip(np.searchsorted(tb, xq, side="right") - 1, 0, tb.size - 2)
        at_x.append((j, (xq - tb[j]) / (tb[j + 1] - tb[j])))
    raw_k = np.clip(centres - lo_k, 0, kb.size - 1)
    dtb = np.diff(tb)
    means = np.empty((2, *centres.shape))
    for c in (0, 1):
        w = x[c + 2]
        cs = np.zeros((w.shape[0], tb.size))
        np.cumsum(0.5 * (w[:, 1:] + w[:, :-1]) * dtb, axis=1, out=cs[:, 1:])
        (jl, fl), (jh, fh) = at_x
        c_lo = np.take_along_axis(cs, jl, axis=1)
        c_lo += (np.take_along_axis(cs, jl + 1, axis=1) - c_lo) * fl
        c_hi = np.take_along_axis(cs, jh, axis=1)
        c_hi += (np.take_along_axis(cs, jh + 1, axis=1) - c_hi) * fh
        raw = np.take_along_axis(w, raw_k, axis=1)
        means[c] = np.where(ok, (c_hi - c_lo) / np.where(ok, span, 1), raw)
    return means


def _theta_deg(means: Array, centres: NDArray[np.int64], cone: ConeSeries) -> Array:
    pc = np.abs(cone.at("roll_rate_rad_s", centres))
    return np.degrees(np.arctan2(cone.itrans_kg_m2 * np.hypot(means[0], means[1]),
                                 cone.ixx_kg_m2 * pc))


def _exo_cone(out: NodeOutput, t: Array, cone: ConeSeries) -> tuple[Array, Array, Array, Array]:
    """exo cone (deg), reached (1/0), growth (1/s), paper extrapolation (deg) per run."""
    R, n = out.runs, t.size - 1
    dt = float(np.median(np.diff(t))) if n else 1.0
    p_min = min((float(np.min(np.abs(v)[v != 0], initial=np.inf))
                 for _, v in cone.chunks("roll_rate_rad_s")), default=np.inf)
    w = math.ceil(math.pi / p_min / dt) + 2 if np.isfinite(p_min) else 2
    i6 = min(int(np.searchsorted(t, PAPER_EXTRAPOLATION_T_S)), n)
    c6 = np.full((R, 1), i6)
    paper = _theta_deg(_window_means(out, t, cone, c6, max(0, i6 - w), min(n, i6 + w)),
                       c6, cone)[:, 0]
    tv = _vacuum_time(t, cone)
    reached = ~np.isnan(tv)
    cone_deg = np.full(R, np.nan)
    growth = np.full(R, np.nan)
    if not np.any(reached):
        return cone_deg, reached.astype(float), growth, paper
    iv = np.searchsorted(t, np.where(reached, tv, t[-1]))
    p_end = np.abs(cone.at("roll_rate_rad_s", np.array([n]))[:, 0])
    with np.errstate(divide="ignore"):
        back = np.where(p_end > 0, math.pi / np.where(p_end > 0, p_end, 1.0), 0.0)
    i_end = np.where(p_end == 0, n, np.maximum(iv, np.searchsorted(t, t[-1] - back) - 1))
    # The growth fit's samples: ts >= ts[-1] - GROWTH_WINDOW_S within iv .. i_end.
    i_fit = np.maximum(iv, np.searchsorted(t, t[i_end] - GROWTH_WINDOW_S))
    first = int(np.min(np.where(reached, i_fit, n)))
    m = n - first + 1
    centres = np.minimum(first + np.arange(m)[None, :], n) + np.zeros((R, 1), dtype=np.int64)
    theta = _theta_deg(_window_means(out, t, cone, centres, max(0, first - w), n), centres, cone)
    cone_deg = np.where(reached, np.take_along_axis(theta, (i_end - first)[:, None], 1)[:, 0],
                        np.nan)
    k = centres[0]
    fit = (k[None, :] >= i_fit[:, None]) & (k[None, :] <= i_end[:, None])
    seg_ok = (i_end - iv >= 2) & (t[i_end] - t[iv] > 0)
    pos_ok = np.all(np.where(fit, theta > 0, True), axis=1)
    cnt = np.count_nonzero(fit, axis=1)
    use = reached & seg_ok & pos_ok & (cnt > 2)
    tk = t[k][None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.where(fit, np.log(np.where(theta > 0, theta, 1.0)), 0.0)
        cntf = np.maximum(cnt, 1)
        xm = np.sum(np.where(fit, tk, 0.0), axis=1) / cntf
        ym = np.sum(y, axis=1) / cntf
        dx = np.where(fit, tk - xm[:, None], 0.0)
        slope = np.sum(dx * (y - ym[:, None]), axis=1) / np.sum(dx * dx, axis=1)
    growth = np.where(reached, np.where(use, slope, 0.0), np.nan)
    return cone_deg, reached.astype(float), growth, paper


def node_metrics(out: NodeOutput, t_s: Array, cone: ConeInputs | ConeSeries | None,
                 spec_deg: float = SPEC_LIMIT_DEG) -> list[RunMetrics]:
    """`sweep.metrics.metrics_from_angles` of the runs of `out` on the times `t_s` (s),
    from the samples the metrics read (module docstring)."""
    t = np.asarray(t_s, dtype=float)
    R = out.runs
    peak, peak_t, exit_, exceed = _peak_and_crossing(out, t, spec_deg)
    freq = np.full(R, np.nan)
    if t[-1] >= FREQUENCY_TIME_S + 0.5:
        sel = np.nonzero((t >= FREQUENCY_TIME_S - 0.5) & (t <= FREQUENCY_TIME_S + 0.5))[0]
        yaw = out.at(sel)[1]
        freq = np.array([oscillation_frequency_hz(t[sel], yaw[r], FREQUENCY_TIME_S)
                         for r in range(R)])
    if cone is None:
        nan = np.full(R, np.nan)
        ec: tuple[Array, Array, Array, Array] = (nan, np.zeros(R), nan, nan)
    else:
        ec = _exo_cone(out, t, cone if isinstance(cone, ConeSeries) else ConeSeries.of(cone))
    return [RunMetrics(float(peak[r]), float(peak_t[r]), float(exit_[r]), float(exceed[r]),
                       float(freq[r]), float(ec[0][r]), float(ec[1][r]), float(ec[2][r]),
                       float(ec[3][r])) for r in range(R)]

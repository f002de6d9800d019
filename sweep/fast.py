"""The sweep's fast path: coarse Magnus steps, many runs at once, metrics on the fly.

What makes it fast (each property is checked where it is used, not assumed):
- Runs whose varied fields are floats entering A(t), b(t) affinely (the restoring,
  damping and roll-rate scales, the initial state) share one set of coefficient
  tables: every run's augmented matrix is X = B0(t) + sum_f (theta_f - theta0_f) B_f(t),
  one small matrix product per step for all runs instead of a model build and a
  coefficient evaluation per run (build_model of the elastic vehicle alone costs about
  1 ms). The tables come from build_model at the sweep's base scenario and one probe
  per field (at its distribution's 99.9 % quantile). Each chunk compares the
  prediction with build_model of three of its own runs (matrices on every 8th node,
  and the initial state; AFFINE_RTOL) and, if it differs, builds one model per run
  instead (`sweep.coefficients.PerRunCoefficients`), each run with its own plan.
- Once the thrust is gone the modes no longer act on the rigid rows (A[rigid, modal] is
  exactly zero with Eqs. (5)-(6) as the paper writes them): from then on only the rigid
  states are integrated. The reduced step is exactly the rigid block of the full step
  (the Magnus exponent of block-triangular matrices is block triangular); the zero
  block is checked on the nodes actually used.
- Up to that point: one Magnus step per output interval (at most FINE_MAX_STEP_S),
  the full state. The step is exact for the constant modal stiffness, so the 32 and
  99 Hz modes need no 1 ms steps. After it: steps of several output intervals, from
  the fastest rate in the rigid coefficients (COARSE_STEP_RAD), with the angles at
  the output samples in between from cubic Hermite interpolation (the angles and
  their rates are both states).
- exp(Omega) is never formed: its action on the state vector is a Taylor polynomial
  in a balanced basis (`sim.integrate.expm_action`), one matrix-vector product per
  term, vectorised over the runs.
Accuracy against the single-run path (sim.integrate.integrate at the same output rate):
docs/sweep.md and tests/test_sweep_fast.py.

The probe tables of the affine model depend on the sweep, not on the runs: `ProbeCache`
keeps them between the chunks of one sweep. The caller owns it and passes it in (the
in-process loop one for the sweep, each dask worker the one scattered to it); without
one, each call builds its own.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import NDArray

from sim.errors import InputError
from sim.integrate import (
    balance_ratio,
    expm_action,
    gauss_times,
    magnus_omega,
    static_modal_start,
)
from sim.model import AttitudeModel, Layout, build_model
from sim.scenario import Scenario
from sim.vehicle import Vehicle
from sweep.coefficients import (
    AffineCoefficients,
    CoefficientTables,
    NodeMatrices,
    NotReducibleError,
    PerRunCoefficients,
)
from sweep.metrics import ConeInputs, RunMetrics, metrics_from_angles
from sweep.spec import SweepSpec, Vary

Array = NDArray[np.float64]

FAST_RUNS_PER_BATCH = 512  # runs integrated together (affine path)
PER_RUN_BATCH = 32  # runs together when each has its own model (fallback)
FINE_MAX_STEP_S = 5e-3  # largest step while the modes act on the rigid motion (measured)
COARSE_STEP_RAD = 0.5  # coarse step times the fastest rigid rate, rad (measured: docs/sweep.md)
COARSE_MAX_STEP_S = 0.05
AFFINE_RTOL = 1e-9  # affine prediction vs build_model, relative to each entry's size
_CHUNK_BYTES = 1_000_000  # matrices per time chunk: two workers then stay within L3 (measured)
_RIGID = ("pitch", "yaw", "pitch_rate", "yaw_rate")
PROBE_QUANTILE_Z = 3.09  # probes at the 99.9 % quantile of each field's distribution


def _rigid_set(layout: Layout) -> NDArray[np.int64]:
    """The rigid states and the augmented constant, in state order."""
    return np.array(sorted({getattr(layout, n) for n in _RIGID} | {layout.dim}))


@dataclass(frozen=True)
class FastPlan:
    """Time grid of a fast batch: fine steps up to output sample `split`, coarse after.

    `n_samples` output intervals of `dt_s` (s); `fine_sub` Magnus steps per interval
    before the split; after it, steps of `coarse` intervals (the last may be shorter) on
    the rigid states alone. `split == n_samples`: the full state throughout.
    """

    n_samples: int
    dt_s: float
    fine_sub: int
    split: int
    coarse: int

    def fine_steps(self) -> tuple[Array, Array]:
        """Start times and lengths (s) of the fine steps."""
        h = self.dt_s / self.fine_sub
        k = np.arange(self.split * self.fine_sub)
        return cast(Array, k * h), np.full(k.size, h)

    def coarse_steps(self) -> tuple[Array, Array]:
        """Start times and lengths (s) of the coarse steps."""
        k = np.arange(self.split, self.n_samples, self.coarse)
        ends = np.minimum(k + self.coarse, self.n_samples)
        return cast(Array, k * self.dt_s), cast(Array, (ends - k) * self.dt_s)


def make_fast_plan(layout: Layout, duration_s: float, rate_hz: float,
                   tables: Iterable[Array]) -> FastPlan:
    """The plan for runs whose matrices are combinations of `tables`.

    Each table is (2 n, d+1, d+1) on the Gauss nodes of the output intervals (`n` of them,
    one step each): a run's X, or a term of the affine model. The split is the first
    output sample after which no table lets the rigid rows read a modal state; the coarse
    step is COARSE_STEP_RAD over the fastest rate after it: the balanced norm of the rigid
    block (its natural frequency) or the fastest relative change of a coefficient.
    """
    dt = 1.0 / rate_hz
    n = round(duration_s * rate_hz)
    sub = max(1, math.ceil(dt / FINE_MAX_STEP_S - 1e-9))
    rigid = _rigid_set(layout)
    pattern: NDArray[np.bool_] | None = None
    blocks = []
    for X in tables:
        nz = (X != 0).reshape(n, 2, *X.shape[-2:]).any(axis=1)
        pattern = nz if pattern is None else (pattern | nz)
        blocks.append(X[:, rigid[:, None], rigid[None, :]])
    assert pattern is not None, "no tables"
    others = np.setdiff1d(np.arange(layout.dim + 1), rigid)
    reads = np.any(pattern[:, rigid[:, None], others[None, :]], axis=(1, 2))  # (n,)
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
    return FastPlan(n, dt, sub, split, max(1, int(h / dt + 1e-9)))



def _advance(nodes: NodeMatrices, h_s: Array, z: Array,
             record: Callable[[int, Array], None]) -> Array:
    """Magnus steps of lengths `h_s` from the balanced states z (m, R), the step maps'
    nodes from `nodes` (two per step); `record(j, z)` after step j. The chunk arrays are
    allocated once and reused (see `sim.integrate.magnus_omega`)."""
    m, R = z.shape
    per = min(h_s.size, max(1, _CHUNK_BYTES // (16 * m * m * R)))
    X = np.empty((R, per, 2, m, m))
    omega = np.empty((R, per, m, m))
    work = np.empty((R, per, m, m))
    last = np.empty((per, m, m, R))
    absb = np.empty((per, m, m, R))
    bufs = [np.empty((m, R)) for _ in range(4)]  # two terms, two sums (in turn: z, result)
    for a in range(0, h_s.size, per):
        hh = h_s[a : a + per]
        c = hh.size
        Xc = X[:, :c]
        nodes.get(2 * a, 2 * (a + c), Xc.reshape(R, 2 * c, m, m))
        om = magnus_omega(Xc[:, :, 0], Xc[:, :, 1], hh, omega[:, :c], work[:, :c])
        np.copyto(last[:c], om.transpose(1, 2, 3, 0))  # runs last, for expm_action
        norms = np.max(np.sum(np.abs(last[:c], out=absb[:c]), axis=1), axis=(1, 2))
        for j in range(c):
            acc = bufs[2] if z is not bufs[2] else bufs[3]
            z = expm_action(last[j], z, float(norms[j]), (bufs[0], bufs[1], acc))
            record(a + j, z)
    return z


def integrate_angles(plan: FastPlan, x0: Array, coeffs: CoefficientTables,
                     layout: Layout) -> tuple[Array, Array, Array, Array]:
    """Pitch, yaw (rad), pitch rate and yaw rate (rad/s, non-rolling frame) of every run
    on the output grid, (R, n+1) each, from initial states `x0` (R, d): fine steps on the
    full state, then coarse ones on the rigid states with the output samples between
    coarse nodes by cubic Hermite interpolation (the rates: the interpolant's derivative,
    the node rates exactly at the nodes, so that its integral is the interpolated angle)."""
    R = x0.shape[0]
    n = plan.n_samples
    pitch = np.empty((R, n + 1))
    yaw = np.empty((R, n + 1))
    pitch_rate = np.empty((R, n + 1))
    yaw_rate = np.empty((R, n + 1))
    ip, iy = layout.pitch, layout.yaw
    iwp, iwy = layout.pitch_rate, layout.yaw_rate
    pitch[:, 0], yaw[:, 0] = x0[:, ip], x0[:, iy]
    pitch_rate[:, 0], yaw_rate[:, 0] = x0[:, iwp], x0[:, iwy]
    z = np.concatenate([x0, np.ones((R, 1))], axis=1).T  # (m, R): runs last
    t0, h = plan.fine_steps()
    if t0.size:
        nodes = coeffs.on(gauss_times(t0, h))
        s = nodes.ratio[0][:, None]  # s_j / s_0: the balancing D up to a constant factor
        sub = plan.fine_sub

        def fine(j: int, zj: Array) -> None:
            if (j + 1) % sub == 0:
                k = (j + 1) // sub
                pitch[:, k], yaw[:, k] = zj[ip] * s[ip], zj[iy] * s[iy]
                pitch_rate[:, k], yaw_rate[:, k] = zj[iwp] * s[iwp], zj[iwy] * s[iwy]

        z = _advance(nodes, h, z / s, fine) * s
    if plan.split >= n:
        return pitch, yaw, pitch_rate, yaw_rate
    keep = _rigid_set(layout)
    col = {int(q): i for i, q in enumerate(keep)}
    out4 = np.array([col[ip], col[iy], col[layout.pitch_rate], col[layout.yaw_rate]])
    t0, h = plan.coarse_steps()
    nodes = coeffs.on(gauss_times(t0, h), keep)
    s = nodes.ratio[0][:, None]
    at = np.empty((t0.size + 1, 4, R))  # pitch, yaw and their rates at the coarse nodes
    at[0] = z[keep[out4]]

    def coarse(j: int, zj: Array) -> None:
        at[j + 1] = zj[out4] * s[out4]

    _advance(nodes, h, z[keep] / s, coarse)
    # Output samples from the coarse nodes: cubic Hermite in the angle and its rate.
    k = np.arange(plan.split, n + 1)
    step = np.minimum((k - plan.split) // plan.coarse, t0.size - 1)
    hs = h[step]
    u = (k * plan.dt_s - t0[step]) / hs
    h00, h01 = (1 + 2 * u) * (1 - u) ** 2, u * u * (3 - 2 * u)
    h10, h11 = u * (1 - u) ** 2 * hs, u * u * (u - 1) * hs
    w = [x[:, None] for x in (h00, h10, h01, h11)]
    # d/dt of the same interpolant: (6u^2 - 6u)/h (y0 - y1) + (3u^2 - 4u + 1) r0 + (3u^2 - 2u) r1
    g = [x[:, None] for x in ((6 * u * u - 6 * u) / hs, 3 * u * u - 4 * u + 1, 3 * u * u - 2 * u)]
    for c, out, rate in ((0, pitch, pitch_rate), (1, yaw, yaw_rate)):
        out[:, plan.split:] = (w[0] * at[step, c] + w[1] * at[step, c + 2]
                               + w[2] * at[step + 1, c] + w[3] * at[step + 1, c + 2]).T
        rate[:, plan.split:] = (g[0] * (at[step, c] - at[step + 1, c])
                                + g[1] * at[step, c + 2] + g[2] * at[step + 1, c + 2]).T
    return pitch, yaw, pitch_rate, yaw_rate



def _probe_value(vary: Vary, value: float) -> float:
    """Where to probe a field whose base value is `value`: its distribution's 99.9 %
    quantile, so the plan's coarse step sees the fastest rates the sweep will draw; 10 %
    above the base (0.01 at zero) when that quantile is the base value itself."""
    v = float(vary.from_normal(PROBE_QUANTILE_Z))
    if abs(v - value) > 1e-6 * max(abs(value), 1e-3):
        return v
    return value + (0.1 * abs(value) if value != 0 else 0.01)


def _initial_states(models: Sequence[AttitudeModel], scenarios: Sequence[Scenario],
                    coeffs: AffineCoefficients) -> Array:
    """`AttitudeModel.initial_state` of every run at once: the scenario's angles and rates;
    with the static modal start, `sim.integrate.static_modal_start` on each run's A(0),
    b(0). `models[0]` stands for every run's elastic model (checked on three runs)."""
    lay, el = models[0].layout, models[0].elastic
    x = np.zeros((len(scenarios), lay.dim))
    for name in _RIGID:
        x[:, getattr(lay, name)] = [getattr(sc, f"{name}_rad" if name in ("pitch", "yaw")
                                            else f"{name}_rad_s") for sc in scenarios]
    if el is not None and getattr(el, "initial", "rest") == "static":
        X0 = coeffs.runs(np.zeros(1))[:, 0]
        x[:, lay.modal] = static_modal_start(X0, x, lay, getattr(el, "initial_scale", 1.0))
    return x


@dataclass(frozen=True)
class _AffineSetup:
    """What the affine path shares between the chunks of one sweep: the probe models
    (base first, then the fields that enter A, b), their steps and tables, the plan."""

    key: str
    vehicle: Vehicle
    coeffs: AffineCoefficients  # theta empty: each batch supplies its own
    fields_kept: NDArray[np.int64]
    plan: FastPlan


class ProbeCache:
    """The affine path's setup of the last sweep seen (its probe tables and plan), kept
    between the chunks of that sweep so that they are computed once, not once per chunk.

    Owned by the caller and passed explicitly: `sweep.cluster` makes one per sweep (one
    copy per dask worker). Threads may race to fill it, which only repeats the work.
    """

    def __init__(self) -> None:
        self._last: list[_AffineSetup] = []

    def get(self, key: str, vehicle: Vehicle) -> _AffineSetup | None:
        """The setup of the sweep `key` on this `vehicle` object, if it is the last one."""
        for st in self._last:
            if st.key == key and st.vehicle is vehicle:
                return st
        return None

    def put(self, setup: _AffineSetup) -> None:
        self._last[:] = [setup]


def _affine_setup(spec: SweepSpec, vehicle: Vehicle, nodes_s: Array,
                  cache: ProbeCache) -> _AffineSetup | None:
    """The probes of the affine model of `spec` (None when a varied field is not a float
    or a probe is not a valid scenario), from `cache` when it holds them."""
    if not spec.varies or any(v.kind != "float" for v in spec.varies):
        return None
    key = json.dumps(spec.definition(), sort_keys=True, default=str)
    found = cache.get(key, vehicle)
    if found is not None:
        return found
    base = spec.base
    names = spec.varied_fields
    theta0 = np.array([float(getattr(base, f)) for f in names])
    probes = np.array([_probe_value(v, x) for v, x in zip(spec.varies, theta0, strict=True)])
    steps = probes - theta0
    try:
        models = [build_model(vehicle, base)] + [
            build_model(vehicle, base.with_overrides({f: float(x)}))
            for f, x in zip(names, probes, strict=True)]
    except InputError:  # a probe outside a field's range
        return None
    if any(m.layout != models[0].layout for m in models):
        return None
    full = AffineCoefficients(tuple(models), steps, np.zeros((0, len(names))))
    B = full.tables(nodes_s)
    # Fields that do not enter A, b (the initial angles and rates) have zero tables.
    kept = np.nonzero(np.any(B[1:] != 0, axis=(1, 2, 3)))[0]
    coeffs = full.restricted(kept)
    layout = models[0].layout
    # The plan from the probe scenarios' own matrices (B0 + step B_f): real magnitudes.
    B = coeffs.tables(nodes_s)
    plan = make_fast_plan(layout, base.duration_s, base.rate_hz,
                          [B[0], *(B[0] + B[1 + k] * steps[f] for k, f in enumerate(kept))])
    setup = _AffineSetup(key, vehicle, coeffs, kept, plan)
    cache.put(setup)
    return setup


def _affine_batch(spec: SweepSpec, vehicle: Vehicle, scenarios: Sequence[Scenario],
                  nodes_s: Array, cache: ProbeCache,
                  ) -> tuple[AffineCoefficients, Array, FastPlan] | None:
    """The affine coefficients, initial states and plan of `scenarios`, or None when the
    varied fields do not enter affinely (checked against build_model on three runs)."""
    setup = _affine_setup(spec, vehicle, nodes_s, cache)
    if setup is None:
        return None
    names = spec.varied_fields
    theta0 = np.array([float(getattr(spec.base, f)) for f in names])
    theta = np.array([[float(getattr(sc, f)) for f in names] for sc in scenarios]) - theta0
    base = setup.coeffs
    coeffs = AffineCoefficients(base.models, base.steps, theta[:, setup.fields_kept],
                                _cache=base._cache)
    B = coeffs.tables(nodes_s)
    x0 = _initial_states(coeffs.models, scenarios, coeffs)
    R = len(scenarios)
    check = slice(None, None, 8)  # every 8th node: a nonaffine field shows on all of them
    for k in sorted({0, R // 2, R - 1}):
        ref = build_model(vehicle, scenarios[k])
        if ref.layout != coeffs.models[0].layout:
            return None
        X = ref.augmented_matrices(nodes_s[check])
        w = np.concatenate([[1.0], coeffs.theta[k]])
        pred = np.tensordot(w, B[:, check], axes=1)
        size = np.max(np.abs(X), axis=0)
        x_ref = ref.initial_state()
        if (np.any(np.abs(pred - X) > AFFINE_RTOL * size)
                or np.any(np.abs(x0[k] - x_ref) > AFFINE_RTOL * np.max(np.abs(x_ref)))):
            return None
    return coeffs, x0, setup.plan


def _integrate_planned(plan: FastPlan, coeffs: CoefficientTables, x0: Array,
                       layout: Layout) -> tuple[Array, Array, Array, Array]:
    try:
        return integrate_angles(plan, x0, coeffs, layout)
    except NotReducibleError:  # a run's rigid rows read the modes on a coarse node
        full = dataclasses.replace(plan, split=plan.n_samples, coarse=1)
        return integrate_angles(full, x0, coeffs, layout)


_CONE_FIELDS = ("roll_rate_rad_s", "stiffness_n_m_rad", "damping_n_m_s_rad")


def _affine_cone_inputs(vehicle: Vehicle, coeffs: AffineCoefficients, t_s: Array) -> ConeInputs:
    """Roll rate, restoring and damping of every run on `t_s`, by the same affine model
    as the runs' matrices: base + sum_f theta_f (probe_f - base) / step_f. These
    coefficients are entries of A(t) times an inertia (A[w2, w3], A[w2, w2]) or enter it
    through a scale, so the check of `_affine_batch` covers them; the inertias are the
    vehicle's."""
    cs = [m.coefficients(t_s) for m in coeffs.models]
    w = coeffs.theta / coeffs.steps  # (R, F)
    arrays: dict[str, Array] = {}
    for name in _CONE_FIELDS:
        c0 = np.asarray(getattr(cs[0], name), dtype=float)
        d = np.stack([np.asarray(getattr(c, name), dtype=float) - c0 for c in cs[1:]]) \
            if len(cs) > 1 else np.zeros((0, c0.size))
        arrays[name] = c0[None, :] + w @ d
    return ConeInputs(**arrays, ixx_kg_m2=vehicle.ixx_kg_m2, itrans_kg_m2=vehicle.iyy_kg_m2)


def fast_metrics(spec: SweepSpec, vehicle: Vehicle, scenarios: Sequence[Scenario],
                 cache: ProbeCache | None = None) -> list[RunMetrics]:
    """The metrics of every run of `scenarios` (drawn from `spec`) by the fast path.

    `cache` keeps the affine probes between calls of one sweep (a fresh one if None)."""
    cache = ProbeCache() if cache is None else cache
    duration, rate = spec.base.duration_s, spec.base.rate_hz
    n = round(duration * rate)
    t = cast(Array, np.arange(n + 1) * (1.0 / rate))  # as sim.integrate.integrate
    nodes = gauss_times(t[:-1], np.full(n, 1.0 / rate))  # the fine steps when sub = 1
    out: list[RunMetrics | None] = [None] * len(scenarios)
    for a in range(0, len(scenarios), FAST_RUNS_PER_BATCH):
        batch = scenarios[a : a + FAST_RUNS_PER_BATCH]
        affine = _affine_batch(spec, vehicle, batch, nodes, cache)
        if affine is not None:
            coeffs, x0, plan = affine
            pitch, yaw, wp, wy = _integrate_planned(plan, coeffs, x0, coeffs.models[0].layout)
            cone = _affine_cone_inputs(vehicle, coeffs, t)
            for k, mt in enumerate(metrics_from_angles(t, pitch, yaw, rates_rad_s=(wp, wy),
                                                       cone=cone)):
                out[a + k] = mt
            continue
        # One model per run, each with its own plan (so a run's numbers do not depend on
        # which runs share its chunk); runs of one layout and plan integrate together.
        models = [build_model(vehicle, sc) for sc in batch]
        groups: dict[tuple[Layout, FastPlan], list[int]] = {}
        for k, mod in enumerate(models):
            plan = make_fast_plan(mod.layout, duration, rate, [mod.augmented_matrices(nodes)])
            groups.setdefault((mod.layout, plan), []).append(k)
        for (layout, plan), members in groups.items():
            for b in range(0, len(members), PER_RUN_BATCH):
                part = members[b : b + PER_RUN_BATCH]
                mods = tuple(models[k] for k in part)
                pitch, yaw, wp, wy = _integrate_planned(
                    plan, PerRunCoefficients(mods),
                    np.stack([mod.initial_state() for mod in mods]), layout)
                cs = [mod.coefficients(t) for mod in mods]
                cone = ConeInputs(np.stack([c.roll_rate_rad_s for c in cs]),
                                  np.stack([c.stiffness_n_m_rad for c in cs]),
                                  np.stack([c.damping_n_m_s_rad for c in cs]),
                                  vehicle.ixx_kg_m2, vehicle.iyy_kg_m2)
                for k, mt in zip(part, metrics_from_angles(t, pitch, yaw, rates_rad_s=(wp, wy),
                                                           cone=cone), strict=True):
                    out[a + k] = mt
    return [mt for mt in out if mt is not None]


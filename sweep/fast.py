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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import cast

import numpy as np
from numpy.typing import NDArray

from sim.coning import vacuum_time_s
from sim.errors import InputError
from sim.integrate import (
    expm_action,
    expm_batch,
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
from sweep.metrics import ConeInputs, RunMetrics
from sweep.plan import _RIGID, FastPlan, _rigid_set, make_fast_plan, metric_windows_s
from sweep.sparse import ConeSeries, FlowStep, NodeOutput, node_metrics
from sweep.spec import SweepSpec, Vary

Array = NDArray[np.float64]

FAST_RUNS_PER_BATCH = 512  # runs integrated together (affine path)
PER_RUN_BATCH = 32  # runs together when each has its own model (fallback)
AFFINE_RTOL = 1e-9  # affine prediction vs build_model, relative to each entry's size
FLOW_RTOL = 1e-6  # a flow step's largest relative error on the rates between its nodes
_CHUNK_BYTES = 1_000_000  # matrices per time chunk: two workers then stay within L3 (measured)
PROBE_QUANTILE_Z = 3.09  # probes at the 99.9 % quantile of each field's distribution


class FlowRefusedError(Exception):
    """The coefficients vary too fast within a flow step for its frozen generator."""


def _advance(nodes: NodeMatrices, h_s: Array, z: Array,
             record: Callable[[int, Array], None],
             flow: Callable[[int, Array, Array, Array, Array, float], None] | None = None,
             flow_from: int = -1) -> Array:
    """Magnus steps of lengths `h_s` from the balanced states z (m, R), the step maps'
    nodes from `nodes` (two per step); `record(j, z)` after step j, and for the steps
    j >= `flow_from`, before it, `flow(j, z, Omega_j (m, m, R), X1_j, X2_j (R, m, m),
    h_j)`. The chunk arrays are allocated once and reused (see
    `sim.integrate.magnus_omega`)."""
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
            if flow is not None and 0 <= flow_from <= a + j:
                flow(a + j, z, last[j], Xc[:, j, 0], Xc[:, j, 1], float(hh[j]))
            acc = bufs[2] if z is not bufs[2] else bufs[3]
            z = expm_action(last[j], z, float(norms[j]), (bufs[0], bufs[1], acc))
            record(a + j, z)
    return z


def integrate_nodes(plan: FastPlan, x0: Array, coeffs: CoefficientTables,
                    layout: Layout) -> NodeOutput:
    """Pitch, yaw (rad), pitch rate and yaw rate (rad/s, non-rolling frame) of every run
    from initial states `x0` (R, d): fine steps on the full state, every output sample
    kept, then coarse ones on the rigid states, their nodes kept (the samples between
    them: `NodeOutput.at`, cubic Hermite interpolation; the rates its derivative, the node
    rates exactly at the nodes, so that its integral is the interpolated angle)."""
    R = x0.shape[0]
    n = plan.n_samples
    fine_x = np.empty((4, R, plan.split + 1))
    ip, iy = layout.pitch, layout.yaw
    iwp, iwy = layout.pitch_rate, layout.yaw_rate
    fine_x[:, :, 0] = x0[:, [ip, iy, iwp, iwy]].T
    z = np.concatenate([x0, np.ones((R, 1))], axis=1).T  # (m, R): runs last
    t0, h = plan.fine_steps()
    if t0.size:
        nodes = coeffs.on(gauss_times(t0, h))
        s = nodes.ratio[0][:, None]  # s_j / s_0: the balancing D up to a constant factor
        sub = plan.fine_sub

        def fine(j: int, zj: Array) -> None:
            if (j + 1) % sub == 0:
                k = (j + 1) // sub
                fine_x[0, :, k], fine_x[1, :, k] = zj[ip] * s[ip], zj[iy] * s[iy]
                fine_x[2, :, k], fine_x[3, :, k] = zj[iwp] * s[iwp], zj[iwy] * s[iwy]

        z = _advance(nodes, h, z / s, fine) * s
    if plan.split >= n:
        return NodeOutput(plan.dt_s, n, fine_x, np.zeros(0, np.int64), np.zeros((0, 4, R)))
    keep = _rigid_set(layout)
    col = {int(q): i for i, q in enumerate(keep)}
    out4 = np.array([col[ip], col[iy], col[layout.pitch_rate], col[layout.yaw_rate]])
    bounds = plan.coarse_bounds()
    i_flow = int(np.searchsorted(bounds, plan.flow_from)) if plan.flow_from >= 0 else -1
    head = bounds if i_flow < 0 or i_flow >= bounds.size - 1 else bounds[:i_flow + 1]
    at, z_rigid, _ = _coarse_nodes(head, plan.dt_s, z[keep], coeffs, keep, out4)
    flows: tuple[FlowStep, ...] = ()
    if head.size < bounds.size:
        tail = bounds[i_flow:]
        try:
            at_t, _, _, flows = _flow_nodes(tail, plan.dt_s, z_rigid, coeffs, keep, out4,
                                            head.size - 1)
        except FlowRefusedError:  # the coefficients still vary in the last window
            tail = plan.safe_tail()
            at_t, _, _ = _coarse_nodes(tail, plan.dt_s, z_rigid, coeffs, keep, out4)
        bounds = np.concatenate([head, tail[1:]])
        at = np.concatenate([at, at_t[1:]])
    return NodeOutput(plan.dt_s, n, fine_x, bounds, at, flows)


def _coarse_nodes(bounds: NDArray[np.int64], dt_s: float, z: Array, coeffs: CoefficientTables,
                  keep: NDArray[np.int64], out4: NDArray[np.int64],
                  flow: Callable[..., None] | None = None) -> tuple[Array, Array, Array]:
    """Coarse steps between the output samples `bounds` from the rigid state z (m, R),
    unbalanced: pitch, yaw and their rates at the nodes (N + 1, 4, R), the last state
    (m, R) and the balancing (m, 1) of these steps."""
    if bounds.size < 2:
        return z[out4][None], z, np.ones((z.shape[0], 1))
    t0 = (bounds[:-1] * dt_s).astype(np.float64)
    h: Array = np.diff(bounds) * dt_s
    nodes = coeffs.on(gauss_times(t0, h), keep)
    s = nodes.ratio[0][:, None]
    at = np.empty((t0.size + 1, 4, z.shape[1]))  # pitch, yaw and their rates at the nodes
    at[0] = z[out4]

    def coarse(j: int, zj: Array) -> None:
        at[j + 1] = zj[out4] * s[out4]

    def flow_hook(j: int, zj: Array, om: Array, X1: Array, X2: Array, hj: float) -> None:
        assert flow is not None
        flow(j, zj, om, X1, X2, hj, s)

    last = _advance(nodes, h, z / s, coarse, flow_hook if flow else None, 0 if flow else -1)
    return at, last * s, s


def _flow_nodes(bounds: NDArray[np.int64], dt_s: float, z: Array, coeffs: CoefficientTables,
                keep: NDArray[np.int64], out4: NDArray[np.int64], first_step: int,
                ) -> tuple[Array, Array, Array, tuple[FlowStep, ...]]:
    """`_coarse_nodes` with each step's flow kept (`FlowStep`, numbered from
    `first_step`); FlowRefusedError when a step's frozen generator is not accurate."""
    flows: list[FlowStep] = []
    rates = out4[2:]
    c_gap = math.sqrt(3.0) / 3.0  # the Gauss nodes' distance, in steps

    def flow(j: int, zj: Array, om: Array, X1: Array, X2: Array, hj: float, s: Array) -> None:
        L = int(bounds[j + 1] - bounds[j])
        if L < 2:
            return
        # Between nodes the frozen generator Omega / h errs by (s (h - s) / 2) dA/dt:
        # at most h^2 / 8 |dA/dt z| on the rates, relative to them (the angle rows of A
        # are constant). Refused above FLOW_RTOL for any run.
        dA = (X2 - X1) / (c_gap * hj)  # (R, m, m), balanced
        err = np.einsum("rij,jr->ir", dA[:, rates], zj)
        rel = hj * hj / 8.0 * np.hypot(err[0], err[1]) / np.maximum(
            np.hypot(zj[rates[0]], zj[rates[1]]), 1e-300)
        if float(np.max(rel)) > FLOW_RTOL:
            raise FlowRefusedError
        E1 = expm_batch(np.ascontiguousarray(om.transpose(2, 0, 1)) / L).transpose(1, 2, 0)
        flows.append(FlowStep(first_step + j, zj.copy(), np.ascontiguousarray(E1), out4,
                              s[out4, 0]))

    at, last, s = _coarse_nodes(bounds, dt_s, z, coeffs, keep, out4, flow)
    return at, last, s, tuple(flows)


def integrate_angles(plan: FastPlan, x0: Array, coeffs: CoefficientTables,
                     layout: Layout) -> tuple[Array, Array, Array, Array]:
    """`integrate_nodes` on the whole output grid: pitch, yaw, pitch rate, yaw rate,
    (R, n+1) each."""
    d = integrate_nodes(plan, x0, coeffs, layout).dense()
    return d[0], d[1], d[2], d[3]



def _roll_rates(model: AttitudeModel, t_s: Array) -> Array:
    return np.abs(np.asarray(model.coefficients(t_s).roll_rate_rad_s, dtype=float))


def _flow_from(windows: list[tuple[float, float]], models: Sequence[AttitudeModel],
               t_s: Array) -> float | None:
    """Where the flow window may start: the last read window's start, if every model has
    reached vacuum (`sim.coning.vacuum_time_s`) by then; None otherwise."""
    start = windows[-1][0]
    for m in models:
        c = m.coefficients(t_s)
        tv = vacuum_time_s(t_s, c.stiffness_n_m_rad, c.damping_n_m_s_rad)
        if not tv <= start:  # NaN: not in the record
            return None
    return start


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
    # Each probe's matrices on every node, once. Of them the setup needs: which fields
    # enter A, b (the initial angles and rates do not: zero tables), the rigid rows for
    # the plan, and every entry only on the fine steps' nodes (a prefix of these). The
    # whole (1 + F, nodes, d+1, d+1) table of every entry is never formed.
    X = [m.augmented_matrices(nodes_s) for m in models]
    kept = np.array([f for f in range(len(names)) if _enters(X[1 + f], X[0], steps[f])],
                    dtype=np.int64)
    full = AffineCoefficients(tuple(models), steps, np.zeros((0, len(names))))
    coeffs = full.restricted(kept)
    layout = models[0].layout
    rigid = _rigid_set(layout)
    r0 = X[0][:, rigid, :]
    terms = [(X[1 + f][:, rigid, :] - r0) / steps[f] for f in kept]
    t_out = np.arange(round(base.duration_s * base.rate_hz) + 1) / base.rate_hz
    p = np.concatenate([_roll_rates(m, t_out) for m in models])
    windows = metric_windows_s(base.duration_s, p)
    # The plan from the probe scenarios' own matrices (B0 + step B_f): real magnitudes.
    plan = make_fast_plan(layout, base.duration_s, base.rate_hz,
                          [r0, *(r0 + b * steps[f] for b, f in zip(terms, kept, strict=True))],
                          windows, _flow_from(windows, models, t_out))
    fine = 2 * plan.split  # the fine steps' nodes, when one step spans an output interval
    coeffs.remember(nodes_s[:fine], np.stack(
        [X[0][:fine], *((X[1 + f][:fine] - X[0][:fine]) / steps[f] for f in kept)]))
    setup = _AffineSetup(key, vehicle, coeffs, kept, plan)
    cache.put(setup)
    return setup


def _enters(x_field: Array, x_base: Array, step: float) -> bool:
    """Whether a field's table (x_field - x_base) / step has a non-zero entry: computed
    only where the two matrices differ (elsewhere it is exactly zero)."""
    differ = x_field != x_base
    return bool(np.any(differ)) and bool(np.any((x_field[differ] - x_base[differ]) / step != 0))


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
    check = slice(None, None, 8)  # every 8th node: a nonaffine field shows on all of them
    B = coeffs.tables(nodes_s[check])
    x0 = _initial_states(coeffs.models, scenarios, coeffs)
    R = len(scenarios)
    for k in sorted({0, R // 2, R - 1}):
        ref = build_model(vehicle, scenarios[k])
        if ref.layout != coeffs.models[0].layout:
            return None
        X = ref.augmented_matrices(nodes_s[check])
        w = np.concatenate([[1.0], coeffs.theta[k]])
        pred = np.tensordot(w, B, axes=1)
        size = np.max(np.abs(X), axis=0)
        x_ref = ref.initial_state()
        if (np.any(np.abs(pred - X) > AFFINE_RTOL * size)
                or np.any(np.abs(x0[k] - x_ref) > AFFINE_RTOL * np.max(np.abs(x_ref)))):
            return None
    return coeffs, x0, setup.plan


def _integrate_planned(plan: FastPlan, coeffs: CoefficientTables, x0: Array,
                       layout: Layout) -> NodeOutput:
    try:
        return integrate_nodes(plan, x0, coeffs, layout)
    except NotReducibleError:  # a run's rigid rows read the modes on a coarse node
        full = dataclasses.replace(plan, split=plan.n_samples, coarse=1, bounds=(),
                                   flow_from=-1)
        return integrate_nodes(full, x0, coeffs, layout)


_CONE_FIELDS = ("roll_rate_rad_s", "stiffness_n_m_rad", "damping_n_m_s_rad")


def _affine_cone_inputs(vehicle: Vehicle, coeffs: AffineCoefficients, t_s: Array) -> ConeSeries:
    """Roll rate, restoring and damping of every run on `t_s`, by the same affine model
    as the runs' matrices: base + sum_f theta_f (probe_f - base) / step_f. These
    coefficients are entries of A(t) times an inertia (A[w2, w3], A[w2, w2]) or enter it
    through a scale, so the check of `_affine_batch` covers them; the inertias are the
    vehicle's. Kept as that model (`sweep.sparse.ConeSeries`), not as R curves."""
    cs = [m.coefficients(t_s) for m in coeffs.models]
    base: dict[str, Array] = {}
    terms: dict[str, Array] = {}
    for name in _CONE_FIELDS:
        c0 = np.asarray(getattr(cs[0], name), dtype=float)
        base[name] = c0
        terms[name] = (np.stack([np.asarray(getattr(c, name), dtype=float) - c0
                                 for c in cs[1:]]) if len(cs) > 1 else np.zeros((0, c0.size)))
    return ConeSeries(vehicle.ixx_kg_m2, vehicle.iyy_kg_m2,
                      weights=coeffs.theta / coeffs.steps, base=base, terms=terms)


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
            res = _integrate_planned(plan, coeffs, x0, coeffs.models[0].layout)
            cone = _affine_cone_inputs(vehicle, coeffs, t)
            for k, mt in enumerate(node_metrics(res, t, cone)):
                out[a + k] = mt
            continue
        # One model per run, each with its own plan (so a run's numbers do not depend on
        # which runs share its chunk); runs of one layout and plan integrate together.
        models = [build_model(vehicle, sc) for sc in batch]
        groups: dict[tuple[Layout, FastPlan], list[int]] = {}
        for k, mod in enumerate(models):
            windows = metric_windows_s(duration, _roll_rates(mod, t))
            plan = make_fast_plan(mod.layout, duration, rate, [mod.augmented_matrices(nodes)],
                                  windows, _flow_from(windows, [mod], t))
            groups.setdefault((mod.layout, plan), []).append(k)
        for (layout, plan), members in groups.items():
            for b in range(0, len(members), PER_RUN_BATCH):
                part = members[b : b + PER_RUN_BATCH]
                mods = tuple(models[k] for k in part)
                res = _integrate_planned(plan, PerRunCoefficients(mods),
                                         np.stack([mod.initial_state() for mod in mods]),
                                         layout)
                cs = [mod.coefficients(t) for mod in mods]
                inputs = ConeInputs(np.stack([c.roll_rate_rad_s for c in cs]),
                                    np.stack([c.stiffness_n_m_rad for c in cs]),
                                    np.stack([c.damping_n_m_s_rad for c in cs]),
                                    vehicle.ixx_kg_m2, vehicle.iyy_kg_m2)
                for k, mt in zip(part, node_metrics(res, t, inputs), strict=True):
                    out[a + k] = mt
    return [mt for mt in out if mt is not None]


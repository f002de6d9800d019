"""The fast path's late flight (issue 13, performance): long coarse steps, the exact flow
of each step's generator in the last window (the closed form of the torque-free rigid
body), and metrics from the samples they read (sweep.sparse), against independent
references.

- The torque-free invariant: with no restoring or damping moment and a constant roll
  rate p, the non-rolling transverse rate w = w2 + i w3 obeys w' = i (Ixx p / I) w, so
  |w| is conserved and the angles trace a circle: r(t) = r0 + w0 (e^{i g t} - 1) / (i g),
  g = Ixx p / I. The roll-period mean of the rate is w times sinc(g pi / p) =
  sinc(pi Ixx / I) exactly, so the cone is atan(I |w0| sinc(pi Ixx / I) / (Ixx p)) for
  ever, its growth zero. Tolerances: the metric's trapezoid mean and linear
  interpolation of a vector turning by g dt = 8e-4 rad per sample err by about
  (g dt)^2 / 12 = 6e-8 relative; 1e-6 relative on the cone and 1e-7 /s on the growth.
  The angles: the Magnus step of constant coefficients is exact, 1e-9 deg.
- The dense output: the same integration evaluated on every sample and measured by
  `sweep.metrics.metrics_from_angles` (`sim.coning.exo_cone` run by run), which the
  sparse metrics must reproduce to rounding (1e-9 relative) including peaks and 5 deg
  crossings inside long steps.
- The single-run path (`sim.integrate.integrate`, 1 ms steps, every sample) to 60 s on
  the elastic vehicle, with the flow used in the last window: within the fast path's
  stated tolerances (tests/test_sweep_fast.py).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import constant_vehicle, quiet
from sweep_cases import sweep_of
from test_sweep_fast import NORMAL_VARY, _assert_metrics_close

from sim.integrate import gauss_times, integrate
from sim.model import build_model
from sweep.coefficients import PerRunCoefficients
from sweep.fast import (
    ProbeCache,
    _affine_batch,
    _affine_cone_inputs,
    _flow_from,
    _roll_rates,
    integrate_nodes,
)
from sweep.metrics import METRIC_NAMES, ConeInputs, metrics_from_angles, run_metrics
from sweep.plan import make_fast_plan, metric_windows_s
from sweep.sparse import node_metrics
from sweep.spec import run_scenario

P0 = 27.7
DURATION_S = 60.0
RATE_HZ = 200.0


def _torque_free(nitehawk, rates):
    """Per-run models of the torque-free vehicle for initial (pitch, yaw) rates `rates`,
    their integration on the fast path's plan, and the plan."""
    veh = constant_vehicle(nitehawk, stiffness=0.0, damping=0.0, roll_rate=P0)
    models = tuple(build_model(veh, quiet(duration_s=DURATION_S, rate_hz=RATE_HZ,
                                          pitch_rad=0.01, yaw_rad=0.0,
                                          pitch_rate_rad_s=wp, yaw_rate_rad_s=wy))
                   for wp, wy in rates)
    n = round(DURATION_S * RATE_HZ)
    t = np.arange(n + 1) * (1.0 / RATE_HZ)
    nodes = gauss_times(t[:-1], np.full(n, 1.0 / RATE_HZ))
    windows = metric_windows_s(DURATION_S, _roll_rates(models[0], t))
    plan = make_fast_plan(models[0].layout, DURATION_S, RATE_HZ,
                          [m.augmented_matrices(nodes) for m in models], windows,
                          _flow_from(windows, models, t))
    out = integrate_nodes(plan, np.stack([m.initial_state() for m in models]),
                          PerRunCoefficients(models), models[0].layout)
    cs = [m.coefficients(t) for m in models]
    cone = ConeInputs(np.stack([c.roll_rate_rad_s for c in cs]),
                      np.stack([c.stiffness_n_m_rad for c in cs]),
                      np.stack([c.damping_n_m_s_rad for c in cs]),
                      veh.ixx_kg_m2, veh.iyy_kg_m2)
    return veh, plan, out, t, cone


RATES = [(0.002, 0.0), (0.0, -0.004), (0.02, 0.01)]  # the last crosses 5 deg at about 4 s


def test_closed_form_vacuum_cone_is_the_torque_free_invariant_over_60_s(nitehawk):
    """Torque-free, 60 s: the plan takes few long steps and the last window's samples
    from the exact flow; the exo cone is the invariant atan(I |w0| sinc(pi Ixx/I) /
    (Ixx p)) (1e-6 relative), its growth zero (1e-7 /s), and the exit angle the circle's
    closed form |r0 + w0 (e^{i g T} - 1) / (i g)| (1e-9 deg)."""
    veh, plan, out, t, cone = _torque_free(nitehawk, RATES)
    assert plan.flow_from > 0 and len(out.flow) >= 3
    assert out.node_k.size < 200  # 12 000 samples, 3938 coarse steps before the change
    got = node_metrics(out, t, cone)
    g = veh.ixx_kg_m2 * P0 / veh.iyy_kg_m2
    kappa = math.sin(math.pi * veh.ixx_kg_m2 / veh.iyy_kg_m2) / (
        math.pi * veh.ixx_kg_m2 / veh.iyy_kg_m2)
    for (wp, wy), mt in zip(RATES, got, strict=True):
        w0 = complex(wp, wy)
        invariant = math.degrees(math.atan(veh.iyy_kg_m2 * abs(w0) * kappa
                                           / (veh.ixx_kg_m2 * P0)))
        assert mt.vacuum_reached == 1.0
        assert mt.exo_cone_deg == pytest.approx(invariant, rel=1e-6)
        assert abs(mt.cone_growth_per_s) < 1e-7
        r_end = 0.01 + w0 * (complex(math.cos(g * DURATION_S), math.sin(g * DURATION_S)) - 1) / (
            1j * g)
        assert abs(mt.exit_angle_deg - math.degrees(abs(r_end))) < 1e-9
    # Every sample of the flow window, nodes and between them, is the closed form:
    # w = w0 e^{i g t}, r = r0 + w0 (e^{i g t} - 1) / (i g) (1e-9 of |w0|, of |r|).
    k = np.arange(plan.flow_from, out.n + 1)
    x = out.at(k)
    rot = np.exp(1j * g * t[k])
    for r, (wp, wy) in enumerate(RATES):
        w0 = complex(wp, wy)
        w = x[2, r] + 1j * x[3, r]
        ang = x[0, r] + 1j * x[1, r]
        assert np.max(np.abs(w - w0 * rot)) < 1e-9 * abs(w0)
        assert np.max(np.abs(ang - (0.01 + w0 * (rot - 1) / (1j * g)))) < 1e-9 * np.max(
            np.abs(ang))


def test_sparse_metrics_equal_the_dense_output(nitehawk):
    """The metrics from the samples they read equal metrics_from_angles (sim.coning's
    exo_cone, run by run) on every sample of the same integration, to rounding: also
    for the run whose peak (the far side of its angle circle, at half the nutation
    period, about 19 s) and 5 deg crossing lie inside long steps."""
    _, _, out, t, cone = _torque_free(nitehawk, RATES)
    d = out.dense()
    dense = metrics_from_angles(t, d[0], d[1], rates_rad_s=(d[2], d[3]), cone=cone)
    sparse = node_metrics(out, t, cone)
    assert dense[2].peak_time_s > 10.0 and 1.0 < dense[2].exceed_time_s < 10.0
    for a, b in zip(sparse, dense, strict=True):
        for name in METRIC_NAMES:
            x, y = getattr(a, name), getattr(b, name)
            if math.isnan(y):
                assert math.isnan(x), name
            else:
                assert x == pytest.approx(y, rel=1e-9, abs=1e-12), name


@pytest.mark.slow
def test_closed_form_vacuum_cone_equals_the_integrated_one_to_60_s(nitehawk):
    """The benchmark's elastic `normal` sweep to 60 s on the affine path: the last
    window is stepped by its exact flow (not refused), and every metric matches
    run_metrics of the single-run integration within the fast path's tolerances."""
    spec = sweep_of("normal", NORMAL_VARY, 2, duration=DURATION_S, seed=5)
    scenarios = [run_scenario(spec, i) for i in range(spec.n)]
    n = round(DURATION_S * RATE_HZ)
    t = np.arange(n + 1) * (1.0 / RATE_HZ)
    nodes = gauss_times(t[:-1], np.full(n, 1.0 / RATE_HZ))
    affine = _affine_batch(spec, nitehawk, scenarios, nodes, ProbeCache())
    assert affine is not None
    coeffs, x0, plan = affine
    out = integrate_nodes(plan, x0, coeffs, coeffs.models[0].layout)
    assert len(out.flow) >= 3
    got = node_metrics(out, t, _affine_cone_inputs(nitehawk, coeffs, t))
    for sc, mt in zip(scenarios, got, strict=True):
        ref = run_metrics(integrate(build_model(nitehawk, sc), DURATION_S, RATE_HZ))
        assert ref.vacuum_reached == 1.0
        _assert_metrics_close(mt, ref)


def test_flow_is_refused_while_the_coefficients_still_vary(nitehawk):
    """A 30 s flight's last window starts at vacuum (24.5 s), where the restoring moment
    still falls by e every 2.6 s: the frozen generator's error check refuses the flow
    and the window is stepped as the other read windows; the metrics stay those of the
    dense output of the same integration (1e-9 relative)."""
    base = quiet(duration_s=30.0, rate_hz=RATE_HZ)
    model = build_model(nitehawk, base.with_overrides({"rigid": True}))
    n = round(30.0 * RATE_HZ)
    t = np.arange(n + 1) * (1.0 / RATE_HZ)
    nodes = gauss_times(t[:-1], np.full(n, 1.0 / RATE_HZ))
    windows = metric_windows_s(30.0, _roll_rates(model, t))
    plan = make_fast_plan(model.layout, 30.0, RATE_HZ, [model.augmented_matrices(nodes)],
                          windows, _flow_from(windows, [model], t))
    assert plan.flow_from > 0
    out = integrate_nodes(plan, model.initial_state()[None], PerRunCoefficients((model,)),
                          model.layout)
    assert out.flow == ()
    assert np.all(np.diff(out.node_k[out.node_k >= plan.flow_from]) <= plan.coarse)
    d = out.dense()
    cone = ConeInputs(*(np.asarray(getattr(model.coefficients(t), f))[None] for f in
                        ("roll_rate_rad_s", "stiffness_n_m_rad", "damping_n_m_s_rad")),
                      nitehawk.ixx_kg_m2, nitehawk.iyy_kg_m2)
    [dense] = metrics_from_angles(t, d[0], d[1], rates_rad_s=(d[2], d[3]), cone=cone)
    [sparse] = node_metrics(out, t, cone)
    assert dense.vacuum_reached == 1.0
    for name in METRIC_NAMES:
        x, y = getattr(sparse, name), getattr(dense, name)
        assert (math.isnan(x) and math.isnan(y)) or x == pytest.approx(y, rel=1e-9), name

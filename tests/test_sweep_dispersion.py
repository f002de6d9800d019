"""The numeric core of the dispersion sweep (sim.dispersion): draws, batch runs, statistics."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.analysis import oscillation_frequency_hz
from sim.dispersion import (
    METRIC_NAMES,
    AffineCoefficients,
    Bernoulli,
    Choice,
    LogNormal,
    Normal,
    SweepResults,
    Uniform,
    _affine_batch,
    _expm_action,
    _gauss_times,
    _initial_states,
    draw,
    fast_metrics,
    integrate_batch,
    make_fast_plan,
    make_spec,
    parse_distribution,
    run_chunk,
    run_metrics,
    run_scenario,
    summarize,
    wilson_interval,
)
from sim.integrate import integrate
from sim.model import build_model
from sim.scenario import load_scenario
from sim.simulation import simulate

# Batch vs single run: the same arithmetic in another grouping (the exponentials' scaling
# is chosen per batch), so only rounding differs: 1e-12 of the largest state component.
BATCH_RTOL = 1e-12


def _spec(name: str, varies: list[str], n: int, *, duration: float, rigid: bool | None = None,
          seed: int = 3):
    over: dict[str, object] = {"duration_s": duration, "rate_hz": 200.0}
    if name == "lock-in":  # the growing case: the 195 lb-ft held (issue 13's sensitivity)
        over["bent_payload_law"] = "constant"
    if rigid is not None:
        over["rigid"] = rigid
    base = load_scenario(name).with_overrides(over)  # type: ignore[arg-type]
    return make_spec(base, varies, n, seed, name)


@pytest.mark.parametrize(("rigid", "duration"), [(True, 6.0), (False, 1.0)])
def test_batch_equals_single_run(nitehawk, rigid, duration):
    """integrate_batch over R models equals sim.integrate.integrate of each model, with the
    batch split over runs (runs_per_batch=3) and over time (a small byte budget)."""
    spec = _spec("case5", ["joint_stiffness_scale=lognormal(0, 0.5)",
                           "roll_rate_scale=normal(1, 0.05)", "restoring_scale=uniform(0.8, 1.2)"],
                 4, duration=duration, rigid=rigid)
    models = [build_model(nitehawk, run_scenario(spec, i)) for i in range(spec.n)]
    runs = integrate_batch(models, duration, 200.0, max_batch_bytes=200_000, runs_per_batch=3)
    for model, run in zip(models, runs, strict=True):
        ref = integrate(model, duration, 200.0)
        scale = np.max(np.abs(ref.states))
        np.testing.assert_array_equal(run.t_s, ref.t_s)
        assert np.max(np.abs(run.states - ref.states)) <= BATCH_RTOL * scale
        np.testing.assert_allclose(run.observation.total_angle_deg,
                                   ref.observation.total_angle_deg, rtol=0, atol=1e-10)


def test_run_chunk_matches_simulate_across_layouts(nitehawk):
    """run_chunk's exact path (batched per state layout: rigid and elastic runs mixed) gives,
    run by run, the metrics of sim.simulation.simulate on the same drawn scenario."""
    spec = _spec("case5", ["rigid=[true, false]", "damping_scale=normal(1, 0.1)"], 4,
                 duration=2.6)
    res = run_chunk(spec, nitehawk, range(spec.n), method="exact")
    assert sorted(set(res.params["rigid"])) == [0.0, 1.0]  # both layouts were drawn
    for k in range(spec.n):
        sc = run_scenario(spec, k)
        m = run_metrics(simulate(sc, vehicle=nitehawk))
        assert res.params["damping_scale"][k] == sc.damping_scale
        assert res.peak_angle_deg[k] == pytest.approx(m.peak_angle_deg, rel=1e-12)
        assert res.exit_angle_deg[k] == pytest.approx(m.exit_angle_deg, rel=1e-10)
        assert res.yaw_frequency_hz[k] == pytest.approx(m.yaw_frequency_hz, rel=1e-9)


def test_draws_do_not_depend_on_chunking(nitehawk):
    """Run i's parameters come from SeedSequence([seed, i]) alone: a subset of runs (a chunk,
    a resumed tail) draws exactly the values the whole sweep draws."""
    spec = _spec("case5", ["roll_rate_scale=normal(1, 0.05)", "bent_payload=bernoulli(0.5)"], 6,
                 duration=0.5, rigid=True)
    whole = run_chunk(spec, nitehawk, range(6))
    tail = run_chunk(spec, nitehawk, [3, 4, 5])
    for f in spec.varied_fields:
        np.testing.assert_array_equal(whole.params[f][3:], tail.params[f])
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 4]))
    assert draw(spec, 4)["roll_rate_scale"] == rng.normal(1, 0.05)  # the documented recipe
    np.testing.assert_allclose(whole.peak_angle_deg[3:], tail.peak_angle_deg, rtol=1e-12)
    other = _spec("case5", ["roll_rate_scale=normal(1, 0.05)"], 6, duration=0.5, seed=4)
    assert draw(other, 0) != draw(spec, 0)["roll_rate_scale"]


def test_distributions_draw_what_they_say():
    """Sample statistics of 4000 draws against each distribution's own (5-sigma bounds)."""
    n = 4000
    spec = _spec("normal", ["restoring_scale=normal(1, 0.1)", "damping_scale=uniform(0.5, 1.5)",
                            "joint_stiffness_scale=lognormal(0.2, 0.5)",
                            "vibratory_scale=[1, 2, 4]", "bent_payload=bernoulli(0.25)",
                            "n_modes=[1, 3]"], n, duration=1.0)
    d = [draw(spec, i) for i in range(n)]
    x = np.array([r["restoring_scale"] for r in d])
    assert abs(x.mean() - 1.0) < 5 * 0.1 / math.sqrt(n)
    assert abs(x.std() - 0.1) < 5 * 0.1 / math.sqrt(2 * n)
    u = np.array([r["damping_scale"] for r in d])
    assert u.min() >= 0.5 and u.max() < 1.5 and abs(u.mean() - 1.0) < 5 / math.sqrt(12 * n)
    ln = np.log([r["joint_stiffness_scale"] for r in d])  # parameters of the underlying normal
    assert abs(ln.mean() - 0.2) < 5 * 0.5 / math.sqrt(n)
    assert abs(ln.std() - 0.5) < 5 * 0.5 / math.sqrt(2 * n)
    counts = np.unique([r["vibratory_scale"] for r in d], return_counts=True)
    assert list(counts[0]) == [1.0, 2.0, 4.0]
    assert np.all(np.abs(counts[1] / n - 1 / 3) < 5 * math.sqrt(2 / 9 / n))
    b = np.array([r["bent_payload"] for r in d])
    assert b.dtype == bool and abs(b.mean() - 0.25) < 5 * math.sqrt(0.25 * 0.75 / n)
    assert {r["n_modes"] for r in d} == {1, 3} and all(type(r["n_modes"]) is int for r in d)


def test_parse_distribution_forms():
    assert parse_distribution("normal(1, 0.1)") == Normal(1.0, 0.1)
    assert parse_distribution(" uniform( -1 ,2 ) ") == Uniform(-1.0, 2.0)
    assert parse_distribution("lognormal(0,0.5)") == LogNormal(0.0, 0.5)
    assert parse_distribution("[1, 2.5]") == Choice((1.0, 2.5))
    assert parse_distribution("[true,False]") == Choice((True, False))
    assert parse_distribution("bernoulli(0.3)") == Bernoulli(0.3)
    for d in ("normal(1, 0.1)", "[1.0, 2.5]", "[true, false]", "lognormal(0, 0.5)"):
        assert parse_distribution(parse_distribution(d).text()) == parse_distribution(d)


# Newcombe, "Two-sided confidence intervals for the single proportion: comparison of seven
# methods", Statistics in Medicine 17 (1998) 857-872, Table I, method 3 (Wilson score, 95 %).
NEWCOMBE_WILSON = [((81, 263), (0.2553, 0.3662)), ((15, 148), (0.0624, 0.1605)),
                   ((0, 20), (0.0, 0.1611)), ((1, 29), (0.0061, 0.1718))]


@pytest.mark.parametrize(("counts", "expected"), NEWCOMBE_WILSON)
def test_wilson_interval_against_newcombe(counts, expected):
    """The published 95 % Wilson intervals, to the table's 4 decimals."""
    lo, hi = wilson_interval(*counts)
    assert lo == pytest.approx(expected[0], abs=5e-5)
    assert hi == pytest.approx(expected[1], abs=5e-5)


def _synthetic(peak: np.ndarray, params: dict[str, np.ndarray]) -> SweepResults:
    n = peak.size
    return SweepResults(index=np.arange(n), params=params, peak_angle_deg=peak,
                        peak_time_s=np.zeros(n), exit_angle_deg=peak / 2,
                        exceed_time_s=np.full(n, np.nan), yaw_frequency_hz=np.full(n, np.nan))


def test_fraction_above_spec_and_interval_on_a_known_case():
    """120 synthetic runs, 30 above 5 deg (25 %, the paper's figure), 10 exactly at 5 deg
    (not above): fraction 0.25 and the textbook Wilson formula, computed here with
    z = 1.959963984540054 (the 97.5 % normal quantile)."""
    rng = np.random.default_rng(0)
    peak = np.concatenate([rng.uniform(10, 30, 30), np.full(10, 5.0), rng.uniform(1, 4.9, 80)])
    rng.shuffle(peak)
    s = summarize(_synthetic(peak, {}))
    assert (s.n, s.n_fail, s.fraction_fail) == (120, 30, 0.25)
    z, n, p = 1.959963984540054, 120, 0.25
    centre = (p + z**2 / (2 * n)) / (1 + z**2 / n)
    half = z / (1 + z**2 / n) * math.sqrt(p * (1 - p) / n + z**2 / (4 * n**2))
    assert s.ci_low == pytest.approx(centre - half, abs=1e-12)
    assert s.ci_high == pytest.approx(centre + half, abs=1e-12)
    assert s.confidence == 0.95


def test_percentiles_and_rank_correlations():
    peak = np.linspace(0.0, 10.0, 101)  # percentiles are known: p5 0.5, median 5, p95 9.5
    rng = np.random.default_rng(1)
    params = {"noise": rng.normal(size=101), "driver": np.exp(peak / 3),  # monotone in peak
              "anti": -peak**3, "fixed": np.ones(101)}
    s = summarize(_synthetic(peak, params))
    assert s.peak_percentiles_deg == pytest.approx({5: 0.5, 50: 5.0, 95: 9.5}, abs=1e-12)
    order = [c.field for c in s.correlations]
    assert set(order[:2]) == {"driver", "anti"} and order[2] == "noise" and order[3] == "fixed"
    rho = {c.field: c.rho for c in s.correlations}
    assert rho["driver"] == pytest.approx(1.0) and rho["anti"] == pytest.approx(-1.0)
    assert abs(rho["noise"]) < 0.3 and math.isnan(rho["fixed"])
    assert s.most_influential in ("driver", "anti")


def test_run_metrics_on_lock_in(nitehawk):
    """Lock-in (rigid) grows past 5 deg: the exceedance time from a 200 Hz run agrees with a
    1 kHz run of the same flight to 2 ms, where the 1 kHz total angle reads 5 deg (0.02 deg);
    peak and exit are the trace's max and last value; the frequency is the 2 s reading."""
    sc = load_scenario("lock-in").with_overrides({"rigid": True, "duration_s": 6.0,
                                                  "rate_hz": 200.0,
                                                  "bent_payload_law": "constant"})
    run = simulate(sc, vehicle=nitehawk)
    m = run_metrics(run)
    fine = simulate(sc.with_overrides({"rate_hz": 1000.0}), vehicle=nitehawk).observation
    a = run.observation.total_angle_deg
    assert m.peak_angle_deg == a.max() and m.exit_angle_deg == a[-1] > 5.0
    assert 0.0 < m.exceed_time_s < 6.0
    t_fine = fine.t_s[np.argmax(fine.total_angle_deg > 5.0)]
    assert abs(m.exceed_time_s - t_fine) < 2e-3
    assert np.interp(m.exceed_time_s, fine.t_s, fine.total_angle_deg) == pytest.approx(5, abs=0.02)
    assert np.all(a[run.t_s < m.exceed_time_s] <= 5.0)
    assert m.yaw_frequency_hz == oscillation_frequency_hz(run.t_s, run.observation.yaw_rad, 2.0)
    short = run_metrics(simulate(sc.with_overrides({"duration_s": 1.0}), vehicle=nitehawk))
    assert math.isnan(short.yaw_frequency_hz) and math.isnan(short.exceed_time_s)


def test_make_spec_rejects_bad_counts_and_seeds():
    """The API's own checks (the CLI's argparse types catch these first): one-line errors
    naming the flag."""
    from sim.errors import InputError

    base = load_scenario("case5")
    for n in (0, -3):
        with pytest.raises(InputError, match=r"^--n: expected a number of runs > 0"):
            make_spec(base, [], n, 0, "case5")
    with pytest.raises(InputError, match=r"^--seed: expected an integer >= 0"):
        make_spec(base, [], 4, -1, "case5")
    with pytest.raises(InputError, match=r"^--vary: unknown scenario field 'bogus'"):
        make_spec(base, ["bogus=normal(1, 1)"], 4, 0, "case5")


def test_correlated_draws_follow_the_copula():
    """--correlate A,B=RHO: the latent normals have correlation RHO, so two normal fields
    have Pearson RHO (5-sigma bound, sd of r about (1 - RHO^2)/sqrt(n)); a lognormal field
    keeps its marginal; uncorrelated specs draw exactly as before (same values)."""
    n, rho = 3000, 0.8
    vary = ["restoring_scale=normal(1, 0.1)", "damping_scale=normal(1, 0.2)",
            "joint_stiffness_scale=lognormal(0, 0.5)"]
    base = load_scenario("case5")
    spec = make_spec(base, vary, n, 0, "case5", ["restoring_scale,damping_scale=0.8",
                                                 "damping_scale,joint_stiffness_scale=-0.5"])
    d = [draw(spec, i) for i in range(n)]
    x = np.array([r["restoring_scale"] for r in d])
    y = np.array([r["damping_scale"] for r in d])
    w = np.log([r["joint_stiffness_scale"] for r in d])
    assert abs(np.corrcoef(x, y)[0, 1] - rho) < 5 * (1 - rho**2) / math.sqrt(n)
    assert abs(np.corrcoef(y, w)[0, 1] + 0.5) < 5 * (1 - 0.25) / math.sqrt(n)
    assert abs(x.std() - 0.1) < 5 * 0.1 / math.sqrt(2 * n) and abs(w.std() - 0.5) < 0.05
    assert spec.definition()["correlate"] == ["restoring_scale,damping_scale=0.8",
                                              "damping_scale,joint_stiffness_scale=-0.5"]
    plain = make_spec(base, vary, n, 0, "case5")
    assert "correlate" not in plain.definition()
    rng = np.random.default_rng(np.random.SeedSequence([0, 7]))
    assert draw(plain, 7)["restoring_scale"] == rng.normal(1, 0.1)
    from sim.errors import InputError

    for bad, needle in ((["restoring_scale,bogus=0.5"], "field 'bogus' is not varied"),
                        (["restoring_scale,damping_scale=1.5"], "expected -1 < rho < 1"),
                        (["restoring_scale=0.5"], "expected FIELD_A,FIELD_B=RHO"),
                        (["restoring_scale,damping_scale=0.9",
                          "damping_scale,joint_stiffness_scale=0.9",
                          "restoring_scale,joint_stiffness_scale=-0.9"], "not positive definite")):
        with pytest.raises(InputError, match=needle):
            make_spec(base, vary, n, 0, "case5", bad)


# ---------------------------------------------------------------------------------------
# The fast path (sim.dispersion.fast_metrics) against the single-run path
#
# Reference: sim.integrate.integrate(build_model(vehicle, scenario), duration, 200 Hz) and
# run_metrics of it, run by run, for the same draws. Tolerances: the fast path's own error
# (coarse Magnus steps after burnout, Hermite output between them) measured at most
# 4e-5 deg, 1e-5 s and 4e-6 Hz over normal, lock-in, case1, case2, case4, case5 and
# rigid-normal sweeps (docs/sweep.md); these bounds leave a factor of 2.5 or more.
FAST_ANGLE_TOL_DEG = 1e-4
FAST_TIME_TOL_S = 1e-4
FAST_FREQ_TOL_HZ = 1e-5


def _assert_metrics_close(fast, ref):
    for name in METRIC_NAMES:
        a, b = getattr(fast, name), getattr(ref, name)
        if math.isnan(b):
            assert math.isnan(a), name
            continue
        tol = {"peak_angle_deg": FAST_ANGLE_TOL_DEG, "exit_angle_deg": FAST_ANGLE_TOL_DEG,
               "peak_time_s": 1e-9, "exceed_time_s": FAST_TIME_TOL_S,
               "yaw_frequency_hz": FAST_FREQ_TOL_HZ}[name]
        assert abs(a - b) <= tol, (name, a, b)


NORMAL_VARY = ["restoring_scale=normal(1, 0.05)", "damping_scale=normal(1, 0.1)",
               "roll_rate_scale=normal(1, 0.05)", "pitch_rate_rad_s=normal(0.882, 0.1)",
               "yaw_rad=normal(0.035, 0.005)"]


def test_fast_path_matches_single_runs_on_the_elastic_normal_sweep(nitehawk):
    """The benchmark's sweep (elastic `normal`, scales and initial state dispersed), 10 s:
    the affine path is taken, the plan reduces to the rigid states at the end of the
    thrust (0.94 s: sample 188) with coarse steps after it, and every run's metrics match
    the single-run path's within the tolerances above."""
    spec = _spec("normal", NORMAL_VARY, 4, duration=10.0, seed=5)
    scenarios = [run_scenario(spec, i) for i in range(spec.n)]
    n = 2000
    t = np.arange(n + 1) * (1.0 / 200.0)
    nodes = _gauss_times(t[:-1], np.full(n, 1.0 / 200.0))
    affine = _affine_batch(spec, nitehawk, scenarios, nodes)
    assert affine is not None
    plan = affine[2]
    assert plan.split == 188 and plan.coarse >= 2
    fast = fast_metrics(spec, nitehawk, scenarios)
    for sc, mt in zip(scenarios, fast, strict=True):
        ref = run_metrics(integrate(build_model(nitehawk, sc), 10.0, 200.0))
        _assert_metrics_close(mt, ref)


@pytest.mark.parametrize(("name", "varies", "affine"), [
    ("lock-in", ["damping_scale=normal(1, 0.1)", "yaw_rad=normal(0.035, 0.01)"], True),
    # The bent payload's moment turns with the roll angle, cos(roll_rate_scale * ...), and
    # the resonant roll rate is sqrt(restoring_scale k / ...): not affine, so the check on
    # the chunk's own runs must refuse the affine model and build one model per run.
    ("lock-in", ["roll_rate_scale=normal(1, 0.05)", "damping_scale=normal(1, 0.1)"], False),
    ("lock-in", ["restoring_scale=normal(1, 0.05)"], False),
    ("case2", ["bent_payload=[true, false]", "restoring_scale=normal(1, 0.05)"], False),
    ("case5", ["joint_stiffness_scale=lognormal(0, 0.5)"], False),
])
def test_fast_path_matches_single_runs_elsewhere(nitehawk, name, varies, affine):
    """Growing (lock-in exceeds 5 deg), body-fixed moments, loose-joint modes: the fast path
    on either coefficient route against the single-run path, within the tolerances above."""
    spec = _spec(name, varies, 3, duration=6.0, seed=2)
    scenarios = [run_scenario(spec, i) for i in range(spec.n)]
    n = 1200
    t = np.arange(n + 1) * (1.0 / 200.0)
    nodes = _gauss_times(t[:-1], np.full(n, 1.0 / 200.0))
    assert (_affine_batch(spec, nitehawk, scenarios, nodes) is not None) == affine
    res = run_chunk(spec, nitehawk, range(spec.n))
    for k, sc in enumerate(scenarios):
        ref = run_metrics(integrate(build_model(nitehawk, sc), 6.0, 200.0))
        fast = type(ref)(*(float(getattr(res, m)[k]) for m in METRIC_NAMES))
        _assert_metrics_close(fast, ref)
    if name == "lock-in" and affine:  # the growing case: every run crosses the spec
        assert np.all(res.peak_angle_deg > 5.0) and np.all(np.isfinite(res.exceed_time_s))


def test_fast_initial_states_equal_the_models(nitehawk):
    """The batched static modal start equals AttitudeModel.initial_state of each run's own
    model (1e-12 of the largest component: only the solve's rounding differs)."""
    spec = _spec("case5", ["restoring_scale=normal(1, 0.1)", "yaw_rad=normal(0.035, 0.01)",
                           "thrust_misalignment_rad=normal(0, 0.002)"], 5, duration=1.0)
    scenarios = [run_scenario(spec, i) for i in range(spec.n)]
    models = tuple(build_model(nitehawk, spec.base.with_overrides({f: v}))
                   for f, v in (("restoring_scale", 1.2), ("thrust_misalignment_rad", 0.01)))
    base = build_model(nitehawk, spec.base)
    theta = np.array([[sc.restoring_scale - 1.0, sc.thrust_misalignment_rad]
                      for sc in scenarios])
    coeffs = AffineCoefficients((base, *models), np.array([0.2, 0.01]), theta)
    x0 = _initial_states(coeffs.models, scenarios, coeffs)
    for k, sc in enumerate(scenarios):
        ref = build_model(nitehawk, sc).initial_state()
        assert np.max(np.abs(x0[k] - ref)) <= 1e-12 * np.max(np.abs(ref))
        assert np.any(ref[base.layout.modal] != 0)  # the static start is exercised


def test_expm_action_equals_scipy_expm():
    """The batched Taylor action exp(Y) v against scipy.linalg.expm(Y) @ v, for norms from
    0.1 to 12 (several pieces): 1e-13 relative to |v| (unit-norm v, near-rotation Y)."""
    from scipy.linalg import expm

    rng = np.random.default_rng(7)
    for norm in (0.1, 1.0, 4.0, 12.0):
        S = rng.normal(size=(13, 13, 6))
        Y = (S - S.transpose(1, 0, 2)) + 0.05 * rng.normal(size=(13, 13, 6))
        Y *= norm / np.max(np.sum(np.abs(Y), axis=0))
        v = rng.normal(size=(13, 6))
        v /= np.linalg.norm(v, axis=0)
        got = _expm_action(Y, v, float(np.max(np.sum(np.abs(Y), axis=0))))
        for r in range(6):
            ref = expm(Y[:, :, r]) @ v[:, r]
            assert np.max(np.abs(got[:, r] - ref)) <= 1e-13 * max(1.0, np.max(np.abs(ref)))


def test_plan_keeps_the_full_state_when_the_modes_load_the_body(nitehawk):
    """With aeroelastic = full the elastic incidence loads the rigid rows for the whole
    flight: the plan never reduces (split at the last sample), and a rigid vehicle reduces
    from the start."""
    n = 400
    t = np.arange(n + 1) * (1.0 / 200.0)
    nodes = _gauss_times(t[:-1], np.full(n, 1.0 / 200.0))
    full = build_model(nitehawk, load_scenario("normal").with_overrides({"aeroelastic": "full"}))
    assert make_fast_plan(full.layout, 2.0, 200.0, [full.augmented_matrices(nodes)]).split == n
    rigid = build_model(nitehawk, load_scenario("rigid-normal"))
    assert make_fast_plan(rigid.layout, 2.0, 200.0, [rigid.augmented_matrices(nodes)]).split == 0

"""The sweep's fast path (sweep.fast, sweep.coefficients) against the single-run path,
and the pieces of sim.integrate it uses (the exponential's action, the static start)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from sweep_cases import sweep_of

from sim.integrate import expm_action, gauss_times, integrate
from sim.model import build_model
from sim.scenario import load_scenario
from sweep.chunk import run_chunk
from sweep.coefficients import AffineCoefficients
from sweep.fast import ProbeCache, _affine_batch, _initial_states, fast_metrics, make_fast_plan
from sweep.metrics import METRIC_NAMES, run_metrics
from sweep.spec import run_scenario

# ---------------------------------------------------------------------------------------
# The fast path (sweep.fast.fast_metrics) against the single-run path
#
# Reference: sim.integrate.integrate(build_model(vehicle, scenario), duration, 200 Hz) and
# run_metrics of it, run by run, for the same draws. Tolerances: the fast path's own error
# (coarse Magnus steps after burnout, Hermite output between them) measured at most
# 4e-5 deg, 1e-5 s and 4e-6 Hz over normal, lock-in, case1, case2, case4, case5 and
# rigid-normal sweeps (docs/sweep.md); these bounds leave a factor of 2.5 or more.
FAST_ANGLE_TOL_DEG = 1e-4
FAST_TIME_TOL_S = 1e-4
FAST_FREQ_TOL_HZ = 1e-5
# The exo cone (sim.coning on the fast path's rates: at the coarse nodes exact, between
# them the derivative of the Hermite interpolant): measured at most 2.2e-5 deg on the cone
# and the 6 s extrapolation, 1.5e-6 /s on the growth rate over 30 s case5, normal and
# lock-in sweeps (tests/test_sweep_cone.py); the bounds leave a factor of 4 or more.
FAST_CONE_TOL_DEG = 1e-4
FAST_GROWTH_TOL_PER_S = 1e-5


def _assert_metrics_close(fast, ref):
    for name in METRIC_NAMES:
        a, b = getattr(fast, name), getattr(ref, name)
        if math.isnan(b):
            assert math.isnan(a), name
            continue
        tol = {"peak_angle_deg": FAST_ANGLE_TOL_DEG, "exit_angle_deg": FAST_ANGLE_TOL_DEG,
               "peak_time_s": 1e-9, "exceed_time_s": FAST_TIME_TOL_S,
               "yaw_frequency_hz": FAST_FREQ_TOL_HZ, "exo_cone_deg": FAST_CONE_TOL_DEG,
               "vacuum_reached": 0.0, "cone_growth_per_s": FAST_GROWTH_TOL_PER_S,
               "paper_extrapolation_deg": FAST_CONE_TOL_DEG}[name]
        assert abs(a - b) <= tol, (name, a, b)


NORMAL_VARY = ["restoring_scale=normal(1, 0.05)", "damping_scale=normal(1, 0.1)",
               "roll_rate_scale=normal(1, 0.05)", "pitch_rate_rad_s=normal(0.882, 0.1)",
               "yaw_rad=normal(0.035, 0.005)"]


@pytest.mark.slow
def test_fast_path_matches_single_runs_on_the_elastic_normal_sweep(nitehawk):
    """The benchmark's sweep (elastic `normal`, scales and initial state dispersed), 10 s:
    the affine path is taken, the plan reduces to the rigid states at the end of the
    thrust (0.94 s: sample 188) with coarse steps after it, and every run's metrics match
    the single-run path's within the tolerances above."""
    spec = sweep_of("normal", NORMAL_VARY, 4, duration=10.0, seed=5)
    scenarios = [run_scenario(spec, i) for i in range(spec.n)]
    n = 2000
    t = np.arange(n + 1) * (1.0 / 200.0)
    nodes = gauss_times(t[:-1], np.full(n, 1.0 / 200.0))
    affine = _affine_batch(spec, nitehawk, scenarios, nodes, ProbeCache())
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
@pytest.mark.slow
def test_fast_path_matches_single_runs_elsewhere(nitehawk, name, varies, affine):
    """Growing (lock-in exceeds 5 deg), body-fixed moments, loose-joint modes: the fast path
    on either coefficient route against the single-run path, within the tolerances above."""
    spec = sweep_of(name, varies, 3, duration=6.0, seed=2)
    scenarios = [run_scenario(spec, i) for i in range(spec.n)]
    n = 1200
    t = np.arange(n + 1) * (1.0 / 200.0)
    nodes = gauss_times(t[:-1], np.full(n, 1.0 / 200.0))
    assert (_affine_batch(spec, nitehawk, scenarios, nodes, ProbeCache()) is not None) == affine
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
    spec = sweep_of("case5", ["restoring_scale=normal(1, 0.1)", "yaw_rad=normal(0.035, 0.01)",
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
        got = expm_action(Y, v, float(np.max(np.sum(np.abs(Y), axis=0))))
        for r in range(6):
            ref = expm(Y[:, :, r]) @ v[:, r]
            assert np.max(np.abs(got[:, r] - ref)) <= 1e-13 * max(1.0, np.max(np.abs(ref)))


def test_plan_keeps_the_full_state_when_the_modes_load_the_body(nitehawk):
    """With aeroelastic = full the elastic incidence loads the rigid rows for the whole
    flight: the plan never reduces (split at the last sample), and a rigid vehicle reduces
    from the start."""
    n = 400
    t = np.arange(n + 1) * (1.0 / 200.0)
    nodes = gauss_times(t[:-1], np.full(n, 1.0 / 200.0))
    full = build_model(nitehawk, load_scenario("normal").with_overrides({"aeroelastic": "full"}))
    assert make_fast_plan(full.layout, 2.0, 200.0, [full.augmented_matrices(nodes)]).split == n
    rigid = build_model(nitehawk, load_scenario("rigid-normal"))
    assert make_fast_plan(rigid.layout, 2.0, 200.0, [rigid.augmented_matrices(nodes)]).split == 0


def test_probe_cache_is_reused_within_a_sweep_and_changes_nothing(nitehawk):
    """One ProbeCache across the chunks of a sweep: the second chunk finds the setup the
    first computed (the same object), and the metrics equal those of chunks that each
    build their own, exactly. Another sweep (other seed) does not reuse it."""
    spec = sweep_of("normal", ["restoring_scale=normal(1, 0.05)"], 6, duration=1.5, seed=1)
    cache = ProbeCache()
    shared = [run_chunk(spec, nitehawk, idx, cache=cache) for idx in ([0, 1, 2], [3, 4, 5])]
    [setup] = cache._last
    run_chunk(spec, nitehawk, [5], cache=cache)
    assert cache._last[0] is setup
    fresh = [run_chunk(spec, nitehawk, idx) for idx in ([0, 1, 2], [3, 4, 5])]
    for a, b in zip(shared, fresh, strict=True):
        for name in METRIC_NAMES:
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    other = sweep_of("normal", ["restoring_scale=normal(1, 0.05)"], 6, duration=1.5, seed=2)
    run_chunk(other, nitehawk, [0], cache=cache)
    assert cache._last[0] is not setup

"""Sweep definitions and draws (sweep.spec, sweep.distributions): parsing, seeded
draws against their distributions, the Gaussian copula, one-line errors."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats
from sweep_cases import sweep_of

from sim.errors import InputError
from sim.scenario import load_scenario
from sweep.chunk import run_chunk
from sweep.distributions import Bernoulli, Choice, LogNormal, Normal, Uniform, parse_distribution
from sweep.spec import Origins, draw, make_spec


def test_draws_do_not_depend_on_chunking(nitehawk):
    """Run i's parameters come from SeedSequence([seed, i]) alone: a subset of runs (a chunk,
    a resumed tail) draws exactly the values the whole sweep draws."""
    spec = sweep_of("case5", ["roll_rate_scale=normal(1, 0.05)", "bent_payload=bernoulli(0.5)"], 6,
                 duration=0.5, rigid=True)
    whole = run_chunk(spec, nitehawk, range(6))
    tail = run_chunk(spec, nitehawk, [3, 4, 5])
    for f in spec.varied_fields:
        np.testing.assert_array_equal(whole.params[f][3:], tail.params[f])
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, 4]))
    assert draw(spec, 4)["roll_rate_scale"] == rng.normal(1, 0.05)  # the documented recipe
    np.testing.assert_allclose(whole.peak_angle_deg[3:], tail.peak_angle_deg, rtol=1e-12)
    other = sweep_of("case5", ["roll_rate_scale=normal(1, 0.05)"], 6, duration=0.5, seed=4)
    assert draw(other, 0) != draw(spec, 0)["roll_rate_scale"]


def test_distributions_draw_what_they_say():
    """Sample statistics of 4000 draws against each distribution's own (5-sigma bounds)."""
    n = 4000
    spec = sweep_of("normal", ["restoring_scale=normal(1, 0.1)", "damping_scale=uniform(0.5, 1.5)",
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

def test_make_spec_rejects_bad_counts_and_seeds():
    """The API's own checks (the CLI's argparse types catch these first): one-line errors
    naming the input as the caller names it (here the CLI's flags)."""
    flags = Origins(n="--n", seed="--seed", vary="--vary")
    base = load_scenario("case5")
    for n in (0, -3):
        with pytest.raises(InputError, match=r"^--n: expected a number of runs > 0"):
            make_spec(base, [], n, 0, "case5", origins=flags)
    with pytest.raises(InputError, match=r"^--seed: expected an integer >= 0"):
        make_spec(base, [], 4, -1, "case5", origins=flags)
    with pytest.raises(InputError, match=r"^--vary: unknown scenario field 'bogus'"):
        make_spec(base, ["bogus=normal(1, 1)"], 4, 0, "case5", origins=flags)


def test_library_errors_name_fields_and_parameters_not_flags():
    """Without the CLI's names the errors carry the field and the parameter it came from
    (issue 16: the library knows nothing of the command line)."""
    base = load_scenario("case5")
    for args, needle in (((["x=normal(1, 1)"], 4, 0), r"^vary: unknown scenario field 'x'"),
                         (([], 0, 0), r"^n: expected a number of runs > 0"),
                         ((["duration_s=normal(6, 1)"], 4, 0), r"set it with duration_s$")):
        with pytest.raises(InputError, match=needle) as exc:
            make_spec(base, *args, "case5")
        assert "--" not in str(exc.value)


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
    for bad, needle in ((["restoring_scale,bogus=0.5"], "field 'bogus' is not varied"),
                        (["restoring_scale,damping_scale=1.5"], "expected -1 < rho < 1"),
                        (["restoring_scale=0.5"], "expected FIELD_A,FIELD_B=RHO"),
                        (["restoring_scale,damping_scale=0.9",
                          "damping_scale,joint_stiffness_scale=0.9",
                          "restoring_scale,joint_stiffness_scale=-0.9"], "not positive definite")):
        with pytest.raises(InputError, match=needle):
            make_spec(base, vary, n, 0, "case5", bad)




def test_uniform_copula_marginal_is_uniform():
    """A correlated uniform field keeps its marginal: Kolmogorov-Smirnov against
    uniform(0.5, 1.5) (scipy.stats.kstest, p > 0.001), and the rank correlation of two
    correlated uniforms is (6/pi) asin(rho/2) (Pearson's formula for the copula), within 5
    standard errors of Spearman's rho (about 1/sqrt(n))."""
    n, rho = 3000, 0.6
    base = load_scenario("case5")
    spec = make_spec(base, ["damping_scale=uniform(0.5, 1.5)",
                            "restoring_scale=uniform(0.9, 1.1)"], n, 1, "case5",
                     ["damping_scale,restoring_scale=0.6"])
    d = [draw(spec, i) for i in range(n)]
    u = np.array([r["damping_scale"] for r in d])
    v = np.array([r["restoring_scale"] for r in d])
    assert stats.kstest(u, stats.uniform(0.5, 1.0).cdf).pvalue > 1e-3
    expected = 6 / math.pi * math.asin(rho / 2)
    assert abs(stats.spearmanr(u, v).statistic - expected) < 5 / math.sqrt(n)


@pytest.mark.slow
def test_sweep_package_imports_sim_only():
    """The layering of issue 16: every module of `sweep` loads without telemetry, replay or
    burnout (checked in a fresh interpreter, whose sys.modules is this package's doing)."""
    import subprocess
    import sys

    code = ("import pkgutil, importlib, sys, sweep\n"
            "for m in pkgutil.iter_modules(sweep.__path__):\n"
            "    importlib.import_module('sweep.' + m.name)\n"
            "print(sorted({n.split('.')[0] for n in sys.modules} "
            "& {'telemetry', 'replay', 'burnout'}))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    assert res.stdout.strip() == "[]"

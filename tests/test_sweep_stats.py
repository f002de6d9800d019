"""Sweep statistics (sweep.stats): the Wilson interval against published and independent
values, the failed fraction, percentiles and rank correlations on synthetic results."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from sweep.metrics import SweepResults
from sweep.stats import summarize, wilson_interval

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


def _synthetic(cone: np.ndarray, params: dict[str, np.ndarray], *,
               peak: np.ndarray | None = None,
               reached: np.ndarray | None = None) -> SweepResults:
    """Results with the exo cone `cone` (deg); the peak angle 2.23 deg in every run unless
    given (the case5 initial-condition amplitude), every run in vacuum unless given."""
    n = cone.size
    peak = np.full(n, 2.23) if peak is None else peak
    ok = np.ones(n) if reached is None else reached.astype(float)
    return SweepResults(index=np.arange(n), params=params, peak_angle_deg=peak,
                        peak_time_s=np.zeros(n), exit_angle_deg=peak / 2,
                        exceed_time_s=np.full(n, np.nan), yaw_frequency_hz=np.full(n, np.nan),
                        exo_cone_deg=np.where(ok > 0, cone, np.nan), vacuum_reached=ok,
                        cone_growth_per_s=np.zeros(n), paper_extrapolation_deg=cone)


@pytest.mark.parametrize(("k", "n", "confidence"),
                         [(0, 64, 0.95), (30, 120, 0.95), (35, 64, 0.95), (1, 3, 0.9),
                          (64, 64, 0.99), (250, 1000, 0.95)])
def test_wilson_interval_against_scipy_binomtest(k, n, confidence):
    """scipy.stats.binomtest(k, n).proportion_ci(method="wilson"), an independent
    implementation of the same interval, to 1e-12."""
    ref = stats.binomtest(k, n).proportion_ci(confidence_level=confidence, method="wilson")
    lo, hi = wilson_interval(k, n, confidence)
    assert lo == pytest.approx(ref.low, abs=1e-12)
    assert hi == pytest.approx(ref.high, abs=1e-12)


def test_fraction_above_spec_and_interval_on_a_known_case():
    """120 synthetic runs whose exo cone is above 5 deg in 30 (25 %, the paper's figure),
    exactly 5 deg in 10 (not above), the peak angle 2.23 deg in all (so a fraction of the
    peak would be 0): fraction 0.25, and the interval scipy's binomtest gives for 30 of
    120."""
    rng = np.random.default_rng(0)
    cone = np.concatenate([rng.uniform(10, 30, 30), np.full(10, 5.0), rng.uniform(1, 4.9, 80)])
    rng.shuffle(cone)
    s = summarize(_synthetic(cone, {}))
    assert (s.n, s.n_reached, s.n_fail, s.fraction_fail) == (120, 120, 30, 0.25)
    assert s.n_peak_fail == 0
    ref = stats.binomtest(30, 120).proportion_ci(method="wilson")
    assert (s.ci_low, s.ci_high) == pytest.approx((ref.low, ref.high), abs=1e-12)
    assert s.confidence == 0.95


def test_runs_that_did_not_reach_vacuum_are_excluded_not_passed():
    """40 runs, 10 above 5 deg, 20 within; 10 more never reached vacuum (NaN cone): the
    fraction is 10 of the 30 that reached it, and the interval binomtest's for 10 of 30
    (counting the 10 as passes would give 10 of 40)."""
    cone = np.concatenate([np.full(10, 8.0), np.full(20, 1.0), np.full(10, 99.0)])
    reached = np.concatenate([np.ones(30), np.zeros(10)])
    s = summarize(_synthetic(cone, {}, reached=reached))
    assert (s.n, s.n_reached, s.n_fail) == (40, 30, 10)
    assert s.fraction_fail == pytest.approx(1 / 3, abs=1e-15)
    ref = stats.binomtest(10, 30).proportion_ci(method="wilson")
    assert (s.ci_low, s.ci_high) == pytest.approx((ref.low, ref.high), abs=1e-12)
    assert s.max_cone_deg == 8.0


def test_percentiles_and_rank_correlations():
    """Percentiles of the exo cone and of the peak angle are known (p5 0.5, median 5,
    p95 9.5 of 0..10 in 101 steps); the rank correlations are with the exo cone."""
    peak = np.linspace(0.0, 10.0, 101)
    rng = np.random.default_rng(1)
    params = {"noise": rng.normal(size=101), "driver": np.exp(peak / 3),  # monotone in peak
              "anti": -peak**3, "fixed": np.ones(101)}
    s = summarize(_synthetic(peak, params, peak=peak[::-1].copy()))
    assert s.cone_percentiles_deg == pytest.approx({5: 0.5, 50: 5.0, 95: 9.5}, abs=1e-12)
    assert s.peak_percentiles_deg == pytest.approx({5: 0.5, 50: 5.0, 95: 9.5}, abs=1e-12)
    order = [c.field for c in s.correlations]
    assert set(order[:2]) == {"driver", "anti"} and order[2] == "noise" and order[3] == "fixed"
    rho = {c.field: c.rho for c in s.correlations}
    assert rho["driver"] == pytest.approx(1.0) and rho["anti"] == pytest.approx(-1.0)
    assert abs(rho["noise"]) < 0.3 and math.isnan(rho["fixed"])
    assert s.most_influential in ("driver", "anti")


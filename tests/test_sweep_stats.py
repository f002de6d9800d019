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


def _synthetic(peak: np.ndarray, params: dict[str, np.ndarray]) -> SweepResults:
    n = peak.size
    return SweepResults(index=np.arange(n), params=params, peak_angle_deg=peak,
                        peak_time_s=np.zeros(n), exit_angle_deg=peak / 2,
                        exceed_time_s=np.full(n, np.nan), yaw_frequency_hz=np.full(n, np.nan))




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
    """120 synthetic runs, 30 above 5 deg (25 %, the paper's figure), 10 exactly at 5 deg
    (not above): fraction 0.25, and the interval scipy's binomtest gives for 30 of 120."""
    rng = np.random.default_rng(0)
    peak = np.concatenate([rng.uniform(10, 30, 30), np.full(10, 5.0), rng.uniform(1, 4.9, 80)])
    rng.shuffle(peak)
    s = summarize(_synthetic(peak, {}))
    assert (s.n, s.n_fail, s.fraction_fail) == (120, 30, 0.25)
    ref = stats.binomtest(30, 120).proportion_ci(method="wilson")
    assert (s.ci_low, s.ci_high) == pytest.approx((ref.low, ref.high), abs=1e-12)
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


"""Summary statistics of a sweep: the fraction of runs whose exo-atmospheric cone exceeds
the specification, with its Wilson interval, over the runs that reached vacuum (the
others are counted apart, never as passes); percentiles of the exo cone, the peak and
exit angles; rank correlations of the varied fields with the exo cone."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from sweep.metrics import SPEC_LIMIT_DEG, SweepResults

Array = NDArray[np.float64]


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (Wilson, JASA 22 (1927) 209-212).

    (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n), p = successes/n, z the
    two-sided normal quantile of `confidence`. Unlike p -+ z sqrt(p(1-p)/n) it stays in
    [0, 1] and does not collapse to zero width at 0 or n successes.
    """
    if n <= 0:
        return (math.nan, math.nan)
    z = float(stats.norm.ppf(0.5 + confidence / 2.0))
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class Correlation:
    """Spearman rank correlation of one varied field with the exo cone (the peak angle when
    fewer than 3 runs reached vacuum: `Summary.correlated_with`; NaN if constant)."""

    field: str
    rho: float
    p_value: float


@dataclass(frozen=True)
class Summary:
    """Sweep statistics. Fractions in [0, 1], angles in deg."""

    n: int  # runs in the sweep
    n_reached: int  # runs that reached vacuum: the fraction's denominator
    n_fail: int  # of those, runs whose exo cone exceeds spec_deg
    n_peak_fail: int  # runs whose peak total angle exceeds spec_deg (all n runs)
    spec_deg: float
    fraction_fail: float
    ci_low: float
    ci_high: float
    confidence: float
    cone_percentiles_deg: dict[int, float]  # 5th, 50th, 95th percentile of the exo cone
    max_cone_deg: float
    peak_percentiles_deg: dict[int, float]  # 5th, 50th, 95th percentile of the peak angle
    exit_percentiles_deg: dict[int, float]
    max_peak_deg: float
    correlations: tuple[Correlation, ...]  # by decreasing |rho|
    correlated_with: str = "exo cone"  # or "peak angle" when fewer than 3 runs reached vacuum

    @property
    def most_influential(self) -> str | None:
        """The varied field whose rank correlation with the exo cone (or the peak angle,
        `correlated_with`) is largest."""
        finite = [c for c in self.correlations if math.isfinite(c.rho)]
        return finite[0].field if finite else None


PERCENTILES = (5, 50, 95)


def summarize(results: SweepResults, spec_deg: float = SPEC_LIMIT_DEG,
              confidence: float = 0.95) -> Summary:
    """Fraction of the runs that reached vacuum whose exo cone exceeds `spec_deg`, with
    its Wilson interval; percentiles; rank correlations with the exo cone."""
    peak = results.peak_angle_deg
    n = int(peak.size)
    reached = results.vacuum_reached > 0.5
    cone = results.exo_cone_deg[reached]
    n_reached = int(cone.size)
    n_fail = int(np.count_nonzero(cone > spec_deg))
    lo, hi = wilson_interval(n_fail, n_reached, confidence)

    def pct(x: Array) -> dict[int, float]:
        return {q: (float(np.percentile(x, q)) if x.size else math.nan) for q in PERCENTILES}

    # With the exo cone of fewer than 3 runs there is no rank correlation to speak of: the
    # peak angle of every run then, named as such (`correlated_with`).
    use_cone = n_reached >= 3
    target, rows = (cone, reached) if use_cone else (peak, np.ones(n, dtype=bool))
    corr = []
    for name, values in results.params.items():
        v = values[rows]
        if target.size < 3 or np.ptp(v) == 0 or np.ptp(target) == 0:
            corr.append(Correlation(name, math.nan, math.nan))
            continue
        res = stats.spearmanr(v, target)
        corr.append(Correlation(name, float(res.statistic), float(res.pvalue)))
    corr.sort(key=lambda c: -abs(c.rho) if math.isfinite(c.rho) else 1.0)
    return Summary(
        n=n, n_reached=n_reached, n_fail=n_fail,
        n_peak_fail=int(np.count_nonzero(peak > spec_deg)), spec_deg=spec_deg,
        fraction_fail=n_fail / n_reached if n_reached else math.nan,
        ci_low=lo, ci_high=hi, confidence=confidence,
        cone_percentiles_deg=pct(cone),
        max_cone_deg=float(np.max(cone)) if n_reached else math.nan,
        peak_percentiles_deg=pct(peak), exit_percentiles_deg=pct(results.exit_angle_deg),
        max_peak_deg=float(np.max(peak)) if n else math.nan,
        correlations=tuple(corr),
        correlated_with="exo cone" if use_cone else "peak angle",
    )

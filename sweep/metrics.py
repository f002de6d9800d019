"""Per-run metrics of a sweep and the columnar results of many runs.

Per-run metrics (angles in deg, times in s, frequency in Hz; `RunMetrics`):

- ``peak_angle_deg``: the largest total angle sqrt(r2^2 + r3^2) over the run (the coning
  angle), and ``peak_time_s`` when it occurs;
- ``exit_angle_deg``: the total angle at the last sample, t = `duration_s` (the
  scenario's 6 s, when f1 has fallen to a few per cent of its burnout value, or the
  sweep's default `vacuum_duration_s`, past vacuum);
- ``exceed_time_s``: the first time the total angle exceeds the 5 deg specification,
  linearly interpolated between samples (NaN if it never does). The total angle is the
  envelope of the pitch and yaw oscillations (their vector magnitude), so no separate
  envelope filter is needed;
- ``yaw_frequency_hz``: `sim.analysis.oscillation_frequency_hz` of the yaw angle at 2 s
  (zero crossings in a 1 s window), the figure the paper quotes (2.5 Hz rigid); NaN when
  the run is shorter than 2.5 s;
- ``exo_cone_deg``, ``vacuum_reached`` (1/0), ``cone_growth_per_s``,
  ``paper_extrapolation_deg``: `sim.coning.exo_cone` of the run (the exo-atmospheric cone
  half-angle atan(I w_t / (Ixx p)) at the end of the run once the restoring and damping
  moments are below 1e-4 of their burnout values, its growth rate d ln(theta)/dt, and the
  paper's angular-momentum extrapolation from the 6 s state). When the run ends before
  vacuum, ``vacuum_reached`` is 0 and the cone and its growth are NaN.

A run *fails* the specification when its exo cone exceeds 5 deg: the +-5 deg
specification is about the cone after exit (the paper's Cases 5-7). The peak total angle
is the initial-condition amplitude in the first tenth of a second for the paper's
scenarios and stays a reported column. Runs that did not reach vacuum are counted apart
(`sweep.stats.summarize`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from sim.analysis import oscillation_frequency_hz
from sim.coning import ExoCone, exo_cone, exo_cone_of, predict_vacuum_s
from sim.integrate import AttitudeSolution
from sim.model import AttitudeModel

Array = NDArray[np.float64]

SPEC_LIMIT_DEG = 5.0  # Nitehawk 9 flight specification: coning within +-5 deg (paper)
FREQUENCY_TIME_S = 2.0  # where the paper quotes the pitch frequency (2.5 Hz at 2 s)
METRIC_NAMES = ("peak_angle_deg", "peak_time_s", "exit_angle_deg", "exceed_time_s",
                "yaw_frequency_hz", "exo_cone_deg", "vacuum_reached", "cone_growth_per_s",
                "paper_extrapolation_deg")
VACUUM_MARGIN_S = 5.0  # run this long past vacuum: the cone's growth is fitted over it
_NO_CONE = ExoCone(False, math.nan, math.nan, math.nan, math.nan, math.nan, math.nan)


@dataclass(frozen=True)
class RunMetrics:
    """The per-run outputs (see the module docstring for the definitions)."""

    peak_angle_deg: float
    peak_time_s: float
    exit_angle_deg: float
    exceed_time_s: float
    yaw_frequency_hz: float
    exo_cone_deg: float
    vacuum_reached: float  # 1.0 or 0.0 (a float column like the others)
    cone_growth_per_s: float
    paper_extrapolation_deg: float


def vacuum_duration_s(model: AttitudeModel) -> float:
    """A run duration (s) that reaches vacuum for `model`: `sim.coning.predict_vacuum_s`
    of its restoring and damping curves plus VACUUM_MARGIN_S, rounded up to whole
    seconds; NaN when the curves do not fall that far within the predictor's horizon."""
    tv = predict_vacuum_s(lambda t: model.coefficients(t).stiffness_n_m_rad,
                          lambda t: model.coefficients(t).damping_n_m_s_rad)
    return math.nan if math.isnan(tv) else float(math.ceil(tv + VACUUM_MARGIN_S))


def run_metrics(run: AttitudeSolution, spec_deg: float = SPEC_LIMIT_DEG) -> RunMetrics:
    """Metrics of one run: peak, exit angle (deg), first time above `spec_deg` (s), yaw Hz,
    and the exo cone (`sim.coning.exo_cone_of` of its observation)."""
    obs = run.observation
    veh = run.model.vehicle
    return _metrics(obs.t_s, obs.total_angle_deg, obs.yaw_rad, spec_deg,
                    exo_cone_of(obs, veh.ixx_kg_m2, veh.iyy_kg_m2))


def _metrics(t: Array, a: Array, yaw: Array, spec_deg: float, cone: ExoCone) -> RunMetrics:
    """The metrics from the total angle `a` (deg) and yaw (rad) on the times `t` (s), and
    the run's exo cone."""
    i_peak = int(np.argmax(a))
    above = np.nonzero(a > spec_deg)[0]
    if above.size == 0:
        exceed = math.nan
    elif above[0] == 0:
        exceed = float(t[0])
    else:
        i = int(above[0])
        frac = (spec_deg - a[i - 1]) / (a[i] - a[i - 1])
        exceed = float(t[i - 1] + frac * (t[i] - t[i - 1]))
    freq = (oscillation_frequency_hz(t, yaw, FREQUENCY_TIME_S)
            if t[-1] >= FREQUENCY_TIME_S + 0.5 else math.nan)
    return RunMetrics(float(a[i_peak]), float(t[i_peak]), float(a[-1]), exceed, freq,
                      cone.cone_deg, float(cone.reached), cone.growth_per_s,
                      cone.paper_extrapolation_deg)


@dataclass(frozen=True)
class ConeInputs:
    """What `sim.coning.exo_cone` needs of R runs besides their rates, on the output grid
    (n,): roll rate (rad/s), restoring and damping coefficients (N m/rad, N m s/rad), each
    (R, n); the vehicle's polar and transverse inertia (kg m^2)."""

    roll_rate_rad_s: Array
    stiffness_n_m_rad: Array
    damping_n_m_s_rad: Array
    ixx_kg_m2: float
    itrans_kg_m2: float


def metrics_from_angles(t_s: Array, pitch_rad: Array, yaw_rad: Array,
                        spec_deg: float = SPEC_LIMIT_DEG, *,
                        rates_rad_s: tuple[Array, Array] | None = None,
                        cone: ConeInputs | None = None) -> list[RunMetrics]:
    """`run_metrics` of every run from its pitch and yaw (rad) on the times `t_s` (s):
    the same definitions, on (R, n) arrays. The exo cone needs the pitch and yaw rates
    (`rates_rad_s`, non-rolling frame, (R, n) each) and `cone`; without them its columns
    are NaN and `vacuum_reached` 0."""
    a = np.degrees(np.hypot(pitch_rad, yaw_rad))
    out = []
    for r in range(a.shape[0]):
        ec = _NO_CONE
        if rates_rad_s is not None and cone is not None:
            ec = exo_cone(t_s, rates_rad_s[0][r], rates_rad_s[1][r], cone.roll_rate_rad_s[r],
                          cone.stiffness_n_m_rad[r], cone.damping_n_m_s_rad[r],
                          cone.ixx_kg_m2, cone.itrans_kg_m2)
        out.append(_metrics(t_s, a[r], yaw_rad[r], spec_deg, ec))
    return out



@dataclass(frozen=True)
class SweepResults:
    """Results of some runs of a sweep, columnar: run indices, drawn values, metrics.

    `params` maps each varied field to its drawn values as float64 (bools as 0/1);
    `extra` the metrics beyond METRIC_NAMES of sweeps that have them (the trajectory's,
    `sweep.trajectory`), as float64 columns after the others.
    """

    index: NDArray[np.int64]
    params: dict[str, Array]
    peak_angle_deg: Array
    peak_time_s: Array
    exit_angle_deg: Array
    exceed_time_s: Array
    yaw_frequency_hz: Array
    exo_cone_deg: Array
    vacuum_reached: Array
    cone_growth_per_s: Array
    paper_extrapolation_deg: Array
    extra: dict[str, Array] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.index.size)

    @staticmethod
    def from_runs(index: NDArray[np.int64], params: dict[str, Array],
                  runs: Sequence[RunMetrics], extra: dict[str, Array] | None = None,
                  ) -> SweepResults:
        """The results of runs `index` from their drawn values and per-run metrics."""
        def col(name: str) -> Array:
            return np.array([getattr(mt, name) for mt in runs], dtype=float)

        return SweepResults(
            index=np.asarray(index, dtype=np.int64), params=params,
            peak_angle_deg=col("peak_angle_deg"), peak_time_s=col("peak_time_s"),
            exit_angle_deg=col("exit_angle_deg"), exceed_time_s=col("exceed_time_s"),
            yaw_frequency_hz=col("yaw_frequency_hz"), exo_cone_deg=col("exo_cone_deg"),
            vacuum_reached=col("vacuum_reached"), cone_growth_per_s=col("cone_growth_per_s"),
            paper_extrapolation_deg=col("paper_extrapolation_deg"), extra=dict(extra or {}))

    def columns(self) -> dict[str, np.ndarray]:
        """Column name -> array: ``run``, the varied fields, then the metrics."""
        out: dict[str, np.ndarray] = {"run": self.index}
        out.update(self.params)
        out.update({name: getattr(self, name) for name in METRIC_NAMES})
        out.update(self.extra)
        return out

    @staticmethod
    def from_columns(cols: dict[str, np.ndarray], param_fields: Sequence[str],
                     extra_metrics: Sequence[str] = ()) -> SweepResults:
        return SweepResults(
            index=np.asarray(cols["run"], dtype=np.int64),
            params={f: np.asarray(cols[f], dtype=float) for f in param_fields},
            **{name: np.asarray(cols[name], dtype=float) for name in METRIC_NAMES},
            extra={name: np.asarray(cols[name], dtype=float) for name in extra_metrics},
        )

    @staticmethod
    def concat(parts: Sequence[SweepResults], param_fields: Sequence[str],
               extra_metrics: Sequence[str] = ()) -> SweepResults:
        """All `parts` in one, sorted by run index (duplicates: the first part wins)."""
        if not parts:
            return SweepResults.from_columns(
                {"run": np.zeros(0, np.int64), **{f: np.zeros(0) for f in param_fields},
                 **{k: np.zeros(0) for k in (*METRIC_NAMES, *extra_metrics)}}, param_fields,
                extra_metrics)
        cols = {k: np.concatenate([p.columns()[k] for p in parts])
                for k in parts[0].columns()}
        _, first = np.unique(cols["run"], return_index=True)  # sorted unique indices
        return SweepResults.from_columns({k: v[first] for k, v in cols.items()}, param_fields,
                                         extra_metrics)


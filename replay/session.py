"""One comparison of recorded flights with a simulation: align, resample, measure.

`compare_flight` takes one recorded trace (as read) and the simulated one, and returns
a `Flight`: its alignment, both traces on the compared time base (the simulation's,
t = 0 at its start, which is burnout for `burnout simulate` runs), the metrics and every
warning. Several recordings are compared one by one against the same simulation, each
aligned on its own (the same event in each: its burnout, or the cross-correlation
peak), so they overlay on one time axis. An envelope band (`replay.band`) adds the
fraction of time each recording spends outside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from replay.align import Alignment, align_auto, align_event, common_time_base, resample
from replay.common import GYRO, warnings_of
from replay.flight_compare import (
    FlightMetrics,
    compare_channels,
    flight_channels,
    recorded_span,
    simulated_channels,
)
from replay.metrics import Metrics, compare, exo_cone_reading
from sim.errors import InputError
from telemetry.trace import Trace

Array = NDArray[np.float64]
LOW_CONFIDENCE = 0.3  # below this the correlation peak is hardly above chance for noisy logs


@dataclass(frozen=True)
class Band:
    """The 5-95 % band of simulated gyro traces (rad/s) on `t_s` (s), per axis."""

    t_s: Array
    lo: dict[str, Array]
    hi: dict[str, Array]
    median: dict[str, Array]
    runs: int
    label: str


@dataclass(frozen=True)
class Flight:
    """One recording compared: `recorded`/`simulated` on `t_s` (simulation time base, s)."""

    label: str
    source: Trace                 # as read (own time base, relative to the log's start)
    alignment: Alignment
    t_s: Array
    recorded: Trace
    simulated: Trace | None
    metrics: Metrics
    warnings: tuple[str, ...] = ()
    outside_band: dict[str, float] = field(default_factory=dict)
    # A whole-flight simulation (replay.flight_compare): altitude, climb rate and axial
    # acceleration of each side, quantity -> (times on the simulation's base, values).
    flight_recorded: dict[str, tuple[Array, Array]] = field(default_factory=dict)
    flight_simulated: dict[str, tuple[Array, Array]] = field(default_factory=dict)
    flight_metrics: FlightMetrics | None = None


def parse_offset(text: str) -> float:
    """An alignment offset in s (InputError with origin ``"how"``, `align`'s argument,
    when it is not a finite number)."""
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"expected auto, event or an offset in seconds, got {text!r}",
                         origin="how") from None
    if not math.isfinite(v):
        raise InputError(f"offset must be finite, got {text!r}", origin="how")
    return v


def align(recorded: Trace, simulated: Trace | None, how: str,
          max_lag_s: float | None = None) -> Alignment:
    """The alignment asked for by `how` (auto, event or an offset in s)."""
    if how not in ("auto", "event"):
        return Alignment(parse_offset(how), "manual", 1.0)
    if simulated is None:
        return Alignment(0.0, "none", 1.0, "no simulation")
    if how == "auto":
        return align_auto(recorded, simulated, max_lag_s=max_lag_s)
    try:
        return align_event(recorded, simulated)
    except InputError as exc:
        cands = recorded.metadata.get("candidates")
        hint = (f"; other sources in the file: {cands} (pick one with `imu`)" if cands
                else "; try `how=auto` or an offset")
        raise InputError(f"{recorded.metadata.get('source', 'recorded')}: {exc}{hint}",
                         origin="`how=event`") from None


def band_outside(t_s: Array, values: dict[str, Array], band: Band) -> dict[str, float]:
    """Per axis: the fraction of the samples (finite, inside the band's time span) where
    the recorded value lies outside [lo, hi]."""
    out = {}
    for ax, v in values.items():
        if ax not in band.lo:
            continue
        inside_t = (t_s >= band.t_s[0]) & (t_s <= band.t_s[-1]) & np.isfinite(v)
        if not np.any(inside_t):
            out[ax] = math.nan
            continue
        lo = np.interp(t_s[inside_t], band.t_s, band.lo[ax])
        hi = np.interp(t_s[inside_t], band.t_s, band.hi[ax])
        x = v[inside_t]
        out[ax] = float(np.mean((x < lo) | (x > hi)))
    return out


def compare_flight(label: str, recorded: Trace, simulated: Trace | None, how: str = "auto",
                   *, max_lag_s: float | None = None, threshold: float | None = None,
                   band: Band | None = None) -> Flight:
    """Align `recorded` on `simulated` (see `align`), resample both onto one uniform time
    base over their overlap, compute the metrics (`replay.metrics.compare`)."""
    alignment = align(recorded, simulated, how, max_lag_s)
    warns = list(warnings_of(recorded))
    if simulated is None:
        # on its own samples, shifted: no interpolation needed
        t = recorded.t_s + alignment.offset_s
        rec_c = Trace(t, dict(recorded.channels), dict(recorded.units), dict(recorded.metadata))
        sim_c = None
    else:
        t = common_time_base(recorded, simulated, alignment.offset_s)
        rec_c = resample(recorded, t, alignment.offset_s)
        sim_c = resample(simulated, t)
    if alignment.method == "auto" and alignment.confidence < LOW_CONFIDENCE:
        warns.append(f"low alignment confidence ({alignment.confidence:.2f} < {LOW_CONFIDENCE}): "
                     "the traces share little shape; try `how=event` or an offset")
    outside: dict[str, float] = {}
    if band is not None:
        outside = band_outside(t, {c.split("_")[1]: rec_c.channels[c] for c in GYRO
                                   if c in rec_c.channels}, band)
    meta = recorded.metadata
    source = {"file": meta.get("source", label), "format": meta.get("format", ""),
              "choice": meta.get("choice", "")}
    for k in ("time_origin_unix_s", "time_origin_utc", "time_unit"):
        if k in meta:
            source[k] = meta[k]
    # The exo cone reads the whole recording, not only the overlap with the simulation.
    exo = exo_cone_reading(recorded, simulated, offset_s=alignment.offset_s)
    metrics = compare(rec_c, sim_c, threshold=threshold, exo_cone=exo,
                      alignment={"method": alignment.method, "offset_s": alignment.offset_s,
                                 "confidence": alignment.confidence,
                                 "detail": alignment.detail},
                      warnings=warns, source=source, outside_band=outside)
    fl_rec = flight_channels(recorded, alignment.offset_s)
    fl_sim = simulated_channels(simulated) if simulated is not None else {}
    fl_metrics = (compare_channels(fl_rec, fl_sim, recorded_span(fl_rec))
                  if fl_rec and fl_sim else None)
    return Flight(label, recorded, alignment, t, rec_c, sim_c, metrics, tuple(warns), outside,
                  fl_rec, fl_sim, fl_metrics)


def unique_labels(paths: list[str]) -> list[str]:
    """Short names for the recordings: the file name, with its parent where two clash."""
    names = [Path(p).name for p in paths]
    out = []
    for p, n in zip(paths, names, strict=True):
        out.append(n if names.count(n) == 1 else f"{Path(p).parent.name}/{n}")
    return out


def flights_table(flights: list[Flight]) -> str:
    """One row per flight and axis: alignment, residual, peaks, frequencies, band."""
    def f(v: float | None, fmt: str = ".4f") -> str:
        return "-" if v is None or not math.isfinite(v) else format(v, fmt)

    w = max(6, *(len(fl.label) for fl in flights)) + 1
    rows = [f"{'flight':<{w}}{'axis':<5}{'offset s':>11}{'conf':>6}{'rms resid':>10}"
            f"{'peak rec':>10}{'peak sim':>10}{'f dom rec':>10}{'f dom sim':>10}{'out band':>9}"]
    for fl in flights:
        for ax, m in fl.metrics.axes.items():
            ob = fl.outside_band.get(ax)
            band = "-" if ob is None or not math.isfinite(ob) else f"{100 * ob:.1f}%"
            rows.append(f"{fl.label:<{w}}{ax:<5}{fl.alignment.offset_s:>+11.4f}"
                        f"{fl.alignment.confidence:>6.2f}{f(m.rms_residual_rad_s):>10}"
                        f"{f(m.peak_recorded_rad_s):>10}{f(m.peak_simulated_rad_s):>10}"
                        f"{f(m.dominant_recorded_hz, '.2f'):>10}"
                        f"{f(m.dominant_simulated_hz, '.2f'):>10}"
                        f"{band:>9}")
    return "\n".join(rows)

"""Putting a recorded trace on the simulation's time base.

Convention: the offset (s) is what is added to the recorded times to get simulation
times, t_sim = t_rec + offset_s. Three ways to get it:

- manual: a number the user gives;
- event: burnout in both traces, each the first downward zero crossing of the smoothed
  axial specific force after its maximum (thrust falls below drag), or a flight-phase
  transition of the recorded file (e.g. Altus ``boost`` -> ``coast``); a simulation
  without an axial accelerometer starts at burnout (t = 0);
- auto: the lag that maximises Pearson's correlation of the gyro axes over their
  overlap (each overlap's own mean subtracted), refined to a fraction of a sample by a
  parabola through the peak. The confidence is that r at the chosen lag (1 = identical
  shapes, 0 = unrelated).

Every grid built over a time span is capped by the number of samples it comes from
(`grid_rate_hz`), so a gap or a bad stamp cannot turn into a huge allocation.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from replay.common import GYRO, phases_of
from sim.analysis import zero_crossings
from sim.errors import InputError
from telemetry.trace import Trace

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Alignment:
    """How the recorded trace was shifted: t_sim = t_rec + offset_s (s)."""

    offset_s: float
    method: str  # "manual", "event", "auto", "none"
    confidence: float  # Pearson r over the overlap at the chosen lag (auto), 1.0 manual/event
    detail: str = ""


def interp_finite(t_new: Array, t: Array, y: Array, max_gap_s: float | None = None) -> Array:
    """`y` at `t_new` by linear interpolation over its finite samples; NaN outside, and
    NaN inside a gap between samples longer than `max_gap_s` (a link dropout stays a
    gap rather than a straight line)."""
    ok = np.isfinite(y)
    if np.count_nonzero(ok) < 2:
        return np.full(len(t_new), np.nan)
    tt, yy = t[ok], y[ok]
    out = np.interp(t_new, tt, yy, left=np.nan, right=np.nan)
    if max_gap_s is not None:
        j = np.clip(np.searchsorted(tt, t_new), 1, tt.size - 1)
        inside = (t_new > tt[j - 1]) & (t_new < tt[j])  # a sample itself is never a gap
        out[inside & ((tt[j] - tt[j - 1]) > max_gap_s)] = np.nan
    return out


def resample(trace: Trace, t_new: Array, offset_s: float = 0.0, gap_factor: float = 2.5
             ) -> Trace:
    """`trace` shifted by `offset_s` and linearly interpolated onto `t_new` (s); gaps
    longer than `gap_factor` usual sample intervals (the larger of the median and the
    95th percentile) become NaN."""
    t = trace.t_s + offset_s
    t_new = np.asarray(t_new, dtype=float)
    # against the usual longest step (95th percentile), so a bursty logger's regular
    # long step is not a gap
    gap = (gap_factor * max(float(np.median(np.diff(t))), float(np.percentile(np.diff(t), 95)))
           if t.size > 1 else None)
    return Trace(t_new, {k: interp_finite(t_new, t, v, gap) for k, v in trace.channels.items()},
                 dict(trace.units), dict(trace.metadata))


def common_time_base(a: Trace, b: Trace, offset_s: float = 0.0,
                     rate_hz: float | None = None) -> Array:
    """A uniform time base (s) over the overlap of `a` shifted by `offset_s` and `b`, at
    the lower of the two sample rates unless `rate_hz` is given."""
    t0 = max(a.t_s[0] + offset_s, b.t_s[0])
    t1 = min(a.t_s[-1] + offset_s, b.t_s[-1])
    if not t1 > t0:
        raise InputError(f"recorded and simulated traces do not overlap after a shift of "
                         f"{offset_s:+.3f} s (recorded {a.t_s[0] + offset_s:.3f}.."
                         f"{a.t_s[-1] + offset_s:.3f} s, simulated {b.t_s[0]:.3f}.."
                         f"{b.t_s[-1]:.3f} s)")
    if rate_hz is None:
        rate_hz = min(sample_rate_hz(a), sample_rate_hz(b))
    rate_hz = grid_rate_hz(t1 - t0, len(a) + len(b), rate_hz)
    n = int(np.floor((t1 - t0) * rate_hz + 1e-9)) + 1
    return t0 + np.arange(n) / rate_hz


def sample_rate_hz(trace: Trace) -> float:
    """Median sample rate (Hz) of a trace."""
    if len(trace) < 2:
        return 1.0
    return float(1.0 / np.median(np.diff(trace.t_s)))


def _smooth(y: Array, n: int) -> Array:
    n = min(n, y.size)  # a window never longer than the series, whatever its time step
    if n <= 1:
        return y
    yy = np.where(np.isfinite(y), y, 0.0)
    w = np.convolve(np.isfinite(y).astype(float), np.ones(n), "same")
    return np.convolve(yy, np.ones(n), "same") / np.maximum(w, 1.0)


def axial_channel(trace: Trace) -> str | None:
    """The accelerometer axis along the thrust: the one with the largest 99th-percentile
    magnitude (boost dominates it). An explicit ``axial_accel_m_s2`` wins."""
    if "axial_accel_m_s2" in trace.channels:
        return "axial_accel_m_s2"
    cands = [c for c in ("accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2")
             if c in trace.channels and np.any(np.isfinite(trace.channels[c]))]
    if not cands:
        return None
    return max(cands, key=lambda c: np.nanpercentile(np.abs(trace.channels[c]), 99))


def detect_burnout(t_s: Array, axial_m_s2: Array, smooth_s: float = 0.05,
                   min_boost_m_s2: float = 20.0, sign: float | None = None) -> float:
    """Burnout time (s): the first downward zero crossing, after the boost peak, of the
    axial specific force smoothed over `smooth_s` (sign chosen so boost is positive).
    `sign` (+1 or -1) says which way boost reads when known (the simulation's x axis
    points forward: +1); None guesses it. InputError when no boost above
    `min_boost_m_s2` or no crossing is found."""
    t = np.asarray(t_s, dtype=float)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    a = _smooth(np.asarray(axial_m_s2, dtype=float), max(1, round(smooth_s / dt)))
    # Sign: the earliest large excursion is the boost (drag or a parachute shock later
    # may be larger), so it must read positive; an axis pointing aft reads it negative.
    big = np.nonzero(np.abs(a) > 0.5 * np.nanmax(np.abs(a)))[0]
    if sign is not None:
        a = a * float(np.sign(sign))
        big = np.nonzero(a > 0.5 * np.nanmax(a))[0]
    elif big.size and a[big[0]] < 0:
        a = -a
    # The boost peak: the maximum before the first downward zero crossing that follows
    # the earliest large excursion.
    start = int(big[0]) if big.size else 0
    below = np.nonzero(a[start:] < 0)[0]
    stop = start + int(below[0]) if below.size else a.size
    i_peak = start + int(np.nanargmax(a[start:stop])) if stop > start else start
    if a[i_peak] < min_boost_m_s2:
        raise InputError(f"no boost found: axial specific force peaks at {a[i_peak]:.1f} m/s^2 "
                         f"(< {min_boost_m_s2:g})")
    z = zero_crossings(t[i_peak:], a[i_peak:])
    if z.size == 0:
        raise InputError("no burnout found: the axial specific force never falls below zero "
                         "after its peak")
    return float(z[0])


def phase_event(trace: Trace, before: str = "boost", after: str = "coast") -> float | None:
    """Time (s) of the `before` -> `after` transition in the trace's phases, else None."""
    phases = phases_of(trace)
    for (_, a), (t, b) in itertools.pairwise(phases):
        if a == before and b == after:
            return t
    return None


def event_time(trace: Trace, is_simulation: bool = False) -> tuple[float, str]:
    """Burnout time (s) of a trace and how it was found."""
    if not is_simulation:
        t = phase_event(trace)
        if t is not None:
            return t, "phase boost->coast"
    elif "burnout_s" in trace.metadata:
        # A whole-flight simulation knows its (last stage's) burnout; the accelerometer
        # of a multi-stage flight would find the first stage's.
        return float(trace.metadata["burnout_s"]), "the simulated flight's burnout"
    # The simulation's body x axis is the thrust axis by construction.
    ch = ("accel_x_m_s2" if is_simulation and "accel_x_m_s2" in trace.channels
          else axial_channel(trace))
    if ch is None:
        if is_simulation:
            return 0.0, "simulation starts at burnout"
        raise InputError(f"{trace.metadata.get('source', 'recorded trace')}: no flight phases "
                         "and no accelerometer channel to find burnout in (use `how=auto` "
                         "or an offset)")
    sign = 1.0 if is_simulation and ch == "accel_x_m_s2" else None
    return detect_burnout(trace.t_s, trace.channels[ch], sign=sign), f"axial accel drop ({ch})"


def align_event(recorded: Trace, simulated: Trace) -> Alignment:
    """Offset putting the recorded burnout on the simulated one."""
    t_rec, how_rec = event_time(recorded)
    t_sim, how_sim = event_time(simulated, is_simulation=True)
    return Alignment(t_sim - t_rec, "event", 1.0,
                     f"recorded burnout {t_rec:.4f} s ({how_rec}); simulated {t_sim:.4f} s "
                     f"({how_sim})")


def grid_rate_hz(span_s: float, n_samples: int, rate_hz: float) -> float:
    """`rate_hz`, lowered where a uniform grid over `span_s` would hold far more points
    than the `n_samples` it is built from (a long gap): memory stays proportional to the
    samples whatever the timestamps say."""
    limit = 4 * n_samples + 4096
    if span_s * rate_hz > limit:
        return limit / span_s
    return rate_hz


def _xcorr(a: Array, b: Array, nfft: int, n: int) -> Array:
    """sum_i a[i] b[i + L] for every lag L (index L + len(a) - 1)."""
    return np.fft.irfft(np.fft.rfft(a[::-1], nfft) * np.fft.rfft(b, nfft), nfft)[:n]


def xcorr_offset(t_rec: Array, y_rec: list[Array], t_sim: Array, y_sim: list[Array],
                 rate_hz: float, max_lag_s: float | None = None) -> tuple[float, float]:
    """(offset s, confidence) maximising the Pearson correlation of the paired series
    over their overlap; t_sim = t_rec + offset. Both are resampled at `rate_hz` first.

    The confidence is Pearson's r over the overlap at the chosen lag: each overlap's own
    mean is subtracted (not the whole series'), covariances and variances summed over
    the axes, r = sum cov / sqrt(sum var_rec * sum var_sim). Samples missing in either
    series (gaps) are left out of every sum."""
    rate_hz = min(grid_rate_hz(t_rec[-1] - t_rec[0], len(t_rec), rate_hz),
                  grid_rate_hz(t_sim[-1] - t_sim[0], len(t_sim), rate_hz))
    dt = 1.0 / rate_hz
    ga = np.arange(t_rec[0], t_rec[-1], dt)
    gb = np.arange(t_sim[0], t_sim[-1], dt)
    if ga.size < 8 or gb.size < 8:
        raise InputError("too few samples to cross-correlate")
    n = ga.size + gb.size - 1
    nfft = 1 << (n - 1).bit_length()
    cov = np.zeros(n)
    var_a = np.zeros(n)
    var_b = np.zeros(n)
    count = None
    for ya, yb in zip(y_rec, y_sim, strict=True):
        a = interp_finite(ga, t_rec, ya, 2.5 / rate_hz + 2.5 * _period(t_rec))
        b = interp_finite(gb, t_sim, yb, 2.5 / rate_hz + 2.5 * _period(t_sim))
        ma, mb = np.isfinite(a).astype(float), np.isfinite(b).astype(float)
        # Centred on the whole mean first only for precision; the overlap means below
        # are what make it Pearson's r.
        a = np.where(ma > 0, a - np.nanmean(a), 0.0) if ma.any() else np.zeros_like(a)
        b = np.where(mb > 0, b - np.nanmean(b), 0.0) if mb.any() else np.zeros_like(b)
        cnt = _xcorr(ma, mb, nfft, n)
        sa, sb = _xcorr(a, mb, nfft, n), _xcorr(ma, b, nfft, n)
        cnt_safe = np.maximum(np.round(cnt), 1.0)
        cov += _xcorr(a, b, nfft, n) - sa * sb / cnt_safe
        var_a += _xcorr(a * a, mb, nfft, n) - sa * sa / cnt_safe
        var_b += _xcorr(ma, b * b, nfft, n) - sb * sb / cnt_safe
        count = cnt if count is None else np.minimum(count, cnt)
    lags = np.arange(n) - (ga.size - 1)
    overlap = np.round(count) if count is not None else np.zeros(n)
    r = cov / np.sqrt(np.maximum(var_a * var_b, 1e-300))
    valid = overlap >= max(8, min(ga.size, gb.size) // 4)  # keep enough overlap to mean it
    valid &= (var_a > 0) & (var_b > 0)
    if max_lag_s is not None:
        off_all = ga[0] - gb[0] - lags * dt
        valid &= np.abs(off_all) <= max_lag_s
    if not np.any(valid):
        raise InputError("no admissible lag for the cross-correlation")
    r = np.where(valid, r, -np.inf)
    j = int(np.argmax(r))
    frac = 0.0
    if 0 < j < n - 1 and np.isfinite(r[j - 1]) and np.isfinite(r[j + 1]):
        den = r[j - 1] - 2 * r[j] + r[j + 1]
        frac = 0.5 * (r[j - 1] - r[j + 1]) / den if den < 0 else 0.0
    lag = lags[j] + frac
    # a[i] (time ga[0] + i dt) pairs with b[i + L] (time gb[0] + (i + L) dt)
    offset = gb[0] + lag * dt - ga[0]
    return float(offset), float(np.clip(r[j], -1.0, 1.0))


def _period(t: Array) -> float:
    return float(np.median(np.diff(t))) if t.size > 1 else 0.0


def align_auto(recorded: Trace, simulated: Trace, channels: tuple[str, ...] = GYRO,
               max_lag_s: float | None = None, rate_hz: float | None = None) -> Alignment:
    """Offset from the cross-correlation of the gyro axes present in both traces."""
    both = [c for c in channels if c in recorded.channels and c in simulated.channels]
    if not both:
        raise InputError("no gyro channel common to the recorded and simulated traces")
    rate = rate_hz or min(sample_rate_hz(recorded), sample_rate_hz(simulated), 1000.0)
    off, conf = xcorr_offset(recorded.t_s, [recorded.channels[c] for c in both],
                             simulated.t_s, [simulated.channels[c] for c in both], rate,
                             max_lag_s)
    return Alignment(off, "auto", conf, f"cross-correlation of {', '.join(both)} at "
                                        f"{rate:g} Hz")

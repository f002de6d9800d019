"""Distrusting a recorded time base before anything is allocated from it.

A single corrupt timestamp (a flipped high bit in a ULog's microseconds, a digit
mangled in a CSV) turns a 10-minute log into one spanning years; any grid built over
that span (resampling, cross-correlation, spectra) then asks for terabytes. So every
reader's times pass through `clean_times` first, which only ever allocates in
proportion to the number of samples:

1. non-finite times are dropped;
2. isolated outliers are dropped: a time out of order by more than `OUTLIER_PERIODS`
   median sample periods against one of its 3 neighbours on either side (file order),
   and that far from the median of the 7 stamps around it, is a corrupt stamp, not a
   sample (real steps and gaps shift every later sample and stay in order; up to three
   bad stamps in a row are rejected); only stamps next to a step that large are
   examined;
3. the log is split into segments at a time reset (a step back of more than
   `OUTLIER_PERIODS` periods) or a jump forward of more than `SPLIT_PERIODS` periods
   and `SPLIT_MIN_S`; the segment with the most samples is kept;
4. the unit: a start beyond 1e8 is a Unix epoch (s, ms, us or ns by magnitude), made
   relative to the log's start with the absolute start kept in the metadata; where the
   reader does not know the unit (a CSV without one), a median period that would make
   a gyro log slower than `MIN_RATE_HZ` is read as ms, us or ns, whichever gives a rate
   in a gyro's range.

Every change is counted and described in one warning line each.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

OUTLIER_PERIODS = 20.0   # a stamp this many median periods off its neighbours is corrupt
SPLIT_PERIODS = 1000.0   # a forward jump this long (and SPLIT_MIN_S) ends a segment
SPLIT_MIN_S = 60.0
GAP_PERIODS = 20.0       # gaps reported (kept as gaps) beyond this many periods
MIN_RATE_HZ = 2.0        # slower than this a gyro log's unit is doubted
MAX_RATE_HZ = 100_000.0
_EPOCH_UNITS = ((1e17, 1e-9, "ns"), (1e14, 1e-6, "us"), (1e11, 1e-3, "ms"), (1e8, 1.0, "s"))


@dataclass(frozen=True)
class TimeBase:
    """The result of `clean_times`: `index` selects the kept samples in their original
    order (apply it to every channel), `t_s` their times (s, relative when epoch)."""

    index: NDArray[np.int64]
    t_s: Array
    scale: float = 1.0            # raw unit -> s
    raw_start: float = 0.0        # subtracted in the raw unit before scaling (epoch start)
    warnings: list[str] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    metadata: dict[str, str] = field(default_factory=dict)


def median_period(t: Array) -> float:
    """Median of the positive steps of `t` (0 when none)."""
    d = np.diff(t)
    d = d[d > 0]
    return float(np.median(d)) if d.size else 0.0


def _outliers(t: Array, period: float) -> NDArray[np.bool_]:
    """Stamps out of order by more than OUTLIER_PERIODS periods against one of the 3
    before or after them, and that far from the median of the 7 around them (mirrored
    at the ends). Both tests: a monotonic run (a slow pad phase, a gap) is never out of
    order, and at a time reset the median sits with the samples on the stamp's side.
    Only samples next to a large step are examined: a clean log costs one pass."""
    bad = np.zeros(t.size, dtype=bool)
    if t.size < 8 or period <= 0:
        return bad
    lim = OUTLIER_PERIODS * period
    step = np.abs(np.diff(t)) > lim
    near = np.zeros(t.size, dtype=bool)
    near[:-1] |= step
    near[1:] |= step
    cand = np.nonzero(near)[0]
    if cand.size == 0:
        return bad
    offs = np.arange(-3, 4)
    raw = cand[:, None] + offs
    inside = (raw >= 0) & (raw < t.size)
    win = t[np.clip(raw, 0, t.size - 1)]
    centre = t[cand]
    after = np.where(inside & (offs > 0), win, np.inf).min(axis=1)
    before = np.where(inside & (offs < 0), win, -np.inf).max(axis=1)
    disorder = (centre > after + lim) | (centre < before - lim)
    # the window mirrored at the edges ("mirror": -1 -> 1, n -> n-2) for the median
    idx = np.abs(raw)
    over = idx > t.size - 1
    idx[over] = 2 * (t.size - 1) - idx[over]
    ref = np.median(t[idx], axis=1)
    bad[cand] = disorder & (np.abs(centre - ref) > lim)
    return bad


def _segments(t: Array, period: float) -> tuple[int, int, int]:
    """(start, stop, count) of the longest segment between resets and huge jumps."""
    d = np.diff(t)
    cut = (d < -OUTLIER_PERIODS * period) | (d > max(SPLIT_PERIODS * period, SPLIT_MIN_S))
    edges = np.concatenate([[0], np.nonzero(cut)[0] + 1, [t.size]])
    lengths = np.diff(edges)
    k = int(np.argmax(lengths))
    return int(edges[k]), int(edges[k + 1]), int(lengths.size)


def _sorted(t: Array) -> Array:
    """`t` sorted (no copy when it already is, as nearly every log)."""
    return t if t.size < 2 or bool(np.all(t[1:] >= t[:-1])) else np.sort(t)


def _guess_unit(period: float) -> tuple[float, str] | None:
    """(scale to s, name) when `period` read as seconds gives an implausible gyro rate."""
    if period <= 0 or 1.0 / period >= MIN_RATE_HZ:
        return None
    for scale, name in ((1e-3, "ms"), (1e-6, "us"), (1e-9, "ns")):
        if MIN_RATE_HZ * 2.5 <= 1.0 / (period * scale) <= MAX_RATE_HZ:
            return scale, name
    return None


def clean_times(t_raw: Array, unit_known: bool = True) -> TimeBase:
    """Check and clean a raw time column (see the module docstring); O(n) memory."""
    t = np.asarray(t_raw, dtype=float)
    warns: list[str] = []
    counts = {"rows_time_missing": 0, "rows_time_outlier": 0, "rows_other_segments": 0,
              "time_segments": 1, "time_gaps": 0}
    idx = np.nonzero(np.isfinite(t))[0]
    counts["rows_time_missing"] = int(t.size - idx.size)
    if counts["rows_time_missing"]:
        warns.append(f"{counts['rows_time_missing']} rows without a valid time dropped")
    tt = t[idx]
    period = median_period(_sorted(tt)) if tt.size > 1 else 0.0
    bad = _outliers(tt, period)
    if np.any(bad):
        n = int(np.count_nonzero(bad))
        counts["rows_time_outlier"] = n
        first = int(idx[np.nonzero(bad)[0][0]])
        warns.append(f"{n} timestamps far from their neighbours (> {OUTLIER_PERIODS:g} median "
                     f"periods of {period:.3g}) dropped as corrupt (first: sample {first}, "
                     f"value {t[first]:.6g})")
        idx, tt = idx[~bad], tt[~bad]
    if tt.size > 2:
        start, stop, nseg = _segments(tt, period)
        if nseg > 1:
            dropped = tt.size - (stop - start)
            counts["time_segments"] = nseg
            counts["rows_other_segments"] = dropped
            warns.append(f"time base split into {nseg} segments at resets or jumps; kept the "
                         f"longest ({stop - start} samples, {tt[start]:.6g}..{tt[stop - 1]:.6g}), "
                         f"{dropped} samples of the others dropped")
            idx, tt = idx[start:stop], tt[start:stop]
    scale, raw_start, meta = 1.0, 0.0, {}
    if tt.size:
        t0 = float(np.min(tt))
        epoch = next(((s, u) for lim, s, u in _EPOCH_UNITS if t0 >= lim), None)
        if epoch is not None and t0 * epoch[0] < 1e11:  # before the year 5138
            scale, unit = epoch
            raw_start = t0
            origin = t0 * scale
            when = _dt.datetime.fromtimestamp(origin, _dt.UTC).isoformat(timespec="milliseconds")
            meta = {"time_origin_unix_s": repr(origin), "time_origin_utc": when,
                    "time_unit": unit}
            warns.append(f"time base looks like Unix epoch in {unit} (start {when}): times "
                         "shown relative to the log's start")
        elif not unit_known:
            raw_period = median_period(_sorted(tt))
            guess = _guess_unit(raw_period)
            if guess is not None:
                scale, unit = guess
                meta = {"time_unit": unit}
                warns.append(f"time base looks like {unit} (median period {raw_period:.6g} "
                             f"would be under {MIN_RATE_HZ:g} Hz in s): converted to s")
    # The start subtracted in the raw unit first: ns since 1970 lose precision once scaled.
    t_out = (tt - raw_start) * scale if (scale != 1.0 or raw_start) else tt
    if t_out.size > 2:
        ts = _sorted(t_out)
        d = np.diff(ts)
        pos = d[d > 0]
        p = float(np.median(pos)) if pos.size else 0.0
        gaps = np.nonzero(d > GAP_PERIODS * p)[0] if p > 0 else np.array([], dtype=int)
        if gaps.size:
            counts["time_gaps"] = int(gaps.size)
            g = int(gaps[np.argmax(d[gaps])])
            warns.append(f"{gaps.size} gaps longer than {GAP_PERIODS:g} median periods kept as "
                         f"gaps (largest {d[g]:.3g} s after t = {ts[g]:.3f} s)")
    return TimeBase(idx.astype(np.int64), t_out, scale, raw_start, warns, counts, meta)


def on_time_base(value: float, tb: TimeBase) -> float:
    """A raw time (e.g. a flight-phase transition) on the cleaned time base (s)."""
    return (value - tb.raw_start) * tb.scale

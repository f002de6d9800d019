"""Measurements on simulated (or recorded) angle traces: frequency, envelope, trim.

Plain numpy on arrays in SI (times in s); the paper-comparison script, the command
line summary and the tests use the same definitions.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def zero_crossings(t_s: ArrayLike, y: ArrayLike) -> Array:
    """Times (s) where `y` changes sign, linearly interpolated between samples."""
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(y, dtype=float)
    i = np.nonzero(np.signbit(v[:-1]) != np.signbit(v[1:]))[0]
    frac = v[i] / (v[i] - v[i + 1])
    return t[i] + frac * (t[i + 1] - t[i])


def oscillation_frequency_hz(
    t_s: ArrayLike, y: ArrayLike, t_center_s: float, window_s: float = 1.0
) -> float:
    """Instantaneous frequency (Hz) of `y` at `t_center_s`, from zero crossings in a window.

    Crossings i and i+2 span one full period, read as the frequency at crossing i+1:
    a full period is insensitive, to first order, to an offset or a slowly drifting
    trim (which lengthen one half period and shorten the next). A straight line fitted
    to those frequencies over the window, read at `t_center_s`, follows a frequency
    that drifts as the stiffness falls. NaN when the window holds fewer than three
    crossings.
    """
    t = np.asarray(t_s, dtype=float)
    v = np.asarray(y, dtype=float)
    sel = (t >= t_center_s - window_s / 2) & (t <= t_center_s + window_s / 2)
    z = (zero_crossings(t[sel], v[sel] - np.mean(v[sel])) if np.count_nonzero(sel) > 3
         else np.empty(0))
    if len(z) < 3:
        return float("nan")
    freq = 1.0 / (z[2:] - z[:-2])
    if freq.size < 3:
        return float(np.mean(freq))
    return float(np.polyval(np.polyfit(z[1:-1], freq, 1), t_center_s))


def running_max(t_s: ArrayLike, y: ArrayLike, window_s: float) -> Array:
    """Envelope: the maximum of |y| over a centred window of `window_s` seconds."""
    t = np.asarray(t_s, dtype=float)
    v = np.abs(np.asarray(y, dtype=float))
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    half = max(1, round(window_s / dt / 2))
    pad = np.pad(v, half, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1)
    return windows.max(axis=1)


def mean_over(t_s: ArrayLike, y: ArrayLike, t0_s: float, t1_s: float) -> float:
    """Mean of `y` over t0 <= t <= t1 (the trim about which a trace oscillates)."""
    t = np.asarray(t_s, dtype=float)
    sel = (t >= t0_s) & (t <= t1_s)
    return float(np.mean(np.asarray(y, dtype=float)[sel]))

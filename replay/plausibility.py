"""Plausibility checks of a recorded IMU trace: one warning line per finding.

A broken export reads without error and then reports nonsense ("coning above threshold"
on the pad), so the recording is checked for what a working rocket IMU cannot do:

- pad bias: a gyro axis whose median before liftoff is beyond `PAD_BIAS_RAD_S`
  (5 deg/s; MEMS gyro biases are well under 1 deg/s, and a rocket on the pad does not
  turn). Liftoff is the first flight phase after pad/idle, else the first time the
  accelerometer magnitude exceeds `LIFTOFF_M_S2`;
- a dead or stuck axis: a gyro or accelerometer axis with one value throughout while
  another axis of the same instrument varies;
- an accelerometer that does not see the boost: during a ``boost`` phase (or over the
  whole log, without phases) the accelerometer magnitude never reaches `BOOST_M_S2`;
- a sample rate that changes: the median sample period of blocks of the log differs by
  more than `RATE_CHANGE` times between blocks.

(The time base itself, epoch stamps and unknown units, is checked by `replay.timebase`.)
"""

from __future__ import annotations

import math

import numpy as np

from replay.common import ACCEL, GYRO, phases_of
from telemetry.trace import Trace

PAD_BIAS_RAD_S = math.radians(5.0)
LIFTOFF_M_S2 = 3.0 * 9.80665   # a boost: well above the 1 g read at rest
BOOST_M_S2 = 2.0 * 9.80665
RATE_CHANGE = 1.5
_PAD_PHASES = {"pad", "idle", "ready", "armed", "startup", "stateless", "invalid", "ground"}


def liftoff_time(trace: Trace) -> float | None:
    """Liftoff (s): the first phase after the pad phases, else the first accelerometer
    magnitude above `LIFTOFF_M_S2`; None when neither is known."""
    phases = phases_of(trace)
    if phases and phases[0][1].lower() in _PAD_PHASES:
        later = [t for t, n in phases if n.lower() not in _PAD_PHASES]
        if later:
            return later[0]
    mag = _accel_norm(trace)
    if mag is None:
        return None
    i = np.nonzero(mag > LIFTOFF_M_S2)[0]
    return float(trace.t_s[i[0]]) if i.size else None


def _accel_norm(trace: Trace) -> np.ndarray | None:
    if not all(c in trace.channels for c in ACCEL):
        return None
    a = np.column_stack([trace.channels[c] for c in ACCEL])
    return np.sqrt(np.nansum(a * a, axis=1))


def pad_bias(trace: Trace) -> list[str]:
    """Gyro axes far from zero before liftoff."""
    t_lift = liftoff_time(trace)
    if t_lift is None:
        return []
    pad = (trace.t_s < t_lift - 0.2) & (trace.t_s >= t_lift - 10.0)
    if np.count_nonzero(pad) < 10:
        return []
    out = []
    for c in GYRO:
        if c not in trace.channels:
            continue
        v = trace.channels[c][pad]
        v = v[np.isfinite(v)]
        if v.size and abs(float(np.median(v))) > PAD_BIAS_RAD_S:
            out.append(f"pad bias: {c} reads {math.degrees(float(np.median(v))):+.1f} deg/s "
                       f"(median) before liftoff at {t_lift:.2f} s; a rocket on the pad does "
                       f"not turn (> {math.degrees(PAD_BIAS_RAD_S):g} deg/s): a broken export "
                       "or an uncalibrated gyro")
    return out


def dead_axes(trace: Trace) -> list[str]:
    """Axes holding one value throughout while a sibling axis varies."""
    out = []
    for group in (GYRO, ACCEL):
        present = [c for c in group if c in trace.channels]
        spans = {}
        for c in present:
            v = trace.channels[c]
            v = v[np.isfinite(v)]
            spans[c] = (float(np.ptp(v)) if v.size > 1 else math.nan,
                        float(v[0]) if v.size else math.nan, v.size)
        if not any(s[0] > 0 for s in spans.values()):
            continue
        for c, (ptp, first, n) in spans.items():
            if n > 10 and ptp == 0.0:
                out.append(f"dead or stuck axis: {c} is {first:g} in all {n} samples "
                           "while the other axes vary")
    return out


def boost_seen(trace: Trace) -> list[str]:
    """An accelerometer that never sees the boost."""
    mag = _accel_norm(trace)
    if mag is None or not np.any(np.isfinite(mag)):
        return []
    phases = phases_of(trace)
    boost = [(t, n) for t, n in phases if n.lower() == "boost"]
    if boost:
        t0 = boost[0][0]
        later = [t for t, _ in phases if t > t0]
        sel = (trace.t_s >= t0) & (trace.t_s < (later[0] if later else math.inf))
        where = f"during the boost phase ({t0:.2f} s on)"
    else:
        if trace.metadata.get("generator", "").startswith("burnout") or \
                trace.metadata.get("topic") == "/imu/gyro":
            return []  # burnout's own recordings start at burnout, after the boost
        sel = np.ones(len(trace), dtype=bool)
        where = "anywhere in the log"
    if not np.any(sel):
        return []
    top = float(np.nanmax(mag[sel]))
    if top >= BOOST_M_S2:
        return []
    return [f"accelerometer does not see the boost: |accel| peaks at {top:.2f} m/s^2 {where} "
            f"(< {BOOST_M_S2:.1f} = 2 g): broken accelerometer export, or a log starting after "
            "burnout; `how=event` cannot use it"]


def rate_changes(trace: Trace) -> list[str]:
    """A sample rate that changes along the log (block medians of the period)."""
    t = trace.t_s
    if t.size < 200:
        return []
    block = max(50, t.size // 50)
    d = np.diff(t)
    n_blocks = d.size // block
    med = np.median(d[: n_blocks * block].reshape(n_blocks, block), axis=1)
    med = med[med > 0]
    if med.size < 2:
        return []
    lo, hi = float(med.min()), float(med.max())
    if hi <= RATE_CHANGE * lo:
        return []
    k = int(np.nonzero(np.abs(med - med[0]) > (RATE_CHANGE - 1) * med[0])[0][0]) \
        if np.any(np.abs(med - med[0]) > (RATE_CHANGE - 1) * med[0]) else 0
    return [f"sample rate changes along the log: {1 / hi:.4g} .. {1 / lo:.4g} Hz (block "
            f"medians; first change near t = {t[k * block]:.2f} s): spectra use the median "
            "rate on a uniform grid"]


def check(trace: Trace) -> list[str]:
    """Every plausibility warning for a recorded trace (one line each)."""
    return pad_bias(trace) + dead_axes(trace) + boost_seen(trace) + rate_changes(trace)

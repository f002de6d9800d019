"""Shared by the replay readers: cleaning a raw time base and the standard channel names.

Every reader ends in `finish`: rows without a time are dropped, rows are sorted by
time and duplicated timestamps collapsed to their first row; each fix is counted in
the trace metadata (``rows_*``) and listed in ``warnings`` (a JSON list of strings),
so a caller can print them. Values stay as read (NaN where a cell was missing).
"""

from __future__ import annotations

import json

import numpy as np
from numpy.typing import NDArray

from sim.errors import InputError
from telemetry.trace import Trace

Array = NDArray[np.float64]

DEG = np.pi / 180.0
G0_M_S2 = 9.80665
GYRO = ("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s")
ACCEL = ("accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2")


def finish(path: str, t_s: Array, channels: dict[str, Array], metadata: dict[str, str],
           warnings: list[str] | None = None, time_unit_known: bool = True) -> Trace:
    """A Trace from raw columns: the time base checked first (`replay.timebase`: corrupt
    stamps, resets, epoch or unknown units), then sorted, duplicate times removed, counted.
    `time_unit_known` False lets a time column in ms/us/ns be recognised (CSV files)."""
    from replay.timebase import clean_times, on_time_base

    warns = list(warnings or [])
    tb = clean_times(np.asarray(t_s, dtype=float), unit_known=time_unit_known)
    warns += tb.warnings
    t = tb.t_s
    whole = tb.index.size == np.size(t_s)  # nothing dropped: no copy of every channel
    cols = {k: np.asarray(v, dtype=float) if whole else np.asarray(v, dtype=float)[tb.index]
            for k, v in channels.items()}
    if t.size == 0:
        raise InputError(f"{path}: no samples with a valid time")
    n_unsorted = int(np.count_nonzero(np.diff(t) < 0))
    if n_unsorted:
        order = np.argsort(t, kind="stable")  # stable: the first of equal times stays first
        t = t[order]
        cols = {k: v[order] for k, v in cols.items()}
        warns.append(f"{n_unsorted} rows out of time order sorted")
    dup = np.concatenate([[False], np.diff(t) == 0])
    n_dup = int(np.count_nonzero(dup))
    if n_dup:
        t = t[~dup]
        cols = {k: v[~dup] for k, v in cols.items()}
        warns.append(f"{n_dup} rows with a duplicated time dropped (first kept)")
    n_missing = {k: int(np.count_nonzero(~np.isfinite(v))) for k, v in cols.items()}
    total_missing = sum(n_missing.values())
    if total_missing:
        worst = ", ".join(f"{k}: {n}" for k, n in n_missing.items() if n)
        warns.append(f"{total_missing} missing values ({worst})")
    meta = dict(metadata)
    meta.setdefault("source", str(path))
    if "phases" in meta and (tb.scale != 1.0 or tb.raw_start):
        meta["phases"] = json.dumps([(on_time_base(float(tp), tb), n)
                                     for tp, n in json.loads(meta["phases"])])
    meta.update(tb.metadata)
    meta.update({k: str(v) for k, v in tb.counts.items()})
    meta.update(rows_unsorted=str(n_unsorted), rows_duplicated=str(n_dup),
                values_missing=str(total_missing), warnings=json.dumps(warns))
    return Trace(t, cols, {}, meta)


def add_warnings(trace: Trace, more: list[str]) -> None:
    """Append warning lines to a trace's metadata (see `warnings_of`)."""
    if more:
        trace.metadata["warnings"] = json.dumps(warnings_of(trace) + list(more))


def warnings_of(trace: Trace) -> list[str]:
    """The reader warnings recorded in a trace's metadata."""
    return list(json.loads(trace.metadata.get("warnings", "[]")))


def phases_of(trace: Trace) -> list[tuple[float, str]]:
    """Flight-phase transitions (time s, phase name) recorded in a trace's metadata."""
    return [(float(t), str(n)) for t, n in json.loads(trace.metadata.get("phases", "[]"))]


def phase_transitions(t_s: Array, names: list[str]) -> list[tuple[float, str]]:
    """(time, name) at the first sample and at every change of `names` (one per sample)."""
    out: list[tuple[float, str]] = []
    last = None
    for t, n in zip(t_s, names, strict=True):
        if n and n != last:
            out.append((float(t), n))
            last = n
    return out

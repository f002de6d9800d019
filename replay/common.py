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
           warnings: list[str] | None = None) -> Trace:
    """A Trace from raw columns: NaN times dropped, sorted, duplicate times removed, counted."""
    warns = list(warnings or [])
    t = np.asarray(t_s, dtype=float)
    cols = {k: np.asarray(v, dtype=float) for k, v in channels.items()}
    keep = np.isfinite(t)
    n_nan_t = int(np.count_nonzero(~keep))
    if n_nan_t:
        warns.append(f"{n_nan_t} rows without a time dropped")
    t = t[keep]
    cols = {k: v[keep] for k, v in cols.items()}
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
    meta.update(rows_time_missing=str(n_nan_t), rows_unsorted=str(n_unsorted),
                rows_duplicated=str(n_dup), values_missing=str(total_missing),
                warnings=json.dumps(warns))
    return Trace(t, cols, {}, meta)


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

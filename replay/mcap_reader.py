"""MCAP recordings with JSON channels (burnout's recorder, or any JSON-encoded MCAP).

The file is read as a stream of records (never through its summary), so a file cut
short still yields every message of its complete chunks; where it stopped is reported
in a warning with the byte offset. Each topic gives one Trace: every numeric field is a
channel (nested objects flattened with '_': ``q_w``), time from a ``t_s`` field when
there is one, else the message log time (ns). Non-numeric fields are skipped.

burnout's own topics get the shared channel names: /imu/gyro ``x_rad_s`` becomes
``gyro_x_rad_s``, /imu/accel ``x_m_s2`` becomes ``accel_x_m_s2``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from replay.common import finish
from sim.errors import InputError
from telemetry.mcap_reader import DamagedFileError, iter_json_messages
from telemetry.trace import Trace

_RENAME = {"/imu/gyro": "gyro_", "/imu/accel": "accel_"}


def _flatten(obj: dict, prefix: str, out: dict[str, float]) -> None:
    for k, v in obj.items():
        if isinstance(v, dict):
            _flatten(v, f"{prefix}{k}_", out)
        elif isinstance(v, bool):
            continue
        elif isinstance(v, float):
            out[prefix + k] = v
        elif isinstance(v, int):  # JSON integers are unbounded; past float range: inf
            out[prefix + k] = float(v) if abs(v) < 2**1023 else (math.inf if v > 0 else
                                                                  -math.inf)
        elif v is None:
            out[prefix + k] = math.nan  # the recorder writes NaN as null


def read_mcap(path: str | Path, topics: list[str] | None = None) -> dict[str, Trace]:
    """One Trace per JSON topic with numeric fields (all topics, or those in `topics`)."""
    p = Path(path)
    rows: dict[str, list[tuple[float, dict[str, float]]]] = {}
    stopped = ""
    n_bad_json = 0
    try:
        for topic, log_time_ns, data in iter_json_messages(p):
            if topics is not None and topic not in topics:
                continue
            vals: dict[str, float] = {}
            try:  # RecursionError: nesting deeper than Python's stack
                obj = json.loads(data)
                if isinstance(obj, dict):
                    _flatten(obj, "", vals)
            except (ValueError, RecursionError, OverflowError):
                n_bad_json += 1
                continue
            if vals:
                rows.setdefault(topic, []).append((log_time_ns * 1e-9, vals))
    except DamagedFileError as exc:  # truncated or corrupt: keep the complete chunks
        stopped = str(exc)
    if not rows:
        what = f"; {stopped}" if stopped else ""
        raise InputError(f"{p}: no JSON messages with numeric fields{what}")
    out: dict[str, Trace] = {}
    for topic, msgs in rows.items():
        names: dict[str, None] = {}
        for _, v in msgs:
            names.update(dict.fromkeys(v))
        time_field = "t_s" if "t_s" in names else None
        prefix = _RENAME.get(topic, "")
        t = np.array([v.get("t_s", math.nan) if time_field else lt for lt, v in msgs])
        chans = {prefix + n: np.array([v.get(n, math.nan) for _, v in msgs])
                 for n in names if n != time_field}
        warns = [stopped] if stopped else []
        if n_bad_json:
            warns.append(f"{n_bad_json} messages not valid JSON skipped")
        out[topic] = finish(str(p), t, chans, {"format": "mcap", "topic": topic,
                                               "time_field": time_field or "log_time"}, warns)
    return out

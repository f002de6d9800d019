"""PX4 ULog (.ulg) gyro traces, through pyulog.

Topics: sensor_combined (gyro_rad, accelerometer_m_s2, rad/s and m/s^2) and
sensor_gyro (x, y, z rad/s), the raw sensor samples, are preferred, the highest rate
first; vehicle_angular_velocity (xyz, rad/s, the controller's filtered and often
decimated rates) only when no raw topic is logged. ULog timestamps are microseconds
since boot.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from replay.common import finish
from sim.errors import InputError
from telemetry.trace import Trace

TOPICS = {
    "sensor_combined": (("gyro_rad[0]", "gyro_rad[1]", "gyro_rad[2]"),
                        ("accelerometer_m_s2[0]", "accelerometer_m_s2[1]",
                         "accelerometer_m_s2[2]")),
    "sensor_gyro": (("x", "y", "z"), None),
    "vehicle_angular_velocity": (("xyz[0]", "xyz[1]", "xyz[2]"), None),
}
RAW = ("sensor_combined", "sensor_gyro")  # the sensor's own samples, not the controller's


def _rate_hz(d) -> float:
    ts = np.asarray(d.data.get("timestamp", []), dtype=float)
    if ts.size < 2:
        return 0.0
    steps = np.diff(ts)
    steps = steps[steps > 0]
    return 1e6 / float(np.median(steps)) if steps.size else 0.0


def read_ulog(path: str | Path, topic: str | None = None, multi_id: int | None = None) -> Trace:
    """The gyro of a ULog file: `topic` (and instance `multi_id`) when given, else the raw
    gyro at the highest rate (sensor_combined or sensor_gyro, any instance), else
    vehicle_angular_velocity (the controller's filtered rates, often decimated). The
    metadata's ``choice`` says which and why, ``candidates`` lists them all."""
    from pyulog import ULog

    p = Path(path)
    names = [topic] if topic else list(TOPICS)
    try:
        ulog = ULog(str(p), message_name_filter_list=names, disable_str_exceptions=True)
    except OSError as exc:
        raise InputError(f"{p}: cannot open: {getattr(exc, 'strerror', exc)}") from None
    except Exception as exc:  # pyulog raises plain exceptions on a bad header
        raise InputError(f"{p}: not a readable ULog file: {str(exc).splitlines()[0][:120]}"
                         ) from None
    found = [d for d in ulog.data_list if d.name in names
             and (multi_id is None or d.multi_id == multi_id)]
    rates = {(d.name, d.multi_id): _rate_hz(d) for d in found}
    cands = ", ".join(f"{n}[{m}] {r:.0f} Hz" for (n, m), r in
                      sorted(rates.items(), key=lambda kv: -kv[1]))
    if not found:
        have = sorted({d.name for d in ulog.data_list}) or ["none"]
        raise InputError(f"{p}: no gyro topic ({', '.join(names)}; topics read: "
                         f"{', '.join(have)})")
    # Raw sensors first, then the highest rate, then the lowest instance.
    d = min(found, key=lambda d: (d.name not in RAW, -rates[(d.name, d.multi_id)], d.multi_id))
    name = d.name
    why = ("`imu`" if topic else "raw gyro at the highest rate" if name in RAW
           else "no raw gyro topic in the log")
    gyro_f, acc_f = TOPICS.get(name, (("x", "y", "z"), None))
    # "timestamp" too: a damaged format definition can rename or drop it.
    missing = [f for f in ("timestamp", *gyro_f) if f not in d.data]
    if missing:
        raise InputError(f"{p}: topic {name}: no field {missing[0]!r}")
    t = np.asarray(d.data["timestamp"], dtype=float) * 1e-6
    chans = {f"gyro_{ax}_rad_s": np.asarray(d.data[f], dtype=float)
             for ax, f in zip("xyz", gyro_f, strict=True)}
    if acc_f and all(f in d.data for f in acc_f):
        chans.update({f"accel_{ax}_m_s2": np.asarray(d.data[f], dtype=float)
                      for ax, f in zip("xyz", acc_f, strict=True)})
    warns = []
    if getattr(ulog, "file_corrupt", getattr(ulog, "_file_corrupt", False)):
        warns.append("file corrupt or cut short: data up to the damage kept")
    choice = (f"topic {name} instance {d.multi_id} ({rates[(name, d.multi_id)]:.0f} Hz; {why}), "
              f"fields {', '.join(gyro_f)}; candidates: {cands}")
    return finish(str(p), t, chans, {"format": "ulog", "topic": name,
                                     "multi_id": str(d.multi_id), "choice": choice,
                                     "candidates": cands}, warns)

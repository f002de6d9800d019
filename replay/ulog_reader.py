"""PX4 ULog (.ulg) gyro traces, through pyulog.

Topics, best first: vehicle_angular_velocity (xyz, rad/s, the controller's filtered
rates), sensor_combined (gyro_rad, accelerometer_m_s2), sensor_gyro (x, y, z rad/s, raw
sensor). ULog timestamps are microseconds since boot.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from replay.common import finish
from sim.errors import InputError
from telemetry.trace import Trace

TOPICS = {
    "vehicle_angular_velocity": (("xyz[0]", "xyz[1]", "xyz[2]"), None),
    "sensor_combined": (("gyro_rad[0]", "gyro_rad[1]", "gyro_rad[2]"),
                        ("accelerometer_m_s2[0]", "accelerometer_m_s2[1]",
                         "accelerometer_m_s2[2]")),
    "sensor_gyro": (("x", "y", "z"), None),
}


def read_ulog(path: str | Path, topic: str | None = None, multi_id: int = 0) -> Trace:
    """The gyro of a ULog file (first topic of TOPICS present, or `topic`)."""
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
    by_name = {(d.name, d.multi_id): d for d in ulog.data_list}
    for name in names:
        d = by_name.get((name, multi_id))
        if d is None:
            continue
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
        return finish(str(p), t, chans, {"format": "ulog", "topic": name,
                                         "multi_id": str(multi_id)}, warns)
    have = sorted({d.name for d in ulog.data_list}) or ["none"]
    raise InputError(f"{p}: no gyro topic ({', '.join(names)}; topics read: "
                     f"{', '.join(have)})")

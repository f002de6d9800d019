"""MAVLink telemetry logs (.tlog) and ArduPilot DataFlash logs (.bin), through pymavlink.

A .tlog is a sequence of (8-byte big-endian microseconds since 1970, one MAVLink 1 or 2
frame), as MAVProxy and QGroundControl write it. The frames are parsed with the MAVLink
2 ``common`` dialect module directly (it reads MAVLink 1 frames too), so the result does
not depend on the MAVLINK20/MAVLINK_DIALECT environment that `mavutil` reads at import.

Gyro sources, best first (the first one present is used unless `source` names one):
HIGHRES_IMU (rad/s, float), SCALED_IMU/SCALED_IMU2/SCALED_IMU3 (mrad/s, int16: clips at
+-32.767 rad/s; samples at the limit are counted), RAW_IMU (ArduPilot sends it in
mrad/s; other stacks send raw counts: flagged in metadata), ATTITUDE (roll/pitch/
yawspeed, rad/s). Time is the vehicle's own stamp (time_usec or time_boot_ms); the log's
receive stamps only serve when it is zero. DataFlash: IMU (GyrX/Y/Z rad/s, AccX/Y/Z
m/s^2, TimeUS; instance I) or GYR.
"""

from __future__ import annotations

import contextlib
import os
import struct
import sys
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import common as mavlink2

from replay.common import finish
from sim.errors import InputError
from telemetry.trace import Trace

TLOG_SOURCES = ("HIGHRES_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3", "RAW_IMU",
                "ATTITUDE")
_MILLI = 1e-3
_INT16_LIMIT = 32767


def _sample(msg) -> tuple[float | None, list[float], list[float]]:
    """(vehicle time s or None, gyro rad/s, accel m/s^2 or []) of one IMU message."""
    name = msg.get_type()
    if name == "HIGHRES_IMU":
        return (msg.time_usec * 1e-6 or None, [msg.xgyro, msg.ygyro, msg.zgyro],
                [msg.xacc, msg.yacc, msg.zacc])
    if name == "ATTITUDE":
        return (msg.time_boot_ms * 1e-3 or None, [msg.rollspeed, msg.pitchspeed, msg.yawspeed],
                [])
    # SCALED_IMU*: mrad/s and milli-g; RAW_IMU (ArduPilot): the same scaling.
    t = msg.time_usec * 1e-6 if name == "RAW_IMU" else msg.time_boot_ms * 1e-3
    g = [msg.xgyro * _MILLI, msg.ygyro * _MILLI, msg.zgyro * _MILLI]
    a = [v * _MILLI * 9.80665 for v in (msg.xacc, msg.yacc, msg.zacc)]
    return (t or None, g, a)


def read_tlog(path: str | Path, source: str | None = None) -> Trace:
    """Gyro (and accel) of a .tlog; a cut-short or corrupt tail is counted, not fatal."""
    p = Path(path)
    try:
        size = os.path.getsize(p)
        fh = open(p, "rb")  # noqa: SIM115
    except OSError as exc:
        raise InputError(f"{p}: cannot open: {exc.strerror}") from None
    mav = mavlink2.MAVLink(None)
    mav.robust_parsing = True
    wanted = set(TLOG_SOURCES) if source is None else {source}
    per: dict[str, list[tuple[float, float, list[float], list[float]]]] = {}
    n_bad = 0
    first_bad = -1
    counts: dict[str, int] = {}
    with fh:
        while True:
            stamp_at = fh.tell()
            raw = fh.read(8)
            if len(raw) < 8:
                if raw:
                    n_bad += 1
                    first_bad = first_bad if first_bad >= 0 else stamp_at
                break
            wall_s = struct.unpack(">Q", raw)[0] * 1e-6
            msg = None
            while msg is None:
                n = mav.bytes_needed()
                chunk = fh.read(n)
                if not chunk:
                    break
                try:
                    msg = mav.parse_char(chunk)
                except mavlink2.MAVError:
                    msg = None
                    n_bad += 1
                    first_bad = first_bad if first_bad >= 0 else fh.tell()
                    break
            if msg is None:
                if fh.tell() >= size:
                    if mav.buf_len() or fh.tell() > stamp_at + 8:
                        n_bad += 1  # the last frame was cut short
                        first_bad = first_bad if first_bad >= 0 else stamp_at
                    break
                continue
            name = msg.get_type()
            if name == "BAD_DATA":
                n_bad += 1
                first_bad = first_bad if first_bad >= 0 else stamp_at
                continue
            counts[name] = counts.get(name, 0) + 1
            if name in wanted:
                t, g, a = _sample(msg)
                per.setdefault(name, []).append((t if t is not None else float("nan"), wall_s,
                                                 g, a))
    chosen = next((s for s in TLOG_SOURCES if s in per and s in wanted), None)
    if chosen is None:
        seen = ", ".join(f"{k} x{v}" for k, v in sorted(counts.items())) or "none"
        raise InputError(f"{p}: no gyro messages ({source or ', '.join(TLOG_SOURCES)}) in "
                         f"{size} bytes (messages seen: {seen}"
                         + (f"; first bad data at byte {first_bad}" if first_bad >= 0 else "")
                         + ")")
    rows = per[chosen]
    t_s = np.array([r[0] for r in rows])
    time_source = "vehicle"
    if not np.all(np.isfinite(t_s)):
        t_s = np.array([r[1] for r in rows])
        time_source = "tlog receive time"
    gyro = np.array([r[2] for r in rows], dtype=float)
    chans = {f"gyro_{ax}_rad_s": gyro[:, i] for i, ax in enumerate("xyz")}
    if rows[0][3]:
        acc = np.array([r[3] for r in rows], dtype=float)
        chans.update({f"accel_{ax}_m_s2": acc[:, i] for i, ax in enumerate("xyz")})
    warns = []
    if n_bad:
        warns.append(f"{n_bad} corrupt or cut-short frames skipped (first at byte {first_bad})")
    cands = ", ".join(f"{k} x{len(v)}" for k, v in per.items())
    why = "`imu`" if source else "best source present (order: " + ", ".join(TLOG_SOURCES) + ")"
    meta = {"format": "tlog", "message": chosen, "time_source": time_source,
            "choice": f"message {chosen} ({why}; time from the {time_source} stamps); "
                      f"candidates: {cands}", "candidates": cands,
            "frames_bad": str(n_bad), "message_counts": str(counts)}
    if chosen.startswith("SCALED_IMU"):
        clipped = int(np.count_nonzero(np.abs(gyro) >= _INT16_LIMIT * _MILLI))
        meta["gyro_clipped"] = str(clipped)
        if clipped:
            warns.append(f"{clipped} {chosen} gyro values at the int16 limit (+-32.767 rad/s)")
    if chosen == "RAW_IMU":
        meta["raw_imu_scaling"] = "assumed mrad/s and milli-g (ArduPilot); raw counts elsewhere"
    return finish(str(p), t_s, chans, meta, warns)


def read_dataflash(path: str | Path, source: str | None = None, instance: int = 0) -> Trace:
    """Gyro and accel of an ArduPilot DataFlash .bin (IMU or GYR messages, instance I)."""
    from pymavlink import DFReader

    p = Path(path)
    try:
        with open(p, "rb") as fh:
            head = fh.read(3)
    except OSError as exc:
        raise InputError(f"{p}: cannot open: {exc.strerror}") from None
    if head[:2] != b"\xa3\x95":
        # Checked here: pymavlink's native indexer would print one line per bad byte.
        raise InputError(f"{p}: not a DataFlash log: bad record header {head[:2].hex() or 'none'}"
                         " at byte 0 (expected a395)")
    sink = _BadHeaderSink()
    with contextlib.redirect_stderr(sink):  # DFReader prints one line per bad byte
        return _read_dataflash(p, DFReader, sink, source, instance)


@contextlib.contextmanager
def _descriptor_2_silenced():
    """File descriptor 2 to the null device: pymavlink's compiled indexer (dfindexer)
    writes one "bad header" line per bad byte straight to it, past sys.stderr (a damaged
    log would flood the terminal). What it would have said is recomputed from its index
    (`_index_gaps`). A pipe cannot take it: the indexer holds the GIL while it writes,
    so a thread draining the pipe would never run once the pipe was full."""
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no descriptor 2 (an embedded interpreter)
        yield
        return
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 2)
    os.close(null)
    try:
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def _index_gaps(log) -> tuple[int, int | None]:
    """(bytes outside every indexed record, offset of the first): the bytes the indexer
    skipped as bad headers. From DFReader's own index (`offsets` and `formats`), so no
    more memory than the reader already holds."""
    offsets, formats = getattr(log, "offsets", None), getattr(log, "formats", {})
    if offsets is None:
        return 0, None
    starts, lengths = [], []
    for mtype, where in enumerate(offsets):
        if len(where) and mtype in formats:
            starts.append(np.asarray(where, dtype=np.int64))
            lengths.append(np.full(len(where), int(formats[mtype].len), dtype=np.int64))
    if not starts:
        return 0, None
    start = np.concatenate(starts)
    order = np.argsort(start, kind="stable")
    start = start[order]
    end = np.concatenate(lengths)[order] + start
    prev_end = np.concatenate([[0], np.maximum.accumulate(end)[:-1]])
    gap = np.maximum(start - prev_end, 0)
    bad = np.flatnonzero(gap)
    if not bad.size:
        return 0, None
    return int(gap.sum()), int(prev_end[bad[0]])


class _BadHeaderSink:
    """Counts the bad bytes DFReader reports on stderr: "bad header 0x.. 0x.. at N" while
    indexing, "Skipped N bad bytes in log at offset M" while reading (first offset kept)."""

    def __init__(self) -> None:
        self.count = 0
        self.first: str | None = None

    def write(self, text: str) -> int:
        words = text.split()
        if text.startswith("bad header") and words:
            self.count += 1
            self.first = self.first or words[-1]
        elif text.startswith("Skipped") and len(words) > 8:
            # "Skipped N bad bytes in log at offset M, type=..."
            self.count += int(words[1]) if words[1].isdigit() else 1
            self.first = self.first or words[8].rstrip(",")
        return len(text)

    def flush(self) -> None:
        pass


def _read_dataflash(p: Path, DFReader, sink: _BadHeaderSink, source: str | None,
                    instance: int) -> Trace:
    try:
        with _descriptor_2_silenced():
            log = DFReader.DFReader_binary(str(p), zero_time_base=True)
    except OSError as exc:
        raise InputError(f"{p}: cannot open: {exc.strerror}") from None
    except Exception as exc:  # pymavlink raises bare exceptions on bad headers
        raise InputError(f"{p}: not a DataFlash log: {exc}") from None
    types = [source] if source else ["IMU", "GYR"]
    rows: dict[str, list[list[float]]] = {}
    while True:
        try:
            m = log.recv_match(type=types)
        except Exception as exc:  # a corrupt record: keep what came before
            rows.setdefault("__error__", []).append([float(log.offset)])
            del exc
            break
        if m is None:
            break
        if getattr(m, "I", 0) != instance:
            continue
        name = m.get_type()
        fields = ("TimeUS", "GyrX", "GyrY", "GyrZ") + (("AccX", "AccY", "AccZ") if name == "IMU"
                                                       else ())
        # A damaged FMT record can define IMU/GYR without the columns read here; pymavlink
        # then raises AttributeError on access, which must not escape as such.
        missing = [f for f in fields if f not in m.get_fieldnames()]
        if missing:
            raise InputError(f"{p}: {name} record at byte {log.offset}: no field "
                             f"{missing[0]!r} (its FMT record defines "
                             f"{', '.join(m.get_fieldnames()) or 'none'})")
        try:  # a FMT with more columns than format letters, or text where numbers belong
            acc = [float(m.AccX), float(m.AccY), float(m.AccZ)] if name == "IMU" else \
                [np.nan] * 3
            rows.setdefault(name, []).append([float(m.TimeUS) * 1e-6, float(m.GyrX),
                                              float(m.GyrY), float(m.GyrZ), *acc])
        except (AttributeError, IndexError, TypeError, ValueError) as exc:
            raise InputError(f"{p}: {name} record at byte {log.offset}: unreadable field "
                             f"({type(exc).__name__}: {str(exc)[:60]})") from None
    # The index's gaps are the bad bytes the indexer reported; a read that scans them
    # again prints "Skipped" lines for the same bytes: the larger of the two, not the sum.
    gaps, first_gap = _index_gaps(log)
    if gaps > sink.count:
        sink.count, sink.first = gaps, str(first_gap)
    err = rows.pop("__error__", None)
    chosen = next((s for s in types if s in rows), None)
    bad = (f"; {sink.count} bad record headers, first at byte {sink.first}" if sink.count
           else "")
    if chosen is None:
        raise InputError(f"{p}: no gyro messages ({', '.join(types)}, instance {instance})"
                         f" in {os.path.getsize(p)} bytes{bad}")
    a = np.asarray(rows[chosen], dtype=float)
    chans = {f"gyro_{ax}_rad_s": a[:, 1 + i] for i, ax in enumerate("xyz")}
    if chosen == "IMU":
        chans.update({f"accel_{ax}_m_s2": a[:, 4 + i] for i, ax in enumerate("xyz")})
    warns = [f"corrupt record at byte {int(err[0][0])}: rest of file skipped"] if err else []
    if sink.count:
        warns.append(f"{sink.count} bytes of bad record headers skipped (first at byte "
                     f"{sink.first})")
    cands = ", ".join(f"{k} x{len(v)}" for k, v in rows.items())
    choice = (f"message {chosen} instance {instance} ({'`imu`' if source else 'IMU before GYR'}"
              f"); candidates: {cands}")
    return finish(str(p), a[:, 0], chans, {"format": "dataflash", "message": chosen,
                                           "instance": str(instance), "choice": choice,
                                           "candidates": cands}, warns)

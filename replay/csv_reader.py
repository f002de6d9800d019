"""CSV flight logs: a generic form with a column map, CATS IMU exports, Altus Metrum exports.

All three end in the same Trace: ``t_s`` (s), ``gyro_{x,y,z}_rad_s`` (rad/s; deg/s
converted here, once), ``accel_{x,y,z}_m_s2`` when present, and metadata (``format``,
``source``, counts of what was cleaned, ``phases`` for a flight-phase column).

- CATS (``ts,id,Ax,Ay,Az,Gx,Gy,Gz``): several IMUs interleaved by ``id``; gyro deg/s,
  accel m/s^2, ``ts`` in s. `read_cats` gives one Trace per IMU.
- Altus Metrum TeleMega/EasyMega (``#``-prefixed header line): ``time`` (s),
  ``gyro_roll/pitch/yaw`` (deg/s, mapped to x/y/z: roll is the long axis, as x is in
  the simulation's body frame), ``accel_x/y/z`` (m/s^2), ``acceleration`` (the axial
  accelerometer, m/s^2, kept as ``axial_accel_m_s2``), ``state_name`` (flight phases).
- Generic: a header row and a map ``t=time,gx=gyro_x:deg_s,...`` (keys t, gx, gy, gz,
  ax, ay, az, phase; unit suffixes ``:s|ms|us`` for time, ``:rad_s|deg_s`` for gyro,
  ``:m_s2|g`` for accel). Without a map, a time column named t_s/time/ts/timestamp and
  burnout's own channel names are recognised.

Rows are streamed (one at a time) into typed arrays, never held as text; a row with too
few cells or a non-numeric cell is dropped and counted; empty cells and 'nan' are
missing values.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import json
from array import array
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from replay.common import DEG, G0_M_S2, finish
from sim.errors import InputError
from telemetry.trace import Trace

TIME_NAMES = ("t_s", "time", "ts", "timestamp", "time_s")
_TIME_SCALE = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
_GYRO_SCALE = {"rad_s": 1.0, "deg_s": DEG}
_ACCEL_SCALE = {"m_s2": 1.0, "g": G0_M_S2}
_KEY_CHANNEL = {"gx": "gyro_x_rad_s", "gy": "gyro_y_rad_s", "gz": "gyro_z_rad_s",
                "ax": "accel_x_m_s2", "ay": "accel_y_m_s2", "az": "accel_z_m_s2"}
_MISSING = {"", "nan", "NaN", "NAN", "-nan", "null", "NULL", "None"}


@dataclass(frozen=True)
class ColumnMap:
    """Which CSV column feeds which channel, and the factor to SI for each."""

    time: str
    time_scale: float
    channels: dict[str, tuple[str, float]]  # channel name -> (column, factor to SI)
    phase: str | None = None
    time_unit_given: bool = False  # False: a ms/us/ns time column is recognised and converted


def parse_column_map(text: str) -> ColumnMap:
    """Parse ``t=time,gx=gyro_x:deg_s,...`` (see the module docstring). InputError if bad,
    with origin ``"columns"`` (the argument of `read_csv` and `load_recording`)."""
    time: tuple[str, float] | None = None
    time_given = False
    chans: dict[str, tuple[str, float]] = {}
    phase = None
    for item in filter(None, (s.strip() for s in text.split(","))):
        key, sep, rest = item.partition("=")
        col, _, unit = rest.partition(":")
        key, col, unit = key.strip(), col.strip(), unit.strip()
        if not sep or not col:
            raise InputError(f"expected KEY=COLUMN[:UNIT], got {item!r}", origin="columns")
        if key == "t":
            if unit and unit not in _TIME_SCALE:
                raise InputError(f"time unit must be s, ms or us, got {unit!r}",
                                 origin="columns")
            time = (col, _TIME_SCALE[unit or "s"])
            time_given = bool(unit)
        elif key in ("gx", "gy", "gz"):
            if unit and unit not in _GYRO_SCALE:
                raise InputError(f"{key}: gyro unit must be rad_s or deg_s, got {unit!r}",
                                 origin="columns")
            chans[_KEY_CHANNEL[key]] = (col, _GYRO_SCALE[unit or "rad_s"])
        elif key in ("ax", "ay", "az"):
            if unit and unit not in _ACCEL_SCALE:
                raise InputError(f"{key}: accel unit must be m_s2 or g, got {unit!r}",
                                 origin="columns")
            chans[_KEY_CHANNEL[key]] = (col, _ACCEL_SCALE[unit or "m_s2"])
        elif key == "phase":
            phase = col
        else:
            raise InputError(f"unknown key {key!r} (t, gx, gy, gz, ax, ay, az, phase)",
                             origin="columns")
    if time is None:
        raise InputError("no time column given (t=COLUMN)", origin="columns")
    return ColumnMap(time[0], time[1], chans, phase, time_given)


CATS_MAP = ColumnMap("ts", 1.0, {
    "gyro_x_rad_s": ("Gx", DEG), "gyro_y_rad_s": ("Gy", DEG), "gyro_z_rad_s": ("Gz", DEG),
    "accel_x_m_s2": ("Ax", 1.0), "accel_y_m_s2": ("Ay", 1.0), "accel_z_m_s2": ("Az", 1.0)})
ALTUS_MAP = ColumnMap("time", 1.0, {
    "gyro_x_rad_s": ("gyro_roll", DEG), "gyro_y_rad_s": ("gyro_pitch", DEG),
    "gyro_z_rad_s": ("gyro_yaw", DEG), "accel_x_m_s2": ("accel_x", 1.0),
    "accel_y_m_s2": ("accel_y", 1.0), "accel_z_m_s2": ("accel_z", 1.0),
    "axial_accel_m_s2": ("acceleration", 1.0)}, phase="state_name")


def _open_rows(path: Path) -> tuple[list[str], Iterator[list[str]], io.TextIOBase]:
    try:
        fh = open(path, newline="", encoding="utf-8-sig", errors="replace")  # noqa: SIM115
    except OSError as exc:
        raise InputError(f"{path}: cannot open: {exc.strerror}") from None
    reader = _rows(path, csv.reader(fh))
    try:
        header = next(reader, None)
    except InputError:
        fh.close()
        raise
    if not header:
        fh.close()
        raise InputError(f"{path}: line 1: empty file (expected a header row)")
    header = [h.strip() for h in header]
    if header[0].startswith("#"):
        header[0] = header[0][1:].strip()
    return header, reader, fh


def _rows(path: Path, reader) -> Iterator[list[str]]:
    """The csv module's rows, its errors (a field past the size limit, as an unclosed
    quote gives) as InputError naming the line."""
    while True:
        try:
            row = next(reader)
        except StopIteration:
            return
        except csv.Error as exc:
            raise InputError(f"{path}: line {reader.line_num}: {exc}") from None
        yield row


def sniff(path: str | Path) -> str:
    """'cats', 'altus' or 'csv' from a file's header line."""
    p = Path(path)
    header, _, fh = _open_rows(p)
    fh.close()
    names = set(header)
    if {"ts", "id", "Gx", "Gy", "Gz"} <= names:
        return "cats"
    if {"time", "gyro_roll", "gyro_pitch", "gyro_yaw"} <= names:
        return "altus"
    return "csv"


def _auto_map(path: Path, header: list[str]) -> ColumnMap:
    tcol = next((h for h in header if h in TIME_NAMES), None)
    if tcol is None:
        raise InputError(f"{path}: line 1: no time column (expected one of "
                         f"{', '.join(TIME_NAMES)}, or give `columns=t=COLUMN,...`)")
    chans: dict[str, tuple[str, float]] = {}
    for h in header:
        if h == tcol:
            continue
        if h.startswith("body_rate_") and h.endswith("_rad_s"):  # burnout simulate's truth
            chans.setdefault(h.replace("body_rate_", "gyro_"), (h, 1.0))
        elif h.endswith("_deg_s"):
            chans[h[: -len("_deg_s")] + "_rad_s"] = (h, DEG)
        else:
            chans[h] = (h, 1.0)
    # a name that says seconds is trusted; others (time, ts, timestamp) may hold ms or us
    return ColumnMap(tcol, 1.0, chans, time_unit_given=tcol in ("t_s", "time_s"))


def _read(path: Path, cmap: ColumnMap | None, fmt: str, group_col: str | None = None,
          extra: tuple[str, ...] = ()) -> dict[str, Trace]:
    header, reader, fh = _open_rows(path)
    with fh:
        if cmap is None:
            cmap = _auto_map(path, header)
        index = {h: i for i, h in enumerate(header)}
        cmap = _with_extra(cmap, tuple(c for c in extra if c in index))  # those it has
        wanted = [cmap.time, *(c for c, _ in cmap.channels.values())]
        for col in wanted + ([cmap.phase] if cmap.phase else []):
            if col not in index:
                raise InputError(f"{path}: line 1: no column {col!r} (header: "
                                 f"{', '.join(header[:12])}{' ...' if len(header) > 12 else ''})")
        cols = [index[c] for c in wanted]
        icol_g = index[group_col] if group_col else None
        iphase = index[cmap.phase] if cmap.phase else None
        need = max(cols + [i for i in (icol_g, iphase) if i is not None]) + 1
        cut_tail = _cut_short(path)
        # One array('d') per column and group: 8 bytes a value, not a Python float each.
        groups: dict[str, tuple[list, list[str]]] = {}
        bad_rows = 0
        first_bad = ""
        nan = float("nan")
        fast = _fast_numeric(path, cols) if icol_g is None and iphase is None else None
        if fast is not None:
            if cut_tail and fast.shape[0] > 1:
                fast = fast[:-1]
            else:
                cut_tail = False
            groups[""] = ([fast[:, j] for j in range(fast.shape[1])], [])
        last_key: str | None = None
        lineno = 1
        for lineno, row in enumerate(reader if fast is None else (), start=2):
            last_key = None
            if not row or (row[0].startswith("#")):
                continue
            if len(row) < need:
                bad_rows += 1
                first_bad = first_bad or f"line {lineno}: {len(row)} cells, expected {need}"
                continue
            vals = []
            try:
                for i in cols:
                    cell = row[i].strip()
                    vals.append(nan if cell in _MISSING else float(cell))
            except ValueError:
                bad_rows += 1
                first_bad = first_bad or (f"line {lineno}, column {header[i]!r}: "
                                          f"not a number: {row[i][:20]!r}")
                continue
            key = row[icol_g].strip() if icol_g is not None else ""
            g = groups.get(key)
            if g is None:
                g = groups[key] = ([array("d") for _ in cols], [])
            for col_arr, v in zip(g[0], vals, strict=True):
                col_arr.append(v)
            if iphase is not None:
                g[1].append(row[iphase].strip())
            last_key = key
        tail_warning = ""
        if cut_tail and fast is None and last_key is not None and len(groups[last_key][0][0]) > 1:
            # The last line has no newline: the logger stopped mid-row, so its last cell
            # may be cut ("25.82" read as "2"): never trust it.
            for col_arr in groups[last_key][0]:
                col_arr.pop()
            if iphase is not None:
                groups[last_key][1].pop()
            tail_warning = (f"last row (line {lineno}) cut short (no newline, its last cell "
                            "shorter than the column's): dropped")
        elif cut_tail and fast is not None:
            tail_warning = ("last row cut short (no newline, its last cell shorter than the "
                            "column's): dropped")
    if not groups:
        raise InputError(f"{path}: no readable rows" + (f" (first bad: {first_bad})"
                                                        if first_bad else ""))
    out = {}
    for key, (arrays, phase_names) in groups.items():
        t = np.asarray(arrays[0], dtype=float) * cmap.time_scale
        chans = {name: np.asarray(arrays[j + 1], dtype=float) * factor
                 for j, (name, (_, factor)) in enumerate(cmap.channels.items())}
        meta = {"format": fmt, "source": str(path), "rows_bad": str(bad_rows),
                "choice": f"time {cmap.time!r}, " + ", ".join(
                    f"{n} {c!r}" for n, (c, _f) in cmap.channels.items())}
        warns = [f"{bad_rows} unreadable rows dropped (first: {first_bad})"] if bad_rows else []
        if tail_warning:
            warns.append(tail_warning)
        if key:
            meta["imu"] = key
        if phase_names:
            order = np.argsort(t, kind="stable")
            ok = order[np.isfinite(t[order])]
            trans, last = [], None
            for i in ok:
                if phase_names[i] and phase_names[i] != last:
                    trans.append((float(t[i]), phase_names[i]))
                    last = phase_names[i]
            meta["phases"] = json.dumps(trans)
        out[key] = finish(str(path), t, chans, meta, warns,
                          time_unit_known=cmap.time_unit_given)
    return out


def _cut_short(path: Path) -> bool:
    """True when the last row looks cut short: the file does not end with a newline and
    that row has fewer cells than the rows before it, or its last cell is under half the
    usual length, or has fewer decimals than that column always has ("25.82" cut to "2").
    A complete last row without a newline (common) is kept."""
    try:
        with open(path, "rb") as fh:
            fh.seek(0, 2)
            size = fh.tell()
            if size == 0:
                return False
            fh.seek(max(0, size - 65536))
            tail = fh.read()
    except OSError:
        return False
    if tail.endswith((b"\n", b"\r")):
        return False
    lines = [ln.rstrip(b"\r") for ln in tail.split(b"\n")]
    prev = [ln for ln in lines[1:-1] if ln and not ln.startswith(b"#")][-200:]
    if len(prev) < 3:
        return False
    cells = [ln.split(b",") for ln in prev]
    last = lines[-1].split(b",")
    width = int(np.median([len(c) for c in cells]))
    if len(last) < width:
        return True
    col = [c[-1].strip() for c in cells if len(c) == len(last)]
    if not col:
        return False
    cell = last[-1].strip()
    if len(cell) < 0.5 * float(np.median([len(c) for c in col])):
        return True
    decimals = {len(c.partition(b".")[2]) if b"." in c else -1 for c in col}
    if len(decimals) == 1:
        d = decimals.pop()
        return (len(cell.partition(b".")[2]) if b"." in cell else -1) < d
    return False


def _fast_numeric(path: Path, cols: list[int]) -> np.ndarray | None:
    """All-numeric files through numpy's C parser (some 20x faster than the csv module);
    None on any irregularity (empty cell, garbage, short row) so that the row-by-row
    path handles and counts it."""
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=1, usecols=cols, dtype=float,
                          ndmin=2, comments="#", quotechar='"', encoding="utf-8")
    except (ValueError, IndexError, UnicodeDecodeError):
        return None
    return data if data.shape[0] else None


def _with_extra(cmap: ColumnMap, extra: tuple[str, ...]) -> ColumnMap:
    """`cmap` reading the further columns `extra` too (as channels of the same name)."""
    if not extra:
        return cmap
    known = {c for c, _ in cmap.channels.values()}
    more = {c: (c, 1.0) for c in extra if c not in known and c not in cmap.channels}
    return dataclasses.replace(cmap, channels={**cmap.channels, **more})


def read_cats(path: str | Path, extra: tuple[str, ...] = ()) -> dict[str, Trace]:
    """A CATS IMU export: one Trace per IMU id (``IMU0``, ``IMU1``, ...), in file order.
    `extra` names further columns to read as channels (those the file has)."""
    traces = _read(Path(path), CATS_MAP, "cats", group_col="id", extra=extra)
    counts = json.dumps({k: len(v) for k, v in traces.items()})
    for tr in traces.values():
        tr.metadata["imu_sample_counts"] = counts
    return traces


def read_altus(path: str | Path, extra: tuple[str, ...] = ()) -> Trace:
    """An Altus Metrum TeleMega/EasyMega CSV export (see the module docstring); `extra`
    names further columns (``height``, ``pressure``...) to read as channels."""
    return _read(Path(path), ALTUS_MAP, "altus", extra=extra)[""]


def read_generic(path: str | Path, columns: str | ColumnMap | None = None,
                 extra: tuple[str, ...] = ()) -> Trace:
    """A CSV with a header, mapped by `columns` (text or ColumnMap) or recognised by name;
    `extra` names further columns to read as channels."""
    cmap = parse_column_map(columns) if isinstance(columns, str) else columns
    p = Path(path)
    if cmap is None:
        header, _, fh = _open_rows(p)
        fh.close()
        cmap = _auto_map(p, header)
    if not any(c.startswith("gyro_") for c in cmap.channels):
        found = ", ".join(c for _, (c, _f) in cmap.channels.items()) or "none"
        raise InputError(f"{p}: no gyro column (expected gyro_x_rad_s, gyro_y_rad_s, "
                         f"gyro_z_rad_s, *_deg_s or a `columns` map with gx, gy, gz; "
                         f"found: {found[:200]})")
    return _read(p, cmap, "csv", extra=extra)[""]

"""Playback: re-emit a recording's MAVLink frames, byte for byte, with their original timing.

Sources: a burnout MCAP (the `/mavlink/frames` channel holds every frame exactly as it
was sent, with its simulated send time `t_s`) or a MAVLink telemetry log (.tlog: each
frame preceded by an 8-byte big-endian microsecond timestamp, as MAVProxy and
QGroundControl write it).
Frames go out on the same pacer and transports as `burnout run`: frame i is due at
t0 + (t_i - t_start) / speed on the monotonic clock. A tlog's frames are split by their
MAVLink length fields (v1 0xFE, v2 0xFD with the signature flag); they are forwarded as
recorded, CRC and all, so a corrupt frame in the log reaches the ground station as it
was (that is what a replay of a bad link should do).

A recording made by a ground station (a MAVProxy or QGroundControl .tlog) also holds
the station's own frames: `ground_station_frames` finds them (system id 255, any system
whose HEARTBEAT says MAV_TYPE_GCS, component 190 = MAV_COMP_ID_MISSIONPLANNER) so that
`burnout play` can leave them out. `resequence_frames` renumbers the frames of each
(system, component) consecutively, for recordings made before burnout numbered its
frames (every frame had sequence number 0).
"""

from __future__ import annotations

import base64
import struct
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from sim.errors import InputError
from telemetry.links import Link
from telemetry.mavlink_frames import frame_header, resequence
from telemetry.pacing import Pacer

_TICK_HZ = 1e6  # the pacer's index is the frame time in microseconds
GCS_SYSIDS = frozenset({255})  # QGroundControl, MAVProxy, Mission Planner by default
GCS_COMPID = 190  # MAV_COMP_ID_MISSIONPLANNER: "component for the GCS"
MAV_TYPE_GCS = 6
HEARTBEAT_ID = 0


@dataclass(frozen=True)
class Frame:
    """One recorded frame: its send time (s, as recorded) and its bytes."""

    t_s: float
    data: bytes


@dataclass(frozen=True)
class PlaybackStats:
    """What a playback did: frames sent (per pass), send failures, late frames, passes."""

    frames: int
    sent: int
    failed: int
    late: int
    max_lateness_s: float
    passes: int


def frames_from_mcap(path: str | Path) -> list[Frame]:
    """The `/mavlink/frames` channel of a burnout MCAP, in send order."""
    from telemetry.mcap_reader import read_messages

    try:
        rows = read_messages(path, topics=["/mavlink/frames"])
    except InputError as exc:  # names the file and the byte offset already
        raise InputError(f"{exc}; a file cut short can be recovered first "
                         "(docs/mcap-recovery.md)") from None
    frames = []
    for i, (_topic, log_time_ns, msg) in enumerate(rows):
        # The send time is the simulated time the frame carries (t_s): the log time is the
        # wall clock of the run, which a run at --speed 4 compressed. Log time only for a
        # recording without t_s.
        t_s = msg.get("t_s") if isinstance(msg, dict) else None
        t = float(t_s) if isinstance(t_s, int | float) else log_time_ns / 1e9
        try:
            frames.append(Frame(t, base64.b64decode(msg["data"], validate=True)))
        except (KeyError, ValueError, TypeError):
            raise InputError(f"{path}: /mavlink/frames message {i}: expected base64 'data'") \
                from None
    if not frames:
        raise InputError(f"{path}: no /mavlink/frames channel "
                         "(recorded without a MAVLink endpoint?)")
    return frames


def frames_from_tlog(path: str | Path) -> tuple[list[Frame], int]:
    """Frames of a .tlog and the number of trailing bytes that did not form a whole frame.

    A record whose magic byte is neither MAVLink 1 nor 2 stops the read there: the rest of
    the file cannot be framed without guessing. Raises InputError when nothing is framed.
    """
    blob = Path(path).read_bytes()
    frames: list[Frame] = []
    pos = 0
    while pos + 8 < len(blob):
        (t_us,) = struct.unpack_from(">Q", blob, pos)
        magic = blob[pos + 8]
        if magic == 0xFE and pos + 9 < len(blob):
            size = 8 + blob[pos + 9]
        elif magic == 0xFD and pos + 11 < len(blob):
            signed = blob[pos + 10] & 0x01
            size = 12 + blob[pos + 9] + (13 if signed else 0)
        else:
            break
        end = pos + 8 + size
        if end > len(blob):
            break
        frames.append(Frame(t_us / 1e6, blob[pos + 8:end]))
        pos = end
    if not frames:
        raise InputError(f"{path}: byte {pos}: expected a tlog record (8-byte timestamp, "
                         "then a MAVLink frame starting 0xFE or 0xFD)")
    return frames, len(blob) - pos


def load_frames(path: str | Path) -> tuple[list[Frame], str]:
    """Frames of a recording, and a note on anything left unread ('' when none)."""
    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    if p.suffix.lower() == ".mcap":
        return frames_from_mcap(p), ""
    if p.suffix.lower() == ".tlog":
        frames, rest = frames_from_tlog(p)
        return frames, (f"{p}: {rest} trailing bytes after frame {len(frames)} could not be "
                        "framed and were not played" if rest else "")
    raise InputError(f"{p}: expected a .mcap (burnout run) or .tlog recording")


def _heartbeat_type(data: bytes) -> int | None:
    # HEARTBEAT payload: custom_mode (uint32), then type (uint8).
    offset = 10 if data[:1] == b"\xfd" else 6
    return data[offset + 4] if len(data) > offset + 4 else None


def ground_station_frames(frames: Sequence[Frame]) -> list[bool]:
    """For each frame, whether a ground station sent it (see the module docstring)."""
    gcs_systems = set(GCS_SYSIDS)
    headers = [frame_header(f.data) for f in frames]
    for f, h in zip(frames, headers, strict=True):
        if h is not None and h[3] == HEARTBEAT_ID and _heartbeat_type(f.data) == MAV_TYPE_GCS:
            gcs_systems.add(h[1])
    return [h is not None and (h[1] in gcs_systems or h[2] == GCS_COMPID) for h in headers]


def vehicle_frames(frames: Sequence[Frame]) -> tuple[list[Frame], int]:
    """The frames not sent by a ground station, and how many were left out."""
    gcs = ground_station_frames(frames)
    kept = [f for f, g in zip(frames, gcs, strict=True) if not g]
    return kept, len(frames) - len(kept)


def resequence_frames(frames: Sequence[Frame]) -> tuple[list[Frame], int]:
    """Frames renumbered 0, 1, 2... (mod 256) per (system, component), CRC recomputed,
    and how many could not be (a message id the common dialect lacks: no CRC extra;
    they are kept as recorded). Every link gets every frame, so one numbering serves
    all links. A signed frame loses its signature (it covers the sequence number)."""
    next_seq: dict[tuple[int, int], int] = {}
    out: list[Frame] = []
    kept = 0
    for f in frames:
        h = frame_header(f.data)
        new = None
        if h is not None:
            key = (h[1], h[2])
            seq = next_seq.get(key, 0)
            new = resequence(f.data, seq)
            if new is not None:
                next_seq[key] = (seq + 1) % 256
        if new is None:
            kept += 1
            new = f.data
        out.append(Frame(f.t_s, new))
    return out, kept


def select(frames: Sequence[Frame], start_s: float | None, end_s: float | None) -> list[Frame]:
    """Frames with start <= t - t_first <= end (times relative to the first frame, s)."""
    if not frames:
        return []
    t_first = frames[0].t_s
    lo = -1.0 if start_s is None else start_s
    hi = float("inf") if end_s is None else end_s
    return [f for f in frames if lo <= f.t_s - t_first <= hi]


def play(frames: Sequence[Frame], links: Sequence[Link], *, speed: float | None = 1.0,
         loop: bool = False, stop: threading.Event | None = None) -> PlaybackStats:
    """Send every frame to every link at its recorded spacing divided by `speed`
    (None: as fast as possible). With `loop`, start again after the last frame until
    `stop` is set. Answers from the peers are read and discarded (a recording cannot
    answer them)."""
    if not frames:
        raise InputError("playback: no frames in the selected window")
    stop = stop or threading.Event()
    t_first = frames[0].t_s
    sent = failed = late = passes = 0
    max_late = 0.0
    while not stop.is_set():
        pacer = Pacer(_TICK_HZ, speed, late_threshold_s=None if speed is None else 1e-3)
        pacer.start()
        try:
            for frame in frames:
                if stop.is_set():
                    break
                pacer.wait(round((frame.t_s - t_first) * _TICK_HZ))
                for link in links:
                    if link.send(frame.data):
                        sent += 1
                    else:
                        failed += 1
                    link.poll()
        finally:
            pacer.stop()  # this thread's timer slack and slice back
        passes += 1
        late += pacer.late
        max_late = max(max_late, pacer.max_lateness_s)
        if not loop:
            break
    return PlaybackStats(len(frames), sent, failed, late, max_late, passes)

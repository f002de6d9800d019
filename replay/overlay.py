"""The Rerun overlay: recorded and simulated gyro traces on one timeline, in an .rrd file.

Entity paths (timeline ``time``, a duration in seconds on the simulation's time base):

    /recorded/gyro/{x,y,z}    recorded gyro, rad/s (after alignment)
    /simulated/gyro/{x,y,z}   simulated gyro, rad/s (when a simulation is given)
    /residual/gyro/{x,y,z}    recorded - simulated, rad/s
    /envelope/{recorded,simulated}  coning envelope (see replay.metrics)
    /envelope/threshold       the threshold line
    /spectrum/{recorded,simulated}/{x,y,z}  dominant frequency per STFT segment, Hz
    /phases                   flight-phase transitions and burnout (TextLog)
    /metrics                  the metrics table (TextDocument, static)

The blueprint has one TimeSeriesView per axis (recorded, simulated, residual), one for
the envelope and one for the dominant frequency, and a text log of the phases. All
series go through `rr.send_columns` (one call per series), never one `rr.log` per
sample. rerun is imported here only.
"""

from __future__ import annotations

import contextlib
import subprocess
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray

Array = NDArray[np.float64]
AXES = ("x", "y", "z")
COLORS = {"recorded": (31, 119, 180), "simulated": (255, 127, 14), "residual": (120, 120, 120),
          "threshold": (214, 39, 40)}


@dataclass(frozen=True)
class OverlayData:
    """What the overlay draws; arrays on `t_s` (s) unless they carry their own times."""

    t_s: Array
    recorded: dict[str, Array]           # axis -> rad/s
    simulated: dict[str, Array] | None   # axis -> rad/s
    envelope_recorded: Array
    envelope_simulated: Array | None
    envelope_unit: str
    threshold: float
    spectrum: dict[str, tuple[Array, Array]]  # "recorded/x" -> (times s, Hz)
    phases: list[tuple[float, str]]
    metrics_text: str
    title: str = "burnout replay"


def _series(rec: rr.RecordingStream, path: str, t: Array, y: Array) -> int:
    ok = np.isfinite(y)  # a gap in the data stays a gap, not a NaN point
    if not np.any(ok):
        return 0
    rr.send_columns(path, indexes=[rr.TimeColumn("time", duration=t[ok])],
                    columns=rr.Scalars.columns(scalars=y[ok]), recording=rec)
    return int(np.count_nonzero(ok))


def _style(rec: rr.RecordingStream, path: str, name: str, color: tuple[int, int, int]) -> None:
    rr.log(path, rr.SeriesLines(colors=[color], names=[name], widths=[1.0]), static=True,
           recording=rec)


def blueprint(has_sim: bool) -> rrb.Blueprint:
    """One TimeSeriesView per axis, then envelope and dominant frequency, then phases."""
    views = []
    for ax in AXES:
        contents = [f"/recorded/gyro/{ax}"]
        if has_sim:
            contents += [f"/simulated/gyro/{ax}", f"/residual/gyro/{ax}"]
        views.append(rrb.TimeSeriesView(origin="/", contents=contents, name=f"gyro {ax} (rad/s)"))
    views.append(rrb.TimeSeriesView(origin="/envelope", name="coning envelope"))
    views.append(rrb.TimeSeriesView(origin="/spectrum", name="dominant frequency (Hz)"))
    side = rrb.Vertical(rrb.TextLogView(origin="/phases", name="phases"),
                        rrb.TextDocumentView(origin="/metrics", name="metrics"))
    return rrb.Blueprint(rrb.Horizontal(rrb.Vertical(*views), side, column_shares=[4, 1]),
                         collapse_panels=True)


def write_rrd(data: OverlayData, path: str | Path, application_id: str = "burnout_replay"
              ) -> dict[str, int]:
    """Write the overlay to `path`; returns samples sent per entity path."""
    rec = rr.RecordingStream(application_id)
    rec.save(str(path), default_blueprint=blueprint(data.simulated is not None))
    counts: dict[str, int] = {}
    t = data.t_s
    for ax in AXES:
        if ax in data.recorded:
            p = f"/recorded/gyro/{ax}"
            _style(rec, p, f"recorded {ax}", COLORS["recorded"])
            counts[p] = _series(rec, p, t, data.recorded[ax])
        if data.simulated is not None and ax in data.simulated:
            p = f"/simulated/gyro/{ax}"
            _style(rec, p, f"simulated {ax}", COLORS["simulated"])
            counts[p] = _series(rec, p, t, data.simulated[ax])
            if ax in data.recorded:
                p = f"/residual/gyro/{ax}"
                _style(rec, p, f"residual {ax}", COLORS["residual"])
                counts[p] = _series(rec, p, t, data.recorded[ax] - data.simulated[ax])
    unit = data.envelope_unit
    _style(rec, "/envelope/recorded", f"recorded ({unit})", COLORS["recorded"])
    counts["/envelope/recorded"] = _series(rec, "/envelope/recorded", t, data.envelope_recorded)
    if data.envelope_simulated is not None:
        _style(rec, "/envelope/simulated", f"simulated ({unit})", COLORS["simulated"])
        counts["/envelope/simulated"] = _series(rec, "/envelope/simulated", t,
                                                data.envelope_simulated)
    _style(rec, "/envelope/threshold", f"threshold {data.threshold:g} {unit}", COLORS["threshold"])
    counts["/envelope/threshold"] = _series(rec, "/envelope/threshold", t[[0, -1]],
                                            np.full(2, data.threshold))
    for key, (ts, hz) in data.spectrum.items():
        p = f"/spectrum/{key}"
        counts[p] = _series(rec, p, ts, hz)
    if data.phases:
        ts = np.array([p[0] for p in data.phases])
        rr.send_columns("/phases", indexes=[rr.TimeColumn("time", duration=ts)],
                        columns=rr.TextLog.columns(text=[p[1] for p in data.phases]),
                        recording=rec)
        counts["/phases"] = len(data.phases)
    rr.log("/metrics", rr.TextDocument(data.metrics_text, media_type="text/plain"),
           static=True, recording=rec)
    rec.flush()
    rec.disconnect()
    return counts


def rerun_executable() -> str:
    """The `rerun` command shipped with rerun-sdk (beside this Python, or on PATH)."""
    import shutil
    import sys

    beside = Path(sys.executable).parent / "rerun"
    if beside.exists():
        return str(beside)
    found = shutil.which("rerun")
    if found is None:
        raise FileNotFoundError("the 'rerun' command (from rerun-sdk) is not installed")
    return found


def serve_rrd(path: str | Path, web_port: int, grpc_port: int,
              bind: str = "127.0.0.1") -> subprocess.Popen[bytes]:
    """Serve a recording to the web viewer at http://BIND:WEB_PORT (the viewer loads it from
    the gRPC proxy at GRPC_PORT). Runs until stopped with `stop_server`.

    The `rerun` command is a wrapper that starts the viewer binary as its child, so the
    server gets a session of its own and is stopped as a process group: stopping the
    wrapper alone leaves the binary serving (and spinning a core) forever.
    """
    return subprocess.Popen([rerun_executable(), "--serve-web", str(path), "--bind", bind,
                             "--web-viewer-port", str(web_port), "--port", str(grpc_port)],
                            start_new_session=True)


def stop_server(proc: subprocess.Popen[bytes], grace_s: float = 5.0) -> None:
    """Stop a `serve_rrd` server and every process it started (TERM, then KILL)."""
    import os
    import signal

    for sig in (signal.SIGTERM, signal.SIGKILL):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        try:
            proc.wait(timeout=grace_s)
            # The wrapper is gone; its children may not be yet: the group signal reaches them.
        except subprocess.TimeoutExpired:
            continue
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)


def web_viewer_url(web_port: int, grpc_port: int) -> str:
    """The page that opens the served recording. The recording's address must say
    'localhost' (the server's own form): with '127.0.0.1' the viewer page never finishes
    loading (seen with rerun-sdk 0.41 in headless Chromium)."""
    return (f"http://127.0.0.1:{web_port}/?url=rerun%2Bhttp%3A%2F%2Flocalhost%3A{grpc_port}"
            "%2Fproxy")


def spawn_viewer(path: str | Path) -> subprocess.Popen[bytes]:
    """Open a recording in the native viewer (needs a display)."""
    return subprocess.Popen([rerun_executable(), str(path)])

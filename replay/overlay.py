"""The Rerun overlay: recorded and simulated gyro traces on one timeline, in an .rrd file.

Entity paths (timeline ``time``, a duration in seconds on the simulation's time base):

    /recorded/gyro/{x,y,z}    recorded gyro, rad/s (after alignment); with several
                              recordings /recorded/<name>/gyro/{x,y,z}, one per file
    /simulated/gyro/{x,y,z}   simulated gyro, rad/s (when a simulation is given)
    /residual/gyro/{x,y,z}    recorded - simulated, rad/s (/residual/<name>/... likewise)
    /band/gyro/{x,y,z}/{lo,hi}  the 5 and 95 % of the simulated band (--vary), rad/s
    /envelope/{recorded,simulated,<name>}  coning envelope (see replay.metrics)
    /envelope/threshold       the threshold line
    /spectrum/{recorded,simulated}/{x,y,z}  dominant frequency per STFT segment, Hz
    /spectrogram/recorded/{x,y,z}  short-time power spectrum (static image: frequency
                              up, time right, dB), its axes described in .../axes
    /channels/<name>          further numeric channels (--channels)
    /flight/{recorded,simulated}/{altitude,speed,accel}  with a whole-flight simulation
                              (replay.flight_compare): altitude above the pad (m), climb
                              rate (m/s), axial acceleration (m/s^2), both on the
                              simulation's time base after the alignment; with several
                              recordings /flight/<name>/... per file
    /phases                   flight-phase transitions and burnout (TextLog)
    /metrics                  the metrics report (markdown code block, static): source,
                              choices, alignment and confidence, table, warnings

The blueprint has one TimeSeriesView per axis (recorded, simulated, residual), one for
the envelope and one for the dominant frequency, and a text log of the phases. All
series go through `rr.send_columns` (one call per series), never one `rr.log` per
sample. rerun is imported here only.
"""

from __future__ import annotations

import contextlib
import subprocess
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from numpy.typing import NDArray

Array = NDArray[np.float64]
AXES = ("x", "y", "z")
COLORS = {"recorded": (31, 119, 180), "simulated": (255, 127, 14), "residual": (120, 120, 120),
          "threshold": (214, 39, 40), "band": (255, 187, 120)}
FLIGHT_UNITS = {"altitude": "m", "speed": "m/s", "accel": "m/s^2"}
FLIGHT_NAMES = {"altitude": "altitude above the pad", "speed": "climb rate",
                "accel": "axial acceleration"}
_PALETTE = ((44, 160, 44), (148, 103, 189), (140, 86, 75), (227, 119, 194), (23, 190, 207),
            (188, 189, 34), (127, 127, 127))


@dataclass(frozen=True)
class OtherFlight:
    """A further recording drawn over the same simulation (`OverlayData.others`)."""

    label: str
    t_s: Array
    recorded: dict[str, Array]           # axis -> rad/s
    simulated: dict[str, Array] | None   # the simulation on this flight's time base
    envelope: Array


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
    label: str = "recorded"              # the (first) recording's name, for legends
    others: tuple[OtherFlight, ...] = ()
    band: tuple[Array, dict[str, Array], dict[str, Array], str] | None = None  # t, lo, hi, label
    spectrograms: dict[str, tuple[Array, Array, Array]] = field(default_factory=dict)
    channels: dict[str, tuple[Array, Array]] = field(default_factory=dict)  # name -> (t, y)
    # "recorded/altitude", "simulated/speed", "<name>/accel" ... -> (t, y)
    flight: dict[str, tuple[Array, Array]] = field(default_factory=dict)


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


def entity_name(label: str) -> str:
    """A recording's label as one entity path part (letters, digits, '_', '-', '.')."""
    return "".join(ch if ch.isalnum() or ch in "_-." else "_" for ch in label) or "flight"


def _flight_paths(data: OverlayData) -> list[str]:
    """The prefix under /recorded and /residual of each flight ("" for a single one)."""
    if not data.others:
        return [""]
    return ["/" + entity_name(data.label)] + ["/" + entity_name(o.label) for o in data.others]


def blueprint(has_sim: bool, data: OverlayData | None = None) -> rrb.Blueprint:
    """One TimeSeriesView per axis, then envelope, dominant frequency, channels and the
    spectrograms; phases and metrics at the side."""
    prefixes = _flight_paths(data) if data is not None else [""]
    views: list[rrb.Container | rrb.View] = []
    for ax in AXES:
        contents = [f"/recorded{p}/gyro/{ax}" for p in prefixes]
        if has_sim:
            contents += [f"/simulated/gyro/{ax}"] + [f"/residual{p}/gyro/{ax}" for p in prefixes]
        if data is not None and data.band is not None:
            contents += [f"/band/gyro/{ax}/**"]
        views.append(rrb.TimeSeriesView(origin="/", contents=contents, name=f"gyro {ax} (rad/s)"))
    views.append(rrb.TimeSeriesView(origin="/envelope", name="coning envelope"))
    spectra: list[rrb.View] = [rrb.TimeSeriesView(origin="/spectrum",
                                                  name="dominant frequency (Hz)")]
    if data is not None:
        # Tabs: each spectrogram gets the panel's whole size when picked.
        spectra += [rrb.Spatial2DView(origin=f"/spectrogram/{key}",
                                      name=f"spectrogram {key.split('/')[-1]} (Hz up, time right)")
                    for key in data.spectrograms]
    views.append(rrb.Tabs(*spectra) if len(spectra) > 1 else spectra[0])
    if data is not None and data.flight:
        for q, unit in FLIGHT_UNITS.items():
            paths = [f"/flight/{k}" for k in data.flight if k.endswith("/" + q)]
            if paths:
                views.append(rrb.TimeSeriesView(origin="/", contents=paths,
                                                name=f"{FLIGHT_NAMES[q]} ({unit})"))
    if data is not None and data.channels:
        views.append(rrb.TimeSeriesView(origin="/channels", name="other channels"))
    side = rrb.Vertical(rrb.TextLogView(origin="/phases", name="phases"),
                        rrb.TextDocumentView(origin="/metrics", name="metrics"),
                        row_shares=[1, 3])
    return rrb.Blueprint(rrb.Horizontal(rrb.Vertical(*views), side, column_shares=[3, 2]),
                         collapse_panels=True)


def _gray(power: Array) -> np.ndarray:
    """A spectrogram (freq x time power) as an 8-bit image, dB scaled over 60 dB, low
    frequencies at the bottom."""
    db = 10 * np.log10(np.maximum(power, 1e-300))
    top = float(np.nanmax(db)) if np.isfinite(db).any() else 0.0
    img = np.clip((db - (top - 60.0)) / 60.0, 0.0, 1.0)[::-1]
    # Few frequency rows (a 0.5 s segment at 100 Hz has 26) would draw a thin stripe:
    # rows repeated to about half the width.
    rep = max(1, round(0.5 * img.shape[1] / max(1, img.shape[0])))
    return (255 * np.repeat(img, rep, axis=0)).astype(np.uint8)


def write_rrd(data: OverlayData, path: str | Path, application_id: str = "burnout_replay"
              ) -> dict[str, int]:
    """Write the overlay to `path`; returns samples sent per entity path."""
    rec = rr.RecordingStream(application_id)
    rec.save(str(path), default_blueprint=blueprint(data.simulated is not None, data))
    counts: dict[str, int] = {}
    flights = [(data.label, data.t_s, data.recorded, data.simulated)] + [
        (o.label, o.t_s, o.recorded, o.simulated) for o in data.others]
    for k, ((label, t, recd, simd), pre) in enumerate(zip(flights, _flight_paths(data),
                                                         strict=True)):
        color = COLORS["recorded"] if k == 0 else _PALETTE[(k - 1) % len(_PALETTE)]
        for ax in AXES:
            if ax in recd:
                p = f"/recorded{pre}/gyro/{ax}"
                _style(rec, p, f"{label} {ax}", color)
                counts[p] = _series(rec, p, t, recd[ax])
            if simd is not None and ax in simd and ax in recd:
                p = f"/residual{pre}/gyro/{ax}"
                _style(rec, p, f"residual {label} - simulated {ax}", COLORS["residual"])
                counts[p] = _series(rec, p, t, recd[ax] - simd[ax])
    t = data.t_s
    if data.simulated is not None:
        # The simulation on the union of the flights' windows: the first flight's base,
        # widened by the others' where they reach further.
        for ax in AXES:
            if ax in data.simulated:
                p = f"/simulated/gyro/{ax}"
                _style(rec, p, f"simulated {ax}", COLORS["simulated"])
                counts[p] = _series(rec, p, t, data.simulated[ax])
    if data.band is not None:
        tb, lo, hi, blabel = data.band
        for ax in AXES:
            if ax in lo:
                for name, vals in (("lo", lo[ax]), ("hi", hi[ax])):
                    p = f"/band/gyro/{ax}/{name}"
                    _style(rec, p, f"{blabel}: {'5' if name == 'lo' else '95'} % {ax}",
                           COLORS["band"])
                    counts[p] = _series(rec, p, tb, vals)
    unit = data.envelope_unit
    _style(rec, "/envelope/recorded", f"{data.label} ({unit})", COLORS["recorded"])
    counts["/envelope/recorded"] = _series(rec, "/envelope/recorded", t, data.envelope_recorded)
    for k, o in enumerate(data.others):
        p = f"/envelope/{entity_name(o.label)}"
        _style(rec, p, f"{o.label} ({unit})", _PALETTE[k % len(_PALETTE)])
        counts[p] = _series(rec, p, o.t_s, o.envelope)
    if data.envelope_simulated is not None:
        _style(rec, "/envelope/simulated", f"simulated ({unit})", COLORS["simulated"])
        counts["/envelope/simulated"] = _series(rec, "/envelope/simulated", t,
                                                data.envelope_simulated)
    _style(rec, "/envelope/threshold", f"threshold {data.threshold:g} {unit}", COLORS["threshold"])
    counts["/envelope/threshold"] = _series(rec, "/envelope/threshold", t[[0, -1]],
                                            np.full(2, data.threshold))
    for key, (ts, hz) in data.spectrum.items():
        p = f"/spectrum/{key}"
        _style(rec, p, f"dominant f {key.replace('recorded', data.label)}",
               COLORS["simulated"] if key.startswith("simulated") else COLORS["recorded"])
        counts[p] = _series(rec, p, ts, hz)
    for name, (ts, y) in data.channels.items():
        p = f"/channels/{entity_name(name)}"
        _style(rec, p, f"{data.label} {name}", COLORS["recorded"])
        counts[p] = _series(rec, p, ts, y)
    for key, (ts, y) in data.flight.items():
        p = f"/flight/{key}"
        who, _, q = key.rpartition("/")
        color = COLORS["simulated"] if who == "simulated" else COLORS["recorded"]
        _style(rec, p, f"{data.label if who == 'recorded' else who} {FLIGHT_NAMES[q]}", color)
        counts[p] = _series(rec, p, ts, y)
    for key, (ts, fs, power) in data.spectrograms.items():
        p = f"/spectrogram/{key}"
        rr.log(p, rr.Image(_gray(power), color_model="L"), static=True, recording=rec)
        rr.log(f"{p}/axes", rr.TextDocument(
            f"{key}: frequency 0 .. {fs[-1]:.1f} Hz upwards, time {ts[0]:.2f} .. {ts[-1]:.2f} s "
            "rightwards, power in dB over 60 dB"), static=True, recording=rec)
        counts[p] = int(power.shape[1])
    if data.phases:
        ts = np.array([p[0] for p in data.phases])
        rr.send_columns("/phases", indexes=[rr.TimeColumn("time", duration=ts)],
                        columns=rr.TextLog.columns(text=[p[1] for p in data.phases]),
                        recording=rec)
        counts["/phases"] = len(data.phases)
    # Markdown with the table in a code block: monospace, no wrapping of the columns.
    rr.log("/metrics", rr.TextDocument(f"```text\n{data.metrics_text}\n```",
                                       media_type="text/markdown"),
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

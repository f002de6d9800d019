"""MCAP recording of a run, off the real-time path, and recovery of a file cut short.

The real-time loop hands each sample (the Observation's values, the sensor readings,
the attitude, and the MAVLink frames sent since the previous sample) to a bounded
queue; a writer process turns them into JSON messages and writes them with
`mcap.Writer` (chunked, zstd). Every `flush_interval_s` the writer closes the chunk in
progress and flushes the file, so a kill -9 loses at most that much: `recover(path)` reads a
truncated file up to its last complete chunk and writes a valid copy.

Channels (all schema encoding "jsonschema", message encoding "json", so Foxglove opens
the file without plugins; log and publish times are simulated time since boot, ns):

    /truth           every Observation field (units in the names)
    /imu/gyro        gyro x, y, z (rad/s, body frame) and the yaw-gyro trace (rad)
    /imu/accel       specific force x, y, z, m/s^2, body frame
    /attitude        roll, pitch, yaw (rad, relative to the flight path) and quaternion
    /mavlink/frames  every MAVLink frame exactly as sent (base64), with its header
    /log             event lines (parameter changes, warnings)
    /link/faults     every injected link fault (`telemetry.faults.FaultEvent`): time,
                     endpoint, kind, the frame's index on that link, its MAVLink
                     sequence number and message id, and the kind's numbers

Metadata records: "scenario", "vehicle", "sensors" (preset and seed), "software",
"run" (rate, speed, links). If the queue is full, the sample is counted in `dropped`
(reported at the end), never silently lost.
If the parent dies (kill -9 of the emulator alone), the writer sees the pipe close
and still finishes the file; a kill of the whole process group leaves it truncated.
"""

from __future__ import annotations

import base64
import contextlib
import json
import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from mcap.writer import CompressionType, Writer

if TYPE_CHECKING:  # the writer process need not import the model (half a second)
    from sim.instruments import ImuSample
    from sim.model import Observation
    from telemetry.attitude import Attitude

TOPICS = ("/truth", "/imu/gyro", "/imu/accel", "/attitude", "/mavlink/frames", "/log",
          "/link/faults")


def _schema(title: str, props: dict[str, dict]) -> dict:
    return {"title": title, "type": "object", "properties": props, "required": list(props)}


_NUM = {"type": "number"}
_INT = {"type": "integer"}
SCHEMAS: dict[str, tuple[str, dict]] = {
    "/truth": ("burnout.Truth", {}),  # properties: the Observation fields, see truth_schema
    "/imu/gyro": (
        "burnout.Gyro",
        _schema(
            "burnout.Gyro",
            {"t_s": _NUM, "x_rad_s": _NUM, "y_rad_s": _NUM, "z_rad_s": _NUM,
             "yaw_gyro_rad": _NUM},
        ),
    ),
    "/imu/accel": (
        "burnout.Accel",
        _schema("burnout.Accel", {"t_s": _NUM, "x_m_s2": _NUM, "y_m_s2": _NUM, "z_m_s2": _NUM}),
    ),
    "/attitude": (
        "burnout.Attitude",
        _schema(
            "burnout.Attitude",
            {"t_s": _NUM, "roll_rad": _NUM, "pitch_rad": _NUM, "yaw_rad": _NUM,
             "q": _schema("q", {"w": _NUM, "x": _NUM, "y": _NUM, "z": _NUM})},
        ),
    ),
    "/mavlink/frames": (
        "burnout.MavlinkFrame",
        _schema(
            "burnout.MavlinkFrame",
            {"t_s": _NUM, "name": {"type": "string"}, "msgid": _INT, "seq": _INT,
             "sysid": _INT, "compid": _INT, "mavlink_version": _INT,
             "data": {"type": "string", "contentEncoding": "base64"}},
        ),
    ),
    "/log": ("burnout.Log", _schema("burnout.Log", {"t_s": _NUM, "text": {"type": "string"}})),
    "/link/faults": (
        "burnout.LinkFault",
        {"title": "burnout.LinkFault", "type": "object",
         "properties": {"t_s": _NUM, "endpoint": {"type": "string"},
                        "kind": {"type": "string"}, "frame": _INT, "seq": _INT, "msgid": _INT,
                        "delay_s": _NUM, "bits": _NUM, "behind": _NUM, "queued_bytes": _NUM,
                        "bytes": _NUM},
         "required": ["t_s", "endpoint", "kind", "frame", "seq", "msgid"]},
    ),
}


def truth_schema(names: tuple[str, ...]) -> dict:
    """JSON schema of /truth: one number per Observation field."""
    return _schema("burnout.Truth", {n: _NUM for n in names})


def frame_header(frame: bytes) -> dict[str, int]:
    """msgid, seq, sysid, compid and version from a MAVLink 1 or 2 frame's header."""
    if frame[:1] == b"\xfd" and len(frame) >= 10:
        return {"mavlink_version": 2, "seq": frame[4], "sysid": frame[5], "compid": frame[6],
                "msgid": int.from_bytes(frame[7:10], "little")}
    if frame[:1] == b"\xfe" and len(frame) >= 6:
        return {"mavlink_version": 1, "seq": frame[2], "sysid": frame[3], "compid": frame[4],
                "msgid": frame[5]}
    return {"mavlink_version": 0, "seq": 0, "sysid": 0, "compid": 0, "msgid": -1}


def _f(x: object) -> float | None:
    v = float(x)  # type: ignore[arg-type]
    return v if math.isfinite(v) else None  # JSON has no NaN


@dataclass(frozen=True)
class RecorderStats:
    """What the writer did: messages per topic, samples dropped (queue full), chunks."""

    path: str
    messages: dict[str, int]
    dropped: int
    error: str | None


class McapRecorder:
    """Write a run to an MCAP file from a writer process. Call `close()` to finalise.

    The real-time thread only appends plain tuples of floats to a bounded deque. A
    sender thread ships them in batches over a pipe (the write releases the GIL) to a
    child process that does the JSON encoding, compression and file writes, so the
    recording never holds the real-time loop's GIL for long. The child ignores SIGINT
    and SIGTERM (Ctrl-C reaches the whole process group): it finishes the file when
    told to, or when the pipe closes because the parent died.
    """

    def __init__(
        self,
        path: str | Path,
        metadata: dict[str, dict[str, str]],
        *,
        queue_size: int = 20000,
        chunk_size: int = 512 * 1024,
        flush_interval_s: float = 0.5,
        batch_interval_s: float = 0.02,
        on_error: Callable[[str], None] | None = None,
    ) -> None:
        import multiprocessing as mp

        from sim.model import Observation

        self._names = Observation.names()
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with open(self.path, "wb"):  # fail here, in the caller, if it cannot be written
            pass
        ctx = mp.get_context("spawn")  # no fork of a threaded process
        self._conn, child_conn = ctx.Pipe(duplex=True)
        self._proc = ctx.Process(
            target=_writer_main, name="mcap-writer", daemon=True,
            args=(child_conn, str(self.path), metadata, chunk_size, flush_interval_s,
                  self._names),
        )
        self._proc.start()
        child_conn.close()
        # Wait until the writer is up (imports, file header): its start-up must not
        # compete with the first seconds of the real-time run.
        if not self._conn.poll(60) or self._conn.recv() != "ready":
            raise OSError("the MCAP writer process did not start")
        self._deque: deque = deque()
        self._queue_size = queue_size
        self._batch_interval_s = batch_interval_s
        self._frames: list[tuple[float, bytes, str]] = []
        self._logs: list[tuple[float | None, object]] = []
        self.dropped = 0
        self.dropped_events = 0  # frames, log lines and faults of dropped samples
        self.counts = dict.fromkeys(TOPICS, 0)
        self.error: str | None = None
        self.on_error = on_error
        self._result: dict | None = None  # the writer's final report, if it came early
        self._closing = threading.Event()
        self._closed = False
        self._thread = threading.Thread(target=self._send_loop, name="mcap-sender", daemon=True)
        self._thread.start()

    # ----- real-time side (cheap: no encoding here) -------------------------------

    def frame(self, t_s: float, frame: bytes, name: str) -> None:
        """A MAVLink frame as sent; goes out with the next sample (or at close)."""
        self._frames.append((t_s, frame, name))

    def log(self, t_s: float, text: str) -> None:
        """An event line for the /log channel."""
        self._logs.append((t_s, text))

    def fault(self, event: dict[str, object]) -> None:
        """An injected link fault for the /link/faults channel (goes with the next sample)."""
        self._logs.append((None, event))

    def sample(self, index: int, obs: Observation, rd: ImuSample, att: Attitude) -> None:
        """Queue one sample with the frames and log lines gathered since the last one."""
        if self._result is not None:  # the writer stopped (a full disk): nothing to queue
            self.dropped += 1
            self._frames, self._logs = [], []
            return
        if len(self._deque) >= self._queue_size:
            self.dropped += 1  # the writer is behind: counted and reported, never silent
            # The frames and events of a dropped sample go too: bounded memory.
            self.dropped_events += len(self._frames) + len(self._logs)
            self._frames, self._logs = [], []
            return
        values = tuple([float(getattr(obs, n)) for n in self._names])
        self._deque.append((index, values, rd.gyro_rad_s, rd.accel_m_s2, rd.yaw_gyro_rad,
                            (att.roll_rad, att.pitch_rad, att.yaw_rad), att.q,
                            self._frames, self._logs))
        self._frames, self._logs = [], []

    def close(self) -> RecorderStats:
        """Send what is queued, let the writer finish the file, and collect its counts."""
        if not self._closed:
            self._closed = True
            if self._frames or self._logs:
                self._deque.append((None, None, None, None, None, None, None,
                                    self._frames, self._logs))
            self._closing.set()
            self._thread.join()
            try:
                if self._result is not None:
                    self.counts.update(self._result.get("counts", {}))
                    self.error = self._result.get("error")
                elif self._conn.poll(30):
                    result = self._conn.recv()
                    self.counts.update(result.get("counts", {}))
                    self.error = result.get("error")
                else:
                    self.error = "writer process did not answer"
            except (EOFError, OSError) as exc:
                self.error = f"writer process lost: {exc}"
            self._proc.join(10)
            self._conn.close()
        return RecorderStats(str(self.path), dict(self.counts), self.dropped, self.error)

    def _send_loop(self) -> None:
        import pickle

        while True:
            done = self._closing.wait(self._batch_interval_s)
            batch = []
            while self._deque:
                batch.append(self._deque.popleft())
            if self._result is None and self._conn.poll(0):
                # The writer reports before the end only when it failed (a full disk):
                # say so now; the run goes on without a recording.
                with contextlib.suppress(EOFError, OSError):
                    self._result = self._conn.recv()
                self._result = self._result or {"error": "writer process lost"}
                self.error = self._result.get("error") or "writer process stopped"
                if self.on_error is not None:
                    self.on_error(self.error)
            if self._result is not None:
                self.dropped += sum(1 for item in batch if item[0] is not None)
                if done and not self._deque:
                    return
                continue
            if batch:
                try:
                    self._conn.send_bytes(pickle.dumps(batch, pickle.HIGHEST_PROTOCOL))
                except OSError as exc:  # writer died: keep the run going, report at the end
                    self.error = f"writer process lost: {exc}"
                    self.dropped += sum(1 for item in batch if item[0] is not None)
            if done and not self._deque:
                break
        with contextlib.suppress(OSError):
            self._conn.send_bytes(b"")  # end of data


def _writer_main(conn, path: str, metadata: dict[str, dict[str, str]], chunk_size: int,
                 flush_interval_s: float, names: tuple[str, ...]) -> None:
    """Child process: receive batches, write the MCAP file, report counts at the end."""
    import pickle
    import signal
    import time

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    error = None
    counts = dict.fromkeys(TOPICS, 0)
    try:
        # The close of the file is inside the try: on a full disk it fails too.
        with open(path, "wb") as f:
            w = _Writer(f, metadata, chunk_size, counts, names)
            conn.send("ready")
            last_flush = time.monotonic()
            try:
                while True:
                    if conn.poll(flush_interval_s):
                        try:
                            data = conn.recv_bytes()
                        except EOFError:  # the parent died: finish what we have
                            break
                        if not data:
                            break
                        for item in pickle.loads(data):
                            w.item(item)
                    now = time.monotonic()
                    if now - last_flush >= flush_interval_s:
                        # Close the chunk and push it to the OS: survives a kill -9.
                        w.writer.flush()
                        last_flush = now
                w.writer.finish()
            except Exception as exc:  # disk full and the like: reported to the parent
                error = f"{type(exc).__name__}: {exc}"
                # Report at once (the parent tells the user while the run goes on).
                with contextlib.suppress(OSError):
                    conn.send({"counts": counts, "error": error})
                    conn = None
    except OSError as exc:
        error = error or f"{type(exc).__name__}: {exc}"
    if conn is None:
        return
    with contextlib.suppress(OSError):
        conn.send({"counts": counts, "error": error})


class _Writer:
    """The MCAP side: schemas, channels, metadata, and one sample tuple at a time."""

    def __init__(self, f, metadata: dict[str, dict[str, str]], chunk_size: int,
                 counts: dict[str, int], names: tuple[str, ...]) -> None:
        self.writer = Writer(f, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self.writer.start(profile="", library="burnout")
        self.channels: dict[str, int] = {}
        for topic, (name, schema) in SCHEMAS.items():
            if topic == "/truth":
                schema = truth_schema(names)
            sid = self.writer.register_schema(name, "jsonschema", json.dumps(schema).encode())
            self.channels[topic] = self.writer.register_channel(topic, "json", sid)
        for name, data in metadata.items():
            self.writer.add_metadata(name, {k: str(v) for k, v in data.items()})
        f.flush()
        self.counts = counts
        self.names = names

    def add(self, topic: str, t_s: float, seq: int, obj: dict) -> None:
        ns = max(0, round(t_s * 1e9))
        self.writer.add_message(self.channels[topic], ns, json.dumps(obj).encode(), ns, seq)
        self.counts[topic] += 1

    def item(self, item: tuple) -> None:
        index, values, g, a, yaw_trace, euler, q, frames, logs = item
        for t_s, frame, name in frames:
            hdr = frame_header(frame)
            self.add("/mavlink/frames", t_s, self.counts["/mavlink/frames"], {
                "t_s": t_s, "name": name, **hdr,
                "data": base64.b64encode(frame).decode(),
            })
        for t_s, text in logs:
            if t_s is None:  # a fault event (a dict): see McapRecorder.fault
                self.add("/link/faults", text["t_s"], self.counts["/link/faults"], text)
            else:
                self.add("/log", t_s, self.counts["/log"], {"t_s": t_s, "text": text})
        if index is None:
            return
        truth = {n: _f(v) for n, v in zip(self.names, values, strict=True)}
        t = truth["t_s"]
        self.add("/truth", t, index, truth)
        self.add("/imu/gyro", t, index, {"t_s": t, "x_rad_s": _f(g[0]), "y_rad_s": _f(g[1]),
                                         "z_rad_s": _f(g[2]), "yaw_gyro_rad": _f(yaw_trace)})
        self.add("/imu/accel", t, index, {"t_s": t, "x_m_s2": _f(a[0]), "y_m_s2": _f(a[1]),
                                          "z_m_s2": _f(a[2])})
        w, x, y, z = q
        self.add("/attitude", t, index, {"t_s": t, "roll_rad": euler[0],
                                         "pitch_rad": euler[1], "yaw_rad": euler[2],
                                         "q": {"w": w, "x": x, "y": y, "z": z}})

"""MCAP recording of a run, off the real-time path; a valid file at every moment it can be.

The real-time loop hands each sample (the Observation's values, the sensor readings,
the attitude, and the MAVLink frames sent since the previous sample) to a bounded
queue; a writer process turns them into JSON messages (`telemetry.channels`: the
topics, schemas and message layout, shared with the live Foxglove server) and writes
them with `telemetry.mcap_writer.McapWriter` (chunked, zstd: the `mcap` library's file
byte for byte, at a third of its cost a message). Every `flush_interval_s` the writer
closes the chunk in progress and flushes the file, so a kill -9 loses at most that much
plus the samples still queued in the emulator (shipped every `batch_interval_s`, 0.1 s,
or every 32 samples when the loop hands them over itself):
`telemetry.mcap_reader.recover(path)` reads a truncated file up to its last complete
chunk and writes a valid copy.

Log and publish times are wall-clock Unix ns of the emission (`channels.WallClock`,
set by `set_time_origin` when sample 0 is due); the simulated time is the `t_s` field
of every message. Metadata records: "scenario", "vehicle", "sensors" (preset and seed),
"software", "run" (rate, speed, links), "time" (the origin and the log-time rule). If
the queue is full, the sample is counted in `dropped` (reported at the end), never
silently lost.

Never a file that is not MCAP: the constructor first puts a finished, empty recording
(header, schemas, channels, metadata, summary) in place atomically, so a run stopped
before its writer is up leaves a valid empty MCAP, not 0 bytes. The writer process
ignores SIGINT and SIGTERM (a Ctrl-C reaches the whole process group; one that kills it
while Python boots in it gets a new writer): it finishes the file when told to
(`close()`, safe to call from a signal handler and more than once), or when the pipe
closes because the parent died (kill -9 of the emulator alone); only a kill of the
whole process group leaves it truncated.
"""

from __future__ import annotations

import contextlib
import json
import os
import select
import signal
import socket
import struct
import sys
import threading
import time
import weakref
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from telemetry.channels import (
    TOPICS,
    Encoder,
    PendingEvents,
    WallClock,
    pack_sample,
    schemas,
)
from telemetry.scheduler import Yielder, run_in_background

if TYPE_CHECKING:  # the writer process need not import the model (half a second)
    from sim.instruments import ImuSample
    from sim.model import Observation
    from telemetry.attitude import Attitude

__all__ = ["TOPICS", "McapRecorder", "RecorderStats"]

_SIGNALS = {signal.SIGINT, signal.SIGTERM}
# Samples per pickled message to the writer (a few tens of us of the GIL each).
SEND_SLICE = 16
# Samples per message the real-time loop hands over itself (`McapRecorder.pump`: some
# 50 us of pickling, in the slack after a sample).
PUMP_ITEMS = 32
_LENGTH = struct.Struct("!i")
# The writer's niceness (with SCHED_BATCH): below the loop, so that where the two share a
# CPU the loop gets the larger share (a deadline's wake-up waiting behind the writer is
# bounded by WRITER_BURST_S and the loop's short slice, not by this); not so low that a
# busy host starves it (at 4 kHz it needs a fifth of a core; its queue holds 20 s at
# 1 kHz).
WRITER_NICE = 5
# The writer's longest stretch of work between two yields of the CPU (s). A SCHED_BATCH
# task that runs keeps its CPU against a waking task for the rest of its slice (1.4 ms
# on the project's VM, EEVDF): when the loop woke on the CPU where the writer was
# encoding a batch of 32 samples (2 ms) or compressing a chunk (2.7 ms), it waited.
# Measured with a stand-in on the 2-core VM, a bare 1 kHz loop's p99 lateness: 0.5-1.2
# ms beside 2 ms bursts every 30 ms, 0.2-0.4 ms beside 70 us bursts every 1 ms.
WRITER_BURST_S = 1e-4
# The writer holds what it receives until the next flush (every flush_interval_s, so what
# a flush puts on disk is still everything received) or this many bytes of it (about 250
# samples, a quarter of a second at 1 kHz), whichever comes first, and then encodes it in
# one stretch (yielding the CPU every WRITER_BURST_S). Encoding each batch of 32 samples as
# it came (every 32 ms at 1 kHz) cost the writer 7.4-9.5 % of a core at 1 kHz: the
# interpreter's code and data go cold between batches. With this cap, 6.2-7.1 % (ten runs
# in turns, docs/benchmarks.md, "seventh round"). Holding up to the flush (half a second,
# a 4 MiB cap) was cheaper still (5.8-7.5 %) but its 25 ms stretches made the loop's p99
# lateness worse (0.26-0.59 ms against 0.17-0.33 ms with this cap).
WRITER_BATCH_BYTES = 128 * 1024


@dataclass(frozen=True)
class RecorderStats:
    """What the writer did: messages per topic, samples dropped (queue full), chunks."""

    path: str
    messages: dict[str, int]
    dropped: int
    error: str | None


class McapRecorder(PendingEvents):
    """Write a run to an MCAP file from a writer process. Call `close()` to finalise.

    The real-time thread only appends plain tuples of floats to a bounded deque, which
    goes to a child process (the JSON encoding, compression and file writes) over a
    pipe: shipped by a sender thread in batches, or, `pumped`, by the real-time loop
    itself in its slack (`pump`: a paced run, so that no thread of ours competes with it
    for the GIL at a wake-up); `close` drains what is left either way.
    """

    def __init__(
        self,
        path: str | Path,
        metadata: dict[str, dict[str, str]],
        *,
        queue_size: int = 20000,
        chunk_size: int = 512 * 1024,
        flush_interval_s: float = 0.5,
        batch_interval_s: float = 0.1,
        on_error: Callable[[str], None] | None = None,
        clock: WallClock | None = None,
        pumped: bool = False,
    ) -> None:
        import multiprocessing as mp

        from sim.model import Observation

        self._names = Observation.names()
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # Until set_time_origin: now, so that even an empty recording has a real date.
        self.clock = clock or WallClock(time.time_ns())
        ctx = mp.get_context("spawn")  # no fork of a threaded process
        args = (str(self.path), metadata, chunk_size, flush_interval_s, self._names,
                self.clock)
        self._conn, self._proc = _spawn(ctx, args)
        try:
            # While the child boots: a finished empty recording in place, atomically (fails
            # here, in the caller, if the file cannot be written).
            write_empty(self.path, metadata, self._names, self.clock)
            for _attempt in range(3):
                if self._start_writer():
                    break
                # Killed while Python booted in it, before it could ignore signals: a
                # Ctrl-C reaches the whole process group. This process got it too and
                # will stop the run; a writer is needed to finish the file: once more.
                self._conn, self._proc = _spawn(ctx, args)
            else:
                raise OSError("the MCAP writer process was killed while starting")
        except BaseException:
            # A bad path, or a signal handler raising while we wait: the child sees the
            # pipe close and finishes (or never touches) the file.
            self._conn.close()
            self._proc.join(10)
            raise
        self._deque: deque = deque()
        self._queue_size = queue_size
        self._batch_interval_s = batch_interval_s
        PendingEvents.__init__(self)
        self.dropped = 0
        self.dropped_events = 0  # frames, log lines and faults of dropped samples
        self.counts = dict.fromkeys(TOPICS, 0)
        self.error: str | None = None
        self.on_error = on_error
        self._result: dict | None = None  # the writer's final report, if it came early
        self._closing = threading.Event()
        self._closed = False
        self._stats: RecorderStats | None = None
        self._thread = threading.Thread(target=self._send_loop, name="mcap-sender", daemon=True)
        # Pumped: the owner's loop hands the samples over (`pump`) until `close`, which
        # starts the sender thread to drain the rest; else the thread does it all along.
        self._pumped = pumped
        self._next_pump = 0.0
        self._out: memoryview | None = None  # a message to the writer, part sent
        self._out_samples = 0
        self._sock: socket.socket | None = None
        if pumped:
            self._sock = socket.socket(fileno=os.dup(self._conn.fileno()))
        else:
            self._thread.start()
        # A recorder never closed (an exception past the run's cleanup): at interpreter exit
        # close the pipe first, so that the writer sees it end, finishes the file and exits
        # (multiprocessing's own exit hook, registered earlier, runs after and joins it).
        weakref.finalize(self, self._conn.close)

    def _start_writer(self) -> bool:
        """Tell the booted writer to go and wait until it is up (imports, file header):
        its start-up must not compete with the first seconds of the real-time run.
        False if it died before it could say anything (a Ctrl-C kills Python while it
        boots, with exit code 1: KeyboardInterrupt in its site import)."""
        try:
            self._conn.send("go")
            answer = self._conn.recv() if self._conn.poll(60) else None
        except (EOFError, OSError):
            self._proc.join(10)
            self._conn.close()
            return False
        if answer == "ready":
            return True
        why = answer.get("error") if isinstance(answer, dict) else "no answer in 60 s"
        raise OSError(f"the MCAP writer process did not start: {why}")

    # ----- real-time side (cheap: no encoding here) -------------------------------

    def set_time_origin(self, origin_unix_ns: int, speed: float | None) -> None:
        """Wall-clock Unix time (ns) at which sample 0 is due, and the speed: log times
        are origin + t_s / speed from here on. Call before the first sample."""
        self.clock = WallClock(int(origin_unix_ns), speed)
        self._deque.append(("clock", self.clock))

    def sample(self, index: int, obs: Observation, rd: ImuSample, att: Attitude,
               flight: tuple | None = None, head: tuple | None = None) -> None:
        """Queue one sample with the frames and log lines gathered since the last one;
        `flight`: a whole flight's sample (`channels.pack_flight`) for its channels;
        `head`: its `channels.sample_head`, if computed ahead (telemetry.sample_prep)."""
        if self._result is not None or self._closed:  # writer stopped (a full disk), or closed
            self.dropped += 1
            self._frames, self._logs = [], []
            return
        if len(self._deque) >= self._queue_size:
            self.dropped += 1  # the writer is behind: counted and reported, never silent
            # The frames and events of a dropped sample go too: bounded memory.
            self.dropped_events += len(self._frames) + len(self._logs)
            self._frames, self._logs = [], []
            return
        self._deque.append(pack_sample(index, self._names, obs, rd, att, self._frames,
                                       self._logs, flight, head))
        self._frames, self._logs = [], []

    def close(self) -> RecorderStats:
        """Send what is queued, let the writer finish the file, and collect its counts.

        Idempotent, and safe from a signal handler: a call while a close is under way
        (a second Ctrl-C) returns at once; the writer process finishes the file anyway."""
        if self._closed:
            return self._stats or RecorderStats(str(self.path), dict(self.counts),
                                                self.dropped, self.error)
        self._closed = True
        if self._frames or self._logs:
            self._deque.append(pack_sample(None, self._names, None, None, None,
                                           self._frames, self._logs))
            self._frames, self._logs = [], []
        self._closing.set()
        if self._pumped:
            self._finish_pumping()
            self._thread.start()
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
        self._stats = RecorderStats(str(self.path), dict(self.counts), self.dropped, self.error)
        return self._stats

    # ----- the hand-over from the owner's loop (pumped) ----------------------------

    def pump(self, time_left: Callable[[], float]) -> None:
        """Hand queued samples to the writer from the calling (real-time) thread, never
        blocking: PUMP_ITEMS at a time once that many are queued or `batch_interval_s`
        has passed, when the caller is on time (`time_left()` > 0, its slack in s) or the
        queue is filling up; the message goes out as far as the socket takes it now and
        the rest at the next calls. No thread of ours then competes with the loop for the
        GIL (a busy one delays each of its wake-ups: sim.lookahead). A no-op unpumped."""
        if not self._pumped or self._closed:
            return
        if self._out is None:
            n = len(self._deque)
            if not n:
                return
            now = time.monotonic()
            if n < PUMP_ITEMS and now < self._next_pump:
                return
            if time_left() <= 0 and n < self._queue_size // 4:
                return
            self._next_pump = now + self._batch_interval_s
            self._check_writer()
            items = [self._deque.popleft() for _ in range(min(n, PUMP_ITEMS))]
            if self._result is not None:  # the writer stopped: counted, not sent
                self.dropped += _samples(items)
                return
            import pickle  # our own tuples to our own child (tests/test_security.py)

            data = pickle.dumps(items, pickle.HIGHEST_PROTOCOL)
            # multiprocessing.Connection's framing (what the writer's recv_bytes reads):
            # a 4-byte big-endian length, then the bytes.
            self._out = memoryview(_LENGTH.pack(len(data)) + data)
            self._out_samples = _samples(items)
        self._send_some()

    def _send_some(self) -> None:
        """Send what the socket takes of the message under way, without blocking. Signals
        are held meanwhile: a Ctrl-C's KeyboardInterrupt between the send and the record
        of how much went would make `close` send those bytes again."""
        assert self._sock is not None and self._out is not None
        held = _hold_signals()
        try:
            try:
                n = self._sock.send(self._out, socket.MSG_DONTWAIT)
            except (BlockingIOError, InterruptedError):
                n = 0
            except OSError as exc:  # writer died: the run goes on, reported at the end
                self.error = f"writer process lost: {exc}"
                self._result = {"error": self.error}
                self.dropped += self._out_samples
                self._out = None
                return
            self._out = self._out[n:] if n < len(self._out) else None
        finally:
            _release_signals(held)

    def _finish_pumping(self) -> None:
        """At close: the message under way out whole (blocking); the sender thread then
        drains the queue as it does unpumped."""
        if self._out is not None and self._sock is not None:
            try:
                self._sock.setblocking(True)
                self._sock.sendall(self._out)
            except OSError as exc:
                self.error = f"writer process lost: {exc}"
                self._result = {"error": self.error}
                self.dropped += self._out_samples
            self._out = None
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def _readable(self) -> bool:
        """Whether the writer has said something: one select on the pipe's descriptor
        (Connection.poll(0) builds and closes a selector each call, some 50 us from cold
        caches: every message the loop hands over asks)."""
        try:
            return bool(select.select((self._conn.fileno(),), (), (), 0)[0])
        except (OSError, ValueError):  # closed: recv() says so
            return True

    def _check_writer(self) -> None:
        """The writer reports before the end only when it failed (a full disk): say so
        now; the run goes on without a recording."""
        if self._result is None and self._readable():
            with contextlib.suppress(EOFError, OSError):
                self._result = self._conn.recv()
            self._result = self._result or {"error": "writer process lost"}
            self.error = self._result.get("error") or "writer process stopped"
            if self.on_error is not None:
                self.on_error(self.error)

    def _send_loop(self) -> None:
        import pickle

        samples = _samples
        while True:
            done = self._closing.wait(self._batch_interval_s)
            batch = []
            while self._deque:
                batch.append(self._deque.popleft())
            self._check_writer()
            if self._result is not None:
                self.dropped += samples(batch)
                if done and not self._deque:
                    return
                continue
            # In slices: pickling holds the GIL (1-2 us a sample) and the pipe's write
            # releases it, so the real-time loop never waits long for the GIL behind it.
            for lo in range(0, len(batch), SEND_SLICE):
                try:
                    self._conn.send_bytes(pickle.dumps(batch[lo:lo + SEND_SLICE],
                                                       pickle.HIGHEST_PROTOCOL))
                except OSError as exc:  # writer died: keep the run going, report at the end
                    self.error = f"writer process lost: {exc}"
                    self.dropped += samples(batch[lo:])
                    break
            if done and not self._deque:
                break
        with contextlib.suppress(OSError):
            self._conn.send_bytes(b"")  # end of data


def _samples(batch: list) -> int:
    """Samples (not frames-only items) in a batch of packed items."""
    return sum(1 for item in batch if isinstance(item[0], int))


def _hold_signals() -> set | None:
    """Block SIGINT and SIGTERM in this thread (the main one); what to restore."""
    if threading.current_thread() is not threading.main_thread():
        return None
    return signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)


def _release_signals(held: set | None) -> None:
    if held is not None:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


def _spawn(ctx, args: tuple):
    conn, child_conn = ctx.Pipe(duplex=True)
    proc = ctx.Process(target=_writer_process, name="mcap-writer", daemon=True,
                       args=(child_conn, *args))
    proc.start()
    child_conn.close()
    return conn, proc


def write_empty(path: Path, metadata: dict[str, dict[str, str]], names: tuple[str, ...],
                clock: WallClock) -> None:
    """A finished MCAP with the schemas, channels and metadata and no message, put in
    place atomically (a temporary file renamed over `path`): never a 0-byte file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.partial")
    try:
        with open(tmp, "wb") as f:
            w = _Writer(f, metadata, 1 << 20, dict.fromkeys(TOPICS, 0), names, clock,
                        compress=False)
            w.writer.add_metadata("time", clock.metadata())
            w.writer.finish()
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def _writer_process(*args) -> None:
    """The writer process's target: `_writer_main`, then out at once. The file is closed
    and the parent has the counts; the interpreter's own exit (freeing every module
    the spawn imported, the parent's CLI included) would cost more CPU than a few
    seconds of recording (0.15-0.2 s)."""
    _writer_main(*args)
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    os._exit(0)


def _writer_main(conn, path: str, metadata: dict[str, dict[str, str]], chunk_size: int,
                 flush_interval_s: float, names: tuple[str, ...], clock: WallClock) -> None:
    """Child process: receive batches, write the MCAP file, report counts at the end."""
    import pickle

    for sig in _SIGNALS:  # the parent decides when the recording ends
        signal.signal(sig, signal.SIG_IGN)
    # Its wake-ups must not preempt the real-time loop (it may lag behind its queue).
    run_in_background(nice=WRITER_NICE)
    try:
        go = conn.recv()  # the parent has put the empty recording in place
    except (EOFError, OSError):
        return  # the parent gave up before: its empty recording stays
    if go != "go":
        return
    error = None
    counts = dict.fromkeys(TOPICS, 0)
    try:
        # The close of the file is inside the try: on a full disk it fails too.
        pause = Yielder(WRITER_BURST_S)
        with open(path, "wb") as f:
            w = _Writer(f, metadata, chunk_size, counts, names, clock, pause=pause)
            conn.send("ready")
            last_flush = time.monotonic()
            try:
                # What came is held until the next flush or WRITER_BATCH_BYTES of it, then
                # encoded in one stretch (yielding the CPU every WRITER_BURST_S).
                held: list[bytes] = []
                held_bytes = 0
                ended = False
                while not ended:
                    timeout = max(0.0, last_flush + flush_interval_s - time.monotonic())
                    if conn.poll(timeout):
                        try:
                            data = conn.recv_bytes()
                        except EOFError:  # the parent died: finish what we have
                            data = b""
                        ended = not data
                        held.append(data)
                        held_bytes += len(data)
                    now = time.monotonic()
                    flush = now - last_flush >= flush_interval_s
                    if ended or flush or held_bytes >= WRITER_BATCH_BYTES:
                        for data in held:
                            for item in pickle.loads(data) if data else ():
                                w.item(item)
                                pause()
                        held, held_bytes = [], 0
                    if flush:
                        # Close the chunk and push it to the OS: survives a kill -9.
                        w.writer.flush()
                        last_flush = now
                w.finish()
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
    """The MCAP side: schemas, channels, metadata, and one packed sample at a time."""

    def __init__(self, f, metadata: dict[str, dict[str, str]], chunk_size: int,
                 counts: dict[str, int], names: tuple[str, ...], clock: WallClock,
                 compress: bool = True, writer_class: type | None = None,
                 pause: Callable[[], None] | None = None) -> None:
        # writer_class: the `mcap` library's Writer for the benchmark's baseline (the
        # same file, slower). pause: McapWriter's, between pieces of a chunk.
        if writer_class is None:
            from telemetry.mcap_writer import McapWriter

            self.writer = McapWriter(f, chunk_size=chunk_size,
                                     compression="zstd" if compress else "", pause=pause)
        else:
            from mcap.writer import CompressionType

            self.writer = writer_class(f, chunk_size=chunk_size,
                                       compression=CompressionType.ZSTD if compress
                                       else CompressionType.NONE)
        self.writer.start(profile="", library="burnout")
        self.channels: dict[str, int] = {}
        for topic, (name, schema) in schemas(names).items():
            sid = self.writer.register_schema(name, "jsonschema", json.dumps(schema).encode())
            self.channels[topic] = self.writer.register_channel(topic, "json", sid)
        for name, data in metadata.items():
            self.writer.add_metadata(name, {k: str(v) for k, v in data.items()})
        f.flush()
        self.counts = counts
        self.names = names
        self.clock = clock
        self.clock_recorded = False
        self.encoder = Encoder(names)

    def item(self, item: tuple) -> None:
        if item[0] == "clock":
            self.clock = item[1]
            self.writer.add_metadata("time", self.clock.metadata())
            self.clock_recorded = True
            return
        ns_of = self.clock.ns
        counts, channels, add = self.counts, self.channels, self.writer.add_message
        last_t, ns = None, 0
        for topic, t_s, seq, data in self.encoder.encode(item, self.clock):
            if t_s != last_t:  # a sample's messages share their time (NaN: never equal)
                last_t, ns = t_s, ns_of(t_s)
            add(channels[topic], ns, data, ns, counts[topic] if seq is None else seq)
            counts[topic] += 1

    def finish(self) -> None:
        if not self.clock_recorded:  # stopped before sample 0: the provisional origin
            self.writer.add_metadata("time", self.clock.metadata())
        self.writer.finish()

"""Live viewing sinks (Foxglove WebSocket, Rerun) behind one feed the run loop calls.

The run loop hands the feed the same cheap plain tuples it hands the recorder
(`telemetry.channels.pack_sample`); a worker thread takes them in batches every
`batch_interval_s` and passes each batch to every sink, so no sink's encoding or
network write ever runs on the real-time thread, and a slow viewer costs dropped live
samples (counted, bounded queue), never pacing. The run builds no feed at all when no
live option is given: the loop then pays one `is None` test per sample.

A sink is anything with `write(items, clock)` (a list of packed samples and the
`WallClock` that dates them), `close()` and a one-line `describe()` for the start line.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Sequence
from typing import Protocol

from telemetry.channels import PendingEvents, WallClock, pack_sample


class LiveSink(Protocol):
    def write(self, items: list[tuple], clock: WallClock) -> None: ...

    def close(self) -> None: ...

    def describe(self) -> str: ...


class LiveFeed(PendingEvents):
    """Fan-out of the run's samples, frames and events to live sinks, off the loop."""

    def __init__(self, sinks: Sequence[LiveSink], names: tuple[str, ...], clock: WallClock,
                 *, queue_size: int = 20000, batch_interval_s: float = 0.05) -> None:
        self.sinks = list(sinks)
        self._names = names
        self.clock = clock
        self._deque: deque = deque()
        self._queue_size = queue_size
        PendingEvents.__init__(self)
        self.dropped = 0
        self.errors: list[str] = []
        self._interval = batch_interval_s
        self._closing = threading.Event()
        self._closed = False
        self._thread = threading.Thread(target=self._loop, name="live-feed", daemon=True)
        self._thread.start()

    # ----- real-time side: the recorder's interface ---------------------------------

    def set_time_origin(self, origin_unix_ns: int, speed: float | None) -> None:
        self.clock = WallClock(int(origin_unix_ns), speed)

    def sample(self, index: int, obs, rd, att, flight: tuple | None = None,
               head: tuple | None = None) -> None:
        if len(self._deque) >= self._queue_size or self._closed:
            self.dropped += 1  # the viewers are behind: live only, the recording has it
        else:
            self._deque.append(pack_sample(index, self._names, obs, rd, att, self._frames,
                                           self._logs, flight, head))
        self._frames, self._logs = [], []

    def close(self) -> None:
        """Send what is queued, then close every sink. Idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._frames or self._logs:
            self._deque.append(pack_sample(None, self._names, None, None, None,
                                           self._frames, self._logs))
        self._closing.set()
        self._thread.join()
        for sink in self.sinks:
            try:
                sink.close()
            except Exception as exc:  # a viewer gone away must not spoil the run's end
                self.errors.append(f"{sink.describe()}: {type(exc).__name__}: {exc}")

    def _loop(self) -> None:
        while True:
            done = self._closing.wait(self._interval)
            batch = []
            while self._deque:
                batch.append(self._deque.popleft())
            if batch:
                for sink in self.sinks:
                    try:
                        sink.write(batch, self.clock)
                    except Exception as exc:  # reported at the end; the run goes on
                        if len(self.errors) < 10:
                            self.errors.append(f"{sink.describe()}: {type(exc).__name__}: "
                                               f"{exc}")
            if done and not self._deque:
                return

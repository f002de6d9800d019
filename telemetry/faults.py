"""Link faults on purpose: a MAVLink link that loses, delays, duplicates, reorders,
corrupts, blacks out and throttles frames in controlled, repeatable ways.

A `LinkFaults` spec is parsed from text (``--faults``, the scenario file's
``link_faults``, docs in the README):

    loss=0.05,burst=0.1:8,latency=80ms,jitter=20ms:normal,dup=0.01,reorder=0.02:4,
    ber=1e-5,outage=10-12,outage=20-21.5,baud=57600,buffer=4096

``FaultyLink`` wraps any `telemetry.links.Link`. Frames the vehicle sends pass through
the stages below in this order; each stage draws from the link's own seeded
`numpy.random.Generator`, so the same seed, spec and frame sequence give the same
faults:

1. outage: a frame sent inside an outage window [t1, t2) is lost; frames *arriving*
   from the ground station in the window are discarded too (the radio is down both
   ways). A run-time switch (parameter FLT_OUTAGE) forces an outage now.
2. independent loss: each frame is lost with probability `loss`.
3. burst loss: a two-state Gilbert-Elliott chain, stepped once per frame. In the bad
   state every frame is lost, in the good state none. `burst=RATE:LEN` gives the
   long-run fraction lost to bursts (RATE) and the mean burst length in frames (LEN):
   P(bad -> good) = 1/LEN, P(good -> bad) = RATE / (LEN (1 - RATE)).
4. corruption: each bit is flipped with probability `ber` (bit error rate), so the
   number of flipped bits in an n-byte frame is Binomial(8 n, ber) and a MAVLink
   receiver's CRC rejects the frame, as on a noisy radio.
5. duplication: with probability `dup` the frame is sent twice (the copy right after).
6. latency: every frame is held for `latency` plus a jitter draw: ``normal`` (SD =
   jitter; a total below zero is clipped to zero), ``uniform`` (on [-jitter, +jitter],
   clipped at zero) or ``exponential`` (mean = jitter, one-sided, a long tail). Jitter
   larger than the spacing of frames reorders them, as netem does.
7. reordering: with probability `reorder` a frame is held back until the next K frames
   have gone out, K uniform on 1..W (``reorder=P:W``, W = 3 by default).
8. bandwidth: ``baud=N`` models a radio's serial side (SiK style, 8N1: N/10 bytes per
   second). Frames leave one after another at that byte rate; a frame that would find
   more than ``buffer`` bytes (default 2048) waiting in the radio is dropped.

Time is the link clock the caller passes in (`clock()`, s): the run loop uses
simulated time, so a delay of 80 ms is released at the first sample at or after
t + 80 ms (the resolution is one sample period: 1 ms at 1 kHz) and a run at
``--speed max`` gets the same faults as a real-time one.

Every fault is reported through ``on_fault(event)`` as a `FaultEvent` (what happened
to which frame: the MAVLink sequence number and message id identify it on the wire);
the run records them in the MCAP channel ``/link/faults``.
"""

from __future__ import annotations

import functools
import heapq
import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Any

from telemetry.fault_spec import (  # re-exported: the spec is configured here too
    DEFAULT_RADIO_BUFFER_BYTES,
    DEFAULT_REORDER_WINDOW,
    JITTER_KINDS,
    FaultAssignment,
    FaultSpecError,
    LinkFaults,
    assign,
    parse_fault_option,
    parse_link_faults,
)
from telemetry.links import Link

if TYPE_CHECKING:  # numpy is imported where a Generator is made: start-up stays fast
    import numpy as np

__all__ = [
    "BITS_PER_BYTE_8N1", "DEFAULT_RADIO_BUFFER_BYTES", "DEFAULT_REORDER_WINDOW", "FAULT_PARAMS",
    "JITTER_KINDS", "MAX_HELD_FRAMES", "FaultAssignment", "FaultCounts", "FaultEvent",
    "FaultParams", "FaultSpecError", "FaultyLink", "LinkFaults", "assign", "fault_rngs",
    "flip_bits", "frame_holders", "frame_ids", "holding", "lazy_fault_rngs",
    "parse_fault_option", "parse_link_faults",
]

BITS_PER_BYTE_8N1 = 10  # start + 8 data + stop
MAX_HELD_FRAMES = 20_000  # bounded: a huge latency cannot grow the process without limit

# ----- run-time parameters --------------------------------------------------------

# MAVLink parameter name -> (LinkFaults field, scale from the parameter's unit to SI,
# minimum, maximum). FLT_OUTAGE is a switch (1 = the link is down now), not a field.
FAULT_PARAMS: tuple[tuple[str, str, float, float, float], ...] = (
    ("FLT_LOSS", "loss", 1.0, 0.0, 1.0),
    ("FLT_BURST_RATE", "burst_rate", 1.0, 0.0, 0.99),
    ("FLT_BURST_LEN", "burst_len", 1.0, 0.0, 1e4),
    ("FLT_LATENCY_MS", "latency_s", 1e-3, 0.0, 6e4),
    ("FLT_JITTER_MS", "jitter_s", 1e-3, 0.0, 6e4),
    ("FLT_DUP", "dup", 1.0, 0.0, 1.0),
    ("FLT_REORDER", "reorder", 1.0, 0.0, 1.0),
    ("FLT_BER", "ber", 1.0, 0.0, 0.5),
    ("FLT_OUTAGE", "", 1.0, 0.0, 1.0),
)


# ----- the faulty link ------------------------------------------------------------

@dataclass(frozen=True)
class FaultEvent:
    """One injected fault. `frame` counts the frames handed to this link (from 0);
    `seq` and `msgid` are read from the MAVLink header (-1 if the frame is too short).
    `detail` holds kind-specific numbers: delay_s, bits, extra_frames, queued_bytes."""

    t_s: float
    endpoint: str
    kind: str  # outage loss burst corrupt duplicate delay reorder bandwidth uplink-outage
    frame: int
    seq: int
    msgid: int
    detail: dict[str, float] = field(default_factory=dict)

    def as_dict(self) -> dict[str, object]:
        return {"t_s": self.t_s, "endpoint": self.endpoint, "kind": self.kind,
                "frame": self.frame, "seq": self.seq, "msgid": self.msgid, **self.detail}


def frame_ids(frame: bytes) -> tuple[int, int]:
    """(sequence number, message id) of a MAVLink 1 or 2 frame; (-1, -1) if unreadable."""
    if len(frame) >= 10 and frame[0] == 0xFD:
        return frame[4], frame[7] | (frame[8] << 8) | (frame[9] << 16)
    if len(frame) >= 6 and frame[0] == 0xFE:
        return frame[2], frame[5]
    return -1, -1


def flip_bits(frame: bytes, ber: float, rng: np.random.Generator) -> tuple[bytes, int]:
    """`frame` with each bit flipped with probability `ber`; and how many were flipped."""
    nbits = 8 * len(frame)
    k = int(rng.binomial(nbits, ber))
    if k == 0:
        return frame, 0
    positions = rng.choice(nbits, size=k, replace=False)
    buf = bytearray(frame)
    for p in positions.tolist():
        buf[p >> 3] ^= 1 << (p & 7)
    return bytes(buf), k


@dataclass
class FaultCounts:
    """Frames affected per fault kind on one link, and frames handed in / put on the wire."""

    offered: int = 0
    delivered: int = 0
    by_kind: dict[str, int] = field(default_factory=dict)

    def add(self, kind: str) -> None:
        self.by_kind[kind] = self.by_kind.get(kind, 0) + 1


class FaultyLink(Link):
    """A Link whose outgoing frames suffer `faults` (see the module docstring).

    clock() gives link time in s (the run's simulated time); rng draws every fault;
    on_fault(event) sees each one. Frames delayed, held or queued are released by
    `pump()`, which `poll()` calls, so the vehicle's once-per-sample service() drives
    them. Bounded: at most MAX_HELD_FRAMES frames are held (more are dropped, counted
    as `overflow`).
    """

    def __init__(self, inner: Link, faults: LinkFaults,
                 rng: np.random.Generator | Callable[[], np.random.Generator],
                 clock: Callable[[], float],
                 on_fault: Callable[[FaultEvent], None] | None = None) -> None:
        super().__init__()
        self.inner = inner
        self.endpoint = inner.endpoint
        self._rng = rng  # a Generator, or a function making one when first needed
        self.clock = clock
        self.on_fault = on_fault
        self.counts = FaultCounts()
        self.forced_outage = False
        self._bad = False  # Gilbert-Elliott state
        self._frame = 0
        self._order = 0
        # Heap of (due_s, order, hold, frame index, frame); hold > 0 marks a frame that
        # then waits for `hold` later frames (reordering).
        self._delayed: list[tuple[float, int, int, int, bytes]] = []
        self._held: list[list] = []  # reordering: [frames still to pass, index, frame]
        self._radio: deque[tuple[float, bytes]] = deque()  # (on-air done at, frame)
        self._radio_bytes = 0
        self._radio_free_s = 0.0
        self.faults = faults
        self.set_faults(faults)

    @property
    def rng(self) -> np.random.Generator:
        """The Generator of this link's faults (made on first use when given lazily, so
        a run without faults never imports numpy before its first heartbeat)."""
        if callable(self._rng):
            self._rng = self._rng()
        return self._rng

    def __getattr__(self, name: str):
        # Link-specific attributes (a server's `address`, a UDP link's `peer`) are the
        # inner link's.
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    # The vehicle reads these of every link.
    @property
    def bytes_per_s(self) -> float | None:  # type: ignore[override]
        if self.faults.baud:
            return self.faults.baud / BITS_PER_BYTE_8N1
        return self.inner.bytes_per_s

    def set_faults(self, faults: LinkFaults) -> None:
        """Change the spec from now on (frames already held keep their schedule)."""
        self.faults = faults
        self._active = faults.active  # read for every frame sent
        f = faults
        self._p_gb = f.burst_rate / (f.burst_len * (1.0 - f.burst_rate)) if f.burst_rate else 0.0
        self._p_bg = 1.0 / f.burst_len if f.burst_rate else 1.0
        if not f.burst_rate:
            self._bad = False

    def set_param(self, name: str, value: float) -> bool:
        """Apply a FLT_* parameter (value in the parameter's unit). False if refused."""
        for pname, fld, scale, lo, hi in FAULT_PARAMS:
            if pname != name:
                continue
            if not (math.isfinite(value) and lo <= value <= hi):
                return False
            if not fld:
                self.forced_outage = bool(round(value))
                return True
            # Every field FAULT_PARAMS names is a float (a probability or seconds).
            change: dict[str, Any] = {fld: value * scale}
            new = replace(self.faults, **change)
            if new.burst_rate and new.burst_len < 1.0:
                new = replace(new, burst_len=1.0)
            self.set_faults(new)
            return True
        return False

    def param_value(self, name: str) -> float:
        for pname, fld, scale, _, _ in FAULT_PARAMS:
            if pname == name:
                return float(self.forced_outage) if not fld else getattr(self.faults, fld) / scale
        raise KeyError(name)

    # ----- sending --------------------------------------------------------------------

    def _event(self, t: float, kind: str, index: int, frame: bytes, **detail: float) -> None:
        self.counts.add(kind)
        if self.on_fault is not None:
            seq, msgid = frame_ids(frame)
            self.on_fault(FaultEvent(t, self.endpoint.url, kind, index, seq, msgid, detail))

    def in_outage(self, t: float) -> bool:
        if self.forced_outage:
            return True
        return any(a <= t < b for a, b in self.faults.outages)

    def send(self, data: bytes) -> bool:
        index = self._frame
        self._frame += 1
        counts = self.counts
        counts.offered += 1
        if not self._active and not self.forced_outage:
            # The fast path (no faults: no clock, no draws, no events), _wire inline: it
            # runs for every frame of every sample.
            if self.inner.send(data):
                counts.delivered += 1
                self.sent_frames += 1
                return True
            self.dropped_frames += 1
            return False
        f = self.faults
        t = self.clock()
        if self.in_outage(t):
            self._event(t, "outage", index, data)
            return False
        if f.loss and self.rng.random() < f.loss:
            self._event(t, "loss", index, data)
            return False
        if f.burst_rate:
            # Step the chain, then lose the frame if the chain is bad.
            u = self.rng.random()
            self._bad = (u >= self._p_bg) if self._bad else (u < self._p_gb)
            if self._bad:
                self._event(t, "burst", index, data)
                return False
        copies = [data]
        if f.ber:
            data, bits = flip_bits(data, f.ber, self.rng)
            copies = [data]
            if bits:
                self._event(t, "corrupt", index, data, bits=float(bits))
        if f.dup and self.rng.random() < f.dup:
            copies.append(data)
            self._event(t, "duplicate", index, data)
        for frame in copies:
            delay = self._delay()
            if delay > 0:
                self._event(t, "delay", index, frame, delay_s=delay)
            hold = 0
            if f.reorder and self.rng.random() < f.reorder:
                hold = int(self.rng.integers(1, f.reorder_window + 1))
                self._event(t, "reorder", index, frame, behind=float(hold))
            if len(self._delayed) + len(self._held) >= MAX_HELD_FRAMES:
                self._event(t, "overflow", index, frame)
                continue
            self._order += 1
            heapq.heappush(self._delayed, (t + delay, self._order, hold, index, frame))
        self._release(t)
        return True

    def _delay(self) -> float:
        f = self.faults
        d = f.latency_s
        if f.jitter_s:
            if f.jitter_kind == "normal":
                d += f.jitter_s * float(self.rng.standard_normal())
            elif f.jitter_kind == "uniform":
                d += f.jitter_s * float(self.rng.uniform(-1.0, 1.0))
            else:
                d += f.jitter_s * float(self.rng.standard_exponential())
        return max(d, 0.0)

    def _release(self, now: float) -> None:
        """Frames whose delay is over go to the reorder stage, then the radio/wire."""
        # 1 ns of slack: a delay of 20 ms at 1 kHz is due at exactly the 20th sample,
        # whatever the rounding of t + 0.02.
        while self._delayed and self._delayed[0][0] <= now + 1e-9:
            _, _, hold, index, frame = heapq.heappop(self._delayed)
            if hold:
                self._held.append([hold, index, frame])
                continue
            self._to_radio(now, index, frame)
            if self._held:
                for h in self._held:
                    h[0] -= 1
                ready = [h for h in self._held if h[0] <= 0]
                if ready:
                    self._held = [h for h in self._held if h[0] > 0]
                    for h in ready:
                        self._to_radio(now, h[1], h[2])
        self._drain(now)

    def _to_radio(self, now: float, index: int, frame: bytes) -> None:
        f = self.faults
        if not f.baud:
            self._wire(frame)
            return
        if self._radio_bytes + len(frame) > f.buffer_bytes:
            self._event(now, "bandwidth", index, frame, queued_bytes=float(self._radio_bytes))
            return
        bps = f.baud / BITS_PER_BYTE_8N1
        start = max(now, self._radio_free_s)
        self._radio_free_s = start + len(frame) / bps
        self._radio.append((self._radio_free_s, frame))
        self._radio_bytes += len(frame)

    def _drain(self, now: float) -> None:
        while self._radio and self._radio[0][0] <= now + 1e-9:
            _, frame = self._radio.popleft()
            self._radio_bytes -= len(frame)
            self._wire(frame)

    def _wire(self, frame: bytes) -> bool:
        ok = self.inner.send(frame)
        if ok:
            self.counts.delivered += 1
            self.sent_frames += 1
        else:
            self.dropped_frames += 1
        return ok

    def pump(self) -> None:
        """Release whatever is due now."""
        if self._delayed or self._radio or self._held:
            self._release(self.clock())

    def flush(self) -> None:
        """Deliver everything still held (at the end of a run), in due order."""
        now = math.inf
        while self._delayed or self._held or self._radio:
            self._release(now)
            for h in self._held:
                self._to_radio(now, h[1], h[2])
            self._held = []
            self._drain(now)

    @property
    def faults_active(self) -> bool:
        """Whether a frame sent now may meet a fault (an outage forced or not included)."""
        return self._active or self.forced_outage

    @property
    def held_frames(self) -> int:
        return len(self._delayed) + len(self._held) + len(self._radio)

    # ----- receiving and the rest ----------------------------------------------------

    def poll(self) -> list[tuple[object, bytes]]:
        self.pump()
        got = self.inner.poll()
        if got and (self.forced_outage or self.faults.outages):
            t = self.clock()
            if self.in_outage(t):
                for _, data in got:
                    self._event(t, "uplink-outage", -1, data, bytes=float(len(data)))
                return []
        return got

    def can_send(self, nbytes: int) -> bool:
        if self.faults.baud:
            return self._radio_bytes + nbytes <= self.faults.buffer_bytes
        return self.inner.can_send(nbytes)

    def close(self) -> None:
        self.inner.close()

    @property
    def state(self) -> str:
        s = self.inner.state
        if self.faults.active or self.forced_outage:
            s += " [faults]"
        if self.in_outage(self.clock()):
            s += " OUTAGE"
        return s

    @property
    def connected(self) -> bool:
        return self.inner.connected


def lazy_fault_rngs(seed: int, n: int) -> list[Callable[[], np.random.Generator]]:
    """`fault_rngs(seed, n)`, each made only when its link first draws (same streams)."""
    return [functools.partial(_spawned, seed, n, i) for i in range(n)]


def _spawned(seed: int, n: int, i: int) -> np.random.Generator:
    return fault_rngs(seed, n)[i]


def fault_rngs(seed: int, n: int) -> list[np.random.Generator]:
    """One independent Generator per link, from the run's seed (SeedSequence spawn)."""
    import numpy as np

    return [np.random.default_rng(s) for s in np.random.SeedSequence([seed, 0xFA17]).spawn(n)]


class FaultParams:
    """The FLT_* parameters over a run's faulty links: a change applies to every link.

    A value read back is the first link's (per-endpoint specs may differ).
    """

    def __init__(self, links: Sequence[FaultyLink]) -> None:
        self.links = list(links)

    def definitions(self) -> list[tuple[str, float, float]]:
        return [(name, lo, hi) for name, _, _, lo, hi in FAULT_PARAMS] if self.links else []

    def get(self, name: str) -> float:
        return self.links[0].param_value(name)

    def set(self, name: str, value: float) -> bool:
        return all([lk.set_param(name, value) for lk in self.links]) and bool(self.links)


def frame_holders(links: Sequence[object]) -> list[FaultyLink]:
    """Those of `links` that may hold frames (delayed, reordered, queued for a radio's
    bandwidth) for their poll to release: faults on, or frames still held. Without
    faults a frame goes out at once, so the run loop, which asks again after each
    service (where a FLT_* parameter changes a link's faults), checks none per sample."""
    return [lk for lk in links if isinstance(lk, FaultyLink)
            and (lk.faults_active or lk.held_frames)]


def holding(holders: Sequence[FaultyLink]) -> bool:
    """Whether one of `holders` (`frame_holders`) holds frames now."""
    return any(lk.held_frames for lk in holders)

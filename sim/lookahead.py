"""The look-ahead buffer of the real-time steppers: output samples computed a chunk at a
time and handed out one by one; with `prefetch`, the next chunk is computed in phases in
the real-time loop's slack (`work`), between two deadlines.

`sim.integrate.Stepper` (the attitude models) and `sim.twobody_stepper.TwoBodyStepper`
(the two-body joint model) differ only in how a chunk of samples is computed from a state;
the bookkeeping (what is ahead, when to compute the next chunk, what a retune drops) lives
here once.

Why phases in the loop's own thread and not a worker thread: a chunk is a few ms of small
numpy calls that hold the GIL, and every time the loop woke up for a deadline while a
worker computed one it waited for the GIL to come back (a forced switch after the switch
interval, then a wake-up of its own). Measured on the project's 2-core VM: a 0.5 ms sleep
beside a thread computing chunks overshot by 0.1-0.3 ms at the median and 2.5 ms at the
99th percentile, whatever the thread ran (even a loop of trivial Python calls); and the
thread cost the loop's process some 10-40 us of CPU a sample in GIL hand-overs
(docs/benchmarks.md, "Pacing"). A chunk's computation is a generator instead, each phase
(the coefficients, the exponentials, the chain, the observation, ...) a fraction of a
millisecond: the loop runs a phase only when it is expected to end before the next
deadline; when few samples are left ahead, one that does not fit, each time the loop is
on time; when the chunk would not be done before they run out, one per sample whatever
it costs. At rates whose periods never fit a phase (4 kHz) the run starts the next chunk
a whole chunk ahead with every phase urgent (`pace_phases`), which spreads the phases
out, one each time the loop has caught up: at 4 kHz on the same VM that gave a p99
lateness of 0.7-1.4 ms against 3-4 ms with a worker thread, and 15 % less CPU.
There no phase fits a period, so each one delays the samples after it by its length:
the phases are therefore pieces of bounded size, not whole steps (slices of the batch
of exponentials after its one scaling, block groups of the chain, the coefficient
table's two halves, the observation in two phases per 64 samples, the hand-out 16
samples at a time, the instruments' snapshot, measure and samples apart), some 28 at
128 samples, none over about 0.2 ms of CPU at the median on the VM (0.3-0.55 before;
benchmarks/bench_phases.py).
The phases of a chunk compute its one-call computation element by element (each piece
on its own rows, the batch-wide choices made once), so the numbers are the same bit for
bit whether a chunk is computed in phases or at once (tests/test_lookahead_phases.py).

A consumer may add a per-chunk stage (`set_stage`): a function of each chunk's samples,
run as the chunk's last phase, whose per-sample results are handed out with the samples
(`extra`). The instruments use it (sim.instruments.InstrumentedStepper): their chunk of
readings is then computed in the loop's slack too, instead of at one sample's deadline.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Generator

import numpy as np
from numpy.typing import NDArray

from sim.model import Observation
from sim.phases import run_phases as run_phases  # the chunk jobs' driver, found here too

Array = NDArray[np.float64]
# A chunk: (state, observation) of samples first+1 .. first+count, newest first.
Chunk = list[tuple[Array, Observation]]
# A chunk job's result: the chunk, and the same samples' Observation of (count,) arrays,
# oldest first (what a per-chunk stage takes).
ChunkResult = tuple[Chunk, Observation]
# A chunk job: (state, first, count) -> a generator that yields between its phases and
# returns the ChunkResult.
ChunkJob = Callable[[Array, int, int], Generator[None, None, ChunkResult]]
# A per-chunk stage: (index of the chunk's first sample, its samples' Observation, oldest
# first) -> a generator that yields between its phases and returns one result per
# sample, oldest first. Run in chunk order, one at a time.
Stage = Callable[[int, Observation], Generator[None, None, list]]
# Samples handed out as one-sample Observations per phase of a chunk (`hand_out`): some
# 3 us each, so 16 stay near 50 us whatever the chunk's length.
TAKE_PIECE = 16
# A phase's expected duration (s) before it has been timed once.
FIRST_PHASE_GUESS_S = 5e-4
# Samples ahead at or under which `work` runs a phase whatever the time, before a chunk's
# phases have been timed (then: the phases left, plus two): the chunk must be done before
# they run out (an advance would then compute all of it at one deadline), so at least a
# chunk's phases (28 at 128 samples, 4 kHz, ideal instruments; 33 with a sensor preset;
# more at rates that take several integration steps a sample, which leave slack for them).
DRY_AHEAD = 40
# Weight of the newest timing in a phase's expected duration.
PHASE_EMA = 0.25
# A phase runs in the slack only if its expected duration times this fits: a phase's
# time varies by a third or so between chunks on a shared host.
PHASE_SAFETY = 1.0


def hand_out(states: Array, observation: Observation) -> Generator[None, None, Chunk]:
    """A chunk as `LookAheadBuffer` hands it out, in phases of `TAKE_PIECE` samples: each
    sample's state (a row of `states`, (count, ...)) and one-sample Observation, newest
    first, from the samples' Observation of (count,) arrays. Iterating a field yields
    the numpy scalars `Observation.take` indexes out (one zip over the fields instead of
    a getattr and an index per field and sample)."""
    cols = [getattr(observation, f) for f in Observation.names()]
    of_values = Observation.of_values
    chunk: Chunk = []
    for hi in range(len(states), 0, -TAKE_PIECE):
        lo = max(0, hi - TAKE_PIECE)
        rows = zip(*[c[lo:hi][::-1] for c in cols], strict=True)
        chunk += [(z, of_values(r)) for z, r in zip(states[lo:hi][::-1], rows, strict=True)]
        if lo:
            yield
    return chunk


class LookAheadBuffer:
    """Samples computed `lookahead` at a time and handed out one by one.

    Sample k is at k dt (computed from k, never accumulated). `self._z` is the state of
    the current sample in the form the subclass's chunks start from. Subclasses give
    `_chunk_job`: a pure generator function (state, first, count) of samples first+1 ..
    first+count, yielding between its phases and returning a ChunkResult (bound to what
    it needs at call time, so a chunk started before a retune keeps the model it started
    with; a retune drops it).

    With `prefetch`, `work(time_left)` computes the next chunk once half the samples
    ahead are used, a phase at a time, as the caller's time allows; without it (or if
    nobody calls `work`), a chunk is computed whole when a sample is asked for and none
    is ahead.
    """

    dt_s: float
    lookahead: int
    index: int
    _z: Array

    def _start_buffer(self, state: Array, *, lookahead: int, prefetch: bool) -> None:
        """Start at sample 0 in `state`, nothing computed ahead."""
        if lookahead < 1:
            raise ValueError(f"lookahead must be >= 1, got {lookahead}")
        self.lookahead = lookahead
        self.prefetch = prefetch
        self.index = 0
        self._z = state
        self._ahead: Chunk = []  # newest first: consumed from the end
        self._extras: list = []  # the stage's results, aligned with _ahead (if a stage)
        self._stage: Stage | None = None
        self.extra: object = None  # the stage's result for the current sample
        # The next chunk, part computed: its generator and the phase it is at.
        self._next: Generator[None, None, tuple[Chunk, list]] | None = None
        self._phase = 0
        self._phase_s: list[float] = []  # each phase's expected duration, s
        self._phases = 0  # phases of a chunk, once one has run through `work`
        self.start_ahead = lookahead // 2  # see pace_phases
        self.urgent_ahead = lookahead // 4

    def _chunk_job(self) -> ChunkJob:
        """The generator function computing a chunk now (see the class docstring)."""
        raise NotImplementedError

    def set_stage(self, stage: Stage | None) -> None:
        """Run `stage` on every chunk computed from now on (what is ahead is dropped, so
        that every sample handed out from here has its stage result)."""
        self._drop_ahead()
        self._stage = stage

    def _job(self, z0: Array, first: int, count: int
             ) -> Generator[None, None, tuple[Chunk, list]]:
        """The chunk job of now with the stage as its last phase: yields between phases,
        returns (chunk, stage results newest first, or [] without a stage)."""
        stage = self._stage
        chunk, observation = yield from self._chunk_job()(z0, first, count)
        if stage is None:
            return chunk, []
        yield
        extras = yield from stage(first + 1, observation)
        return chunk, extras[::-1]

    @property
    def t_s(self) -> float:
        """Time of the current sample, s."""
        return self.index * self.dt_s

    @property
    def ahead(self) -> int:
        """Samples computed and not yet handed out."""
        return len(self._ahead)

    def _tail(self) -> tuple[Array, int]:
        """State and index of the last sample computed so far."""
        if self._ahead:
            return self._ahead[0][0], self.index + len(self._ahead)
        return self._z, self.index

    def _take(self, result: tuple[Chunk, list]) -> None:
        chunk, extras = result
        self._ahead[:0] = chunk  # consumed from the end: newest samples in front
        self._extras[:0] = extras

    def _finish_next(self) -> None:
        """Compute what is left of a chunk under way, now."""
        if self._next is not None:
            gen, self._next = self._next, None
            self._take(run_phases(gen))

    def _extend(self, count: int) -> None:
        """Compute `count` more samples past the last one computed ahead, now."""
        self._finish_next()
        z0, first = self._tail()
        self._take(run_phases(self._job(z0, first, count)))

    def pace_phases(self, start_ahead: int, urgent_ahead: int) -> None:
        """When `work` starts the next chunk (`start_ahead` or fewer samples ahead; half a
        chunk by default) and from when it runs a phase that does not fit the slack,
        provided the caller is on time (`urgent_ahead` or fewer; a quarter by default).
        At rates whose periods never fit a phase, a whole chunk of lead with every phase
        urgent spreads the phases out: one each time the loop has caught up."""
        self.start_ahead = max(1, start_ahead)
        self.urgent_ahead = max(0, urgent_ahead)

    def work(self, time_left: Callable[[], float]) -> bool:
        """Compute phases of the next chunk (with `prefetch`) while each is expected to
        end within `time_left()` s (the caller's slack before its next deadline). When
        `urgent_ahead` samples or fewer are left ahead, one phase that does not fit, if
        the caller is on time (`time_left() > 0`); when no more than the phases left (and
        two) are ahead, one whatever the time. Starts the next chunk at `start_ahead`
        samples ahead (`pace_phases`). True if a phase ran."""
        if not self.prefetch:
            return False
        if self._next is None:
            if len(self._ahead) > self.start_ahead:
                return False
            z0, first = self._tail()
            self._next = self._job(z0, first, self.lookahead)
            self._phase = 0
        forced = False
        ran = False
        while self._next is not None:
            i = self._phase
            expected = self._phase_s[i] if i < len(self._phase_s) else FIRST_PHASE_GUESS_S
            left = time_left()
            if left < PHASE_SAFETY * expected:
                n = len(self._ahead)
                # Dry: no more samples ahead than phases left (one a sample) and a margin.
                dry = n <= (self._phases - i if self._phases else DRY_AHEAD) + 2
                if forced or not (dry or (n <= self.urgent_ahead and left > 0)):
                    break
                forced = True  # one phase past the slack at most
            t = time.perf_counter()
            try:
                next(self._next)
                self._phase += 1
            except StopIteration as stop:
                self._next = None
                self._take(stop.value)
                self._phases = i + 1
            took = time.perf_counter() - t
            if i < len(self._phase_s):
                self._phase_s[i] += PHASE_EMA * (took - self._phase_s[i])
            else:
                self._phase_s.append(took)
            ran = True
        return ran

    def peek(self, n: int) -> list[Observation]:
        """The next `n` samples, in order, without advancing (a retune discards them)."""
        if len(self._ahead) < n:
            self._finish_next()
        if len(self._ahead) < n:
            self._extend(max(self.lookahead, n - len(self._ahead)))
        return [self._ahead[-1 - i][1] for i in range(n)]

    def advance(self) -> Observation:
        """Integrate to the next sample and return it."""
        if not self._ahead:
            self._finish_next()
        if not self._ahead:
            self._extend(self.lookahead)
        z, sample = self._ahead.pop()
        if self._extras:
            self.extra = self._extras.pop()
        self._z = z
        self.index += 1
        return sample

    def _drop_ahead(self) -> None:
        """Forget every sample computed ahead, and the chunk under way (a retune)."""
        self._ahead.clear()
        self._extras.clear()
        self._next = None

    def close(self) -> None:
        """Drop the chunk under way (nothing runs in the background)."""
        self._next = None

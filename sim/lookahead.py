"""The look-ahead buffer of the real-time steppers: output samples computed a chunk at a
time (optionally the next chunk on a worker thread) and handed out one by one.

`sim.integrate.Stepper` (the attitude models) and `sim.twobody_stepper.TwoBodyStepper`
(the two-body joint model) differ only in how a chunk of samples is computed from a state;
the bookkeeping (what is ahead, when to prefetch, what a retune drops) lives here once.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np
from numpy.typing import NDArray

from sim.model import Observation

Array = NDArray[np.float64]
# A chunk: (state, observation) of samples first+1 .. first+count, newest first.
Chunk = list[tuple[Array, Observation]]


class LookAheadBuffer:
    """Samples computed `lookahead` at a time and handed out one by one.

    Sample k is at k dt (computed from k, never accumulated). `self._z` is the state of
    the current sample in the form the subclass's chunks start from. Subclasses give
    `_chunk_job`: a pure function (state, first, count) -> Chunk of samples first+1 ..
    first+count, newest first (bound to what it needs at call time, so a chunk started on
    the worker before a retune keeps the model it started with and is then discarded).

    With `prefetch`, the next chunk is computed on a worker thread once half the samples
    ahead are used, so the real-time loop does not pay a chunk's cost at one sample's
    deadline (numpy, the compiled kernels and the pacer's sleeps release the GIL).
    """

    dt_s: float
    lookahead: int
    index: int
    _z: Array

    def _start_buffer(self, state: Array, *, lookahead: int, prefetch: bool,
                      thread_name: str) -> None:
        """Start at sample 0 in `state`, nothing computed ahead."""
        if lookahead < 1:
            raise ValueError(f"lookahead must be >= 1, got {lookahead}")
        self.lookahead = lookahead
        self.index = 0
        self._z = state
        self._ahead: Chunk = []  # newest first: consumed from the end
        self._pool = ThreadPoolExecutor(1, thread_name_prefix=thread_name) if prefetch else None
        self._pending: Future[Chunk] | None = None

    def _chunk_job(self) -> Callable[[Array, int, int], Chunk]:
        """The function computing a chunk now: (state, first, count) -> Chunk."""
        raise NotImplementedError

    @property
    def t_s(self) -> float:
        """Time of the current sample, s."""
        return self.index * self.dt_s

    def _tail(self) -> tuple[Array, int]:
        """State and index of the last sample computed so far."""
        if self._ahead:
            return self._ahead[0][0], self.index + len(self._ahead)
        return self._z, self.index

    def _collect(self) -> None:
        """Take in the chunk the worker computed (waiting for it if need be)."""
        if self._pending is not None:
            chunk = self._pending.result()
            self._pending = None
            self._ahead[:0] = chunk  # consumed from the end: newest samples in front

    def _extend(self, count: int) -> None:
        """Compute `count` more samples past the last one computed ahead."""
        z0, first = self._tail()
        self._ahead[:0] = self._chunk_job()(z0, first, count)

    def peek(self, n: int) -> list[Observation]:
        """The next `n` samples, in order, without advancing (a retune discards them)."""
        if len(self._ahead) < n:
            self._collect()
        if len(self._ahead) < n:
            self._extend(max(self.lookahead, n - len(self._ahead)))
        return [self._ahead[-1 - i][1] for i in range(n)]

    def advance(self) -> Observation:
        """Integrate to the next sample and return it."""
        if not self._ahead:
            self._collect()
        if not self._ahead:
            self._extend(self.lookahead)
        z, sample = self._ahead.pop()
        self._z = z
        self.index += 1
        if (self._pool is not None and self._pending is None
                and len(self._ahead) <= self.lookahead // 2):
            z0, first = self._tail()
            self._pending = self._pool.submit(self._chunk_job(), z0, first, self.lookahead)
        return sample

    def _drop_ahead(self) -> None:
        """Forget every sample computed ahead, and the chunk on the worker (a retune)."""
        self._ahead.clear()
        if self._pending is not None:  # computed with the old model: dropped
            self._pending.cancel()
            self._pending = None

    def close(self) -> None:
        """Stop the prefetch worker (a no-op without prefetch)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
            self._pending = None

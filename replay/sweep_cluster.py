"""Running a dispersion sweep: chunks of runs as tasks, in process or on a dask cluster.

`run_sweep` splits the run indices still missing from the results file into chunks of
`chunk` runs; each chunk is one task (`sim.dispersion.run_chunk`, a batch integration).
Without a scheduler address it starts a dask.distributed LocalCluster on this machine:
one worker in this process (``processes=False``) with a thread per core, bound to
127.0.0.1, no dashboard. Threads suffice because the work is numpy on arrays of
thousands of small matrices, which releases the GIL for most of its time, and a
thread cluster starts in well under a second (a process cluster takes seconds and
pickles every task). With an address (``tcp://HOST:8786``) the same tasks go to that
cluster; its workers need this package installed. `in_process=True` runs the chunks in
a plain loop, no dask at all.

Finished chunks come back in completion order (`dask.distributed.as_completed`); each is
written to the results file at once and a progress line goes to stderr. Draws do not
depend on chunking (`sim.dispersion.draw`), so a resumed sweep skips the written runs
and computes only the rest.
"""

from __future__ import annotations

import logging
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from replay.dispersion_report import ResultStore
from sim.dispersion import SweepResults, SweepSpec, check_draws, run_chunk
from sim.errors import InputError
from sim.vehicle import Vehicle

DEFAULT_CHUNK_RUNS = 8  # runs per task: a batch of sim.dispersion.RUNS_PER_BATCH


@dataclass(frozen=True)
class SweepOutcome:
    """What a call to `run_sweep` did: rows now in the file, and how many it computed."""

    results: SweepResults  # every row in the file, sorted by run index
    computed: int  # runs integrated by this call
    skipped: int  # runs found in the file already (resume)
    complete: bool  # all n runs present (the file is finalized, sorted)


def chunks(indices: Sequence[int], size: int) -> list[np.ndarray]:
    """`indices` in consecutive groups of `size` (the last may be shorter)."""
    idx = np.asarray(indices, dtype=np.int64)
    return [idx[k : k + size] for k in range(0, idx.size, size)]


@contextmanager
def local_client(threads: int | None = None) -> Iterator[Any]:
    """A dask Client on a thread LocalCluster on 127.0.0.1 (no dashboard); closed on exit."""
    from distributed import Client, LocalCluster

    # dashboard_address=None turns the dashboard off, but the scheduler still serves its
    # /health and /metrics routes: on a free port of 127.0.0.1, not the shared 8787.
    cluster = LocalCluster(n_workers=1, threads_per_worker=threads or os.cpu_count() or 1,
                           processes=False, protocol="tcp://", host="127.0.0.1",
                           dashboard_address=None,
                           scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                           # Its warnings (tasks cancelled on Ctrl-C) would bury the one line.
                           silence_logs=logging.ERROR)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


@contextmanager
def remote_client(address: str) -> Iterator[Any]:
    """A dask Client connected to the scheduler at `address` (tcp://HOST:PORT)."""
    from distributed import Client

    try:
        client = Client(address, timeout=10)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"--scheduler: cannot reach {address}: {exc}") from None
    try:
        yield client
    finally:
        client.close()


class Progress:
    """One progress line on a stream: a rewritten line on a terminal, else one per chunk."""

    def __init__(self, total: int, stream: TextIO | None) -> None:
        self.total, self.done, self.stream = total, 0, stream
        self.t0 = time.perf_counter()
        self.tty = bool(stream is not None and getattr(stream, "isatty", lambda: False)())

    def update(self, runs: int) -> None:
        self.done += runs
        if self.stream is None:
            return
        elapsed = time.perf_counter() - self.t0
        rate = self.done / elapsed if elapsed > 0 else float("nan")
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        width = 30
        filled = round(width * self.done / self.total) if self.total else width
        line = (f"sweep [{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} runs, "
                f"{elapsed:.1f} s, {rate:.1f} runs/s, eta {eta:.0f} s")
        self.stream.write(("\r" + line) if self.tty else (line + "\n"))
        if self.tty and self.done >= self.total:
            self.stream.write("\n")
        self.stream.flush()


def execute(
    spec: SweepSpec,
    vehicle: Vehicle,
    tasks: Sequence[np.ndarray],
    on_result: Callable[[SweepResults], None],
    *,
    client: Any = None,
) -> None:
    """Run the chunks `tasks`, calling `on_result` as each finishes (completion order).

    With `client` None the chunks run here, one after the other.
    """
    if client is None:
        for idx in tasks:
            on_result(run_chunk(spec, vehicle, idx))
        return
    from distributed import as_completed

    # Sent once to every worker rather than pickled into each task.
    spec_f, vehicle_f = client.scatter([spec, vehicle], broadcast=True)
    futures = [client.submit(run_chunk, spec_f, vehicle_f, idx, pure=False) for idx in tasks]
    try:
        for fut in as_completed(futures):
            on_result(fut.result())
    except BaseException:
        # An error or Ctrl-C: drop what is still queued (what was written stays written;
        # the running tasks finish in their threads before the cluster closes).
        client.cancel(futures)
        raise


def run_sweep(
    spec: SweepSpec,
    vehicle: Vehicle,
    out: str | Path,
    *,
    chunk: int = DEFAULT_CHUNK_RUNS,
    client: Any = None,
    scheduler: str | None = None,
    in_process: bool = False,
    max_chunks: int | None = None,
    progress: TextIO | None = sys.stderr,
) -> SweepOutcome:
    """Run the sweep into the results file `out` (resuming it), and return every row.

    Computing: in process (`in_process`), on `client` if given, on the cluster at
    `scheduler`, else on a local thread cluster. `max_chunks` stops after that many
    chunks (an interruption, for tests): the file then holds them, unsorted.
    """
    if chunk < 1:
        raise InputError(f"--chunk: expected a number of runs >= 1, got {chunk}")
    check_draws(spec)  # a draw out of a field's range fails before any work
    store = ResultStore(out, spec.definition(), spec.varied_fields)
    have = store.open()
    missing = np.setdiff1d(np.arange(spec.n), have.index)
    tasks = chunks(missing, chunk)
    if max_chunks is not None:
        tasks = tasks[:max_chunks]
    bar = Progress(int(missing.size), progress if tasks else None)

    def on_result(res: SweepResults) -> None:
        store.append(res)
        bar.update(len(res))

    if tasks:
        if in_process:
            execute(spec, vehicle, tasks, on_result)
        elif client is not None:
            execute(spec, vehicle, tasks, on_result, client=client)
        else:
            ctx = remote_client(scheduler) if scheduler else local_client()
            with ctx as cl:
                execute(spec, vehicle, tasks, on_result, client=cl)
    computed = sum(len(t) for t in tasks)
    complete = have.index.size + computed == spec.n
    results = store.finalize() if complete else store.read()
    return SweepOutcome(results, computed, int(have.index.size), complete)

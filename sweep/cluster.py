"""Running a dispersion sweep: chunks of runs as tasks, in process or on a dask cluster.

`run_sweep` splits the run indices still missing from the results file into chunks of
`chunk` runs; each chunk is one task (`sweep.chunk.run_chunk`, the fast path by
default: many runs vectorised at once, metrics on the fly). The fast path's probe
tables are computed once per sweep and process: the tasks share one `ProbeCache`,
passed to them explicitly (scattered to each worker once).
Without a scheduler address it starts a dask.distributed LocalCluster on this machine:
one single-threaded worker process per core, bound to 127.0.0.1, no dashboard.
Processes rather than threads: the fast path's inner loop is many small numpy calls,
which hold the GIL between them, so two threads of one process did 0.5-0.7 of two
processes' work on 2 cores (docs/benchmarks.md); the processes cost a second or two to start and
receive the scenario and vehicle once each (scattered). With an address
(``tcp://HOST:8786``) the same tasks go to that cluster; its workers need this package
installed. `in_process=True` runs the chunks in a plain loop, no dask at all.

Finished chunks come back in completion order (`dask.distributed.as_completed`); each is
written to the results file at once and a progress line goes to stderr. Draws do not
depend on chunking (`sweep.spec.draw`), so a resumed sweep skips the written runs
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

from sim.errors import InputError
from sim.vehicle import Vehicle
from sweep.chunk import run_chunk
from sweep.fast import ProbeCache
from sweep.metrics import SweepResults
from sweep.spec import SweepSpec, check_draws
from sweep.storage import ResultStore

# Runs per task. The fast path (sweep.fast.fast_metrics) vectorises over the runs of
# a task and pays a fixed ~20 ms per task (build_model of three runs to check the affine
# model), so tasks of a few hundred runs: 10 000 runs are 40 tasks, enough to keep two
# to a few dozen workers busy.
DEFAULT_CHUNK_RUNS = 256
# Environment of the local cluster's worker processes, over dask's nanny defaults (which
# already set OPENBLAS_NUM_THREADS=1 and friends). Dask sets MALLOC_TRIM_THRESHOLD_=65536,
# which hands freed memory back to the system at once (and, as any explicit setting, stops
# glibc raising its mmap threshold), so every fresh array of the fast path page-faults:
# 36 000 faults and 10-15 % of a 256-run task, measured. A high trim threshold and a 32 MB
# (glibc's largest) mmap threshold keep those arrays in the heap: no faults.
WORKER_ENV = {"MALLOC_TRIM_THRESHOLD_": str(256 * 2**20),
              "MALLOC_MMAP_THRESHOLD_": str(32 * 2**20),
              "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


@dataclass(frozen=True)
class SweepOutcome:
    """What a call to `run_sweep` did: rows now in the file, and how many it computed."""

    results: SweepResults  # every row in the file, sorted by run index
    computed: int  # runs integrated by this call
    skipped: int  # runs found in the file already (resume)
    complete: bool  # all n runs present (the file is finalized, sorted)


def chunks(indices: Sequence[int] | np.ndarray, size: int) -> list[np.ndarray]:
    """`indices` in consecutive groups of `size` (the last may be shorter)."""
    idx = np.asarray(indices, dtype=np.int64)
    return [idx[k : k + size] for k in range(0, idx.size, size)]


@contextmanager
def worker_env() -> Iterator[None]:
    """Dask config under which a LocalCluster's nannies spawn workers with `WORKER_ENV`.

    Through ``distributed.nanny.pre-spawn-environ``: glibc reads MALLOC_* when a process
    starts, so the nanny's `env` argument (applied inside the started worker) is too late.
    """
    import dask

    pre = dict(dask.config.get("distributed.nanny.pre-spawn-environ", default={}) or {})
    pre.update(WORKER_ENV)
    with dask.config.set({"distributed.nanny.pre-spawn-environ": pre}):
        yield


@contextmanager
def local_client(workers: int | None = None, *, processes: bool = True) -> Iterator[Any]:
    """A dask Client on a LocalCluster on 127.0.0.1 (no dashboard); closed on exit.

    Default: one single-threaded worker process per core (`workers` to choose), with
    `WORKER_ENV` (one BLAS thread; no page faults from the allocator). `processes=False`:
    one worker in this process with `workers` threads (starts faster, but the threads
    share the GIL; slower on 2 cores in most measurements, docs/benchmarks.md).
    """
    from distributed import Client, LocalCluster

    n = workers or os.cpu_count() or 1
    shape = ({"n_workers": n, "threads_per_worker": 1} if processes
             else {"n_workers": 1, "threads_per_worker": n})
    # dashboard_address=None turns the dashboard off, but the scheduler still serves its
    # /health and /metrics routes: on a free port of 127.0.0.1, not the shared 8787.
    with worker_env():
        cluster = LocalCluster(**shape, processes=processes, protocol="tcp://",
                               host="127.0.0.1", dashboard_address=None,
                               scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                               # Its warnings (tasks cancelled on Ctrl-C) would bury the line.
                               silence_logs=logging.ERROR)
    client = Client(cluster)
    try:
        yield client
    finally:
        client.close()
        cluster.close()


@contextmanager
def remote_client(address: str, origin: str = "scheduler") -> Iterator[Any]:
    """A dask Client connected to the scheduler at `address` (tcp://HOST:PORT); `origin`
    names the address in errors (the CLI: ``--scheduler``)."""
    from distributed import Client

    try:
        client = Client(address, timeout=10)
    except (OSError, TimeoutError) as exc:
        raise InputError(f"{origin}: cannot reach {address}: {exc}") from None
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

    With `client` None the chunks run here, one after the other, sharing one
    `ProbeCache`; on a cluster each worker gets its own (scattered with the spec).
    """
    if client is None:
        cache = ProbeCache()
        for idx in tasks:
            on_result(run_chunk(spec, vehicle, idx, cache=cache))
        return
    from distributed import as_completed

    # Sent once to every worker rather than pickled into each task. The cache is a
    # mutable object each worker keeps for the sweep's tasks: not hashed, so that no
    # other sweep's scatter shares its key.
    spec_f, vehicle_f = client.scatter([spec, vehicle], broadcast=True)
    [cache_f] = client.scatter([ProbeCache()], broadcast=True, hash=False)
    futures = [client.submit(run_chunk, spec_f, vehicle_f, idx, cache=cache_f, pure=False)
               for idx in tasks]
    try:
        for fut in as_completed(futures):
            on_result(fut.result())
    except BaseException:
        # An error or Ctrl-C: drop what is still queued (what was written stays written;
        # the running tasks finish on their workers before the cluster closes).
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
    `scheduler`, else on a local process cluster (`local_client`). `max_chunks` stops
    after that many chunks (an interruption, for tests): the file then holds them, unsorted.
    """
    names = spec.origins
    if chunk < 1:
        raise InputError(f"{names.chunk}: expected a number of runs >= 1, got {chunk}")
    check_draws(spec)  # a draw out of a field's range fails before any work
    store = ResultStore(out, spec.definition(), spec.varied_fields, names.out,
                        spec.extra_metrics)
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
            ctx = remote_client(scheduler, names.scheduler) if scheduler else local_client()
            with ctx as cl:
                execute(spec, vehicle, tasks, on_result, client=cl)
    computed = sum(len(t) for t in tasks)
    complete = have.index.size + computed == spec.n
    results = store.finalize() if complete else store.read()
    return SweepOutcome(results, computed, int(have.index.size), complete)

"""Benchmark: flights per second of the sweep with the exo cone (issue 13), against the
code of a git revision, in the same run.

    python benchmarks/bench_sweep_cone.py [--runs 1024] [--durations 60] [--repeats 3]
                                          [--workers 1,2] [--no-cluster] [--baseline REV]

For each duration (default 60 s, the issue's case: the exo cone needs vacuum, 24.5 s,
and the cone is read at the end), `--runs` runs of the elastic `normal` scenario with the
five `--vary` of bench_sweep.py (VARY) at 200 Hz, measured three ways, each old (the
sweep of git revision REV, default d94082e: before the long steps, the flow window and
the sparse metrics) and new (this checkout), timed in turns round by round (the order
swapped every round), after an untimed warm-up round:

- the fast path in process (`run_chunk` per task of `DEFAULT_CHUNK_RUNS`, one
  ProbeCache per sweep, no dask, no file): wall and this process's CPU time;
- `run_sweep` (the whole `burnout sweep`: tasks, results file) on a dask LocalCluster of
  1 and of 2 single-threaded worker processes with `sweep.cluster.WORKER_ENV` (one BLAS
  thread; started before timing): wall time, and the workers' CPU time (each worker's
  `time.process_time`, read through `client.run` before and after).

Printed: the median flights/s of each (range of the rounds in brackets), and the median
of the per-round ratios new/old (above 1: faster), for wall and CPU time. The old
modules (`sweep/fast.py`, `metrics.py`, `coefficients.py`, `batch.py`, `chunk.py`,
`cluster.py` at REV) are written to a temporary directory under other names with their
imports pointed at each other (the rest of the package and `sim` are today's); the
workers find them through PYTHONPATH. Also printed: the load average (`os.getloadavg`)
before and after, and the largest metric difference old vs new.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402 - after the BLAS thread settings, which numpy reads on import
import contextlib  # noqa: E402
import importlib  # noqa: E402
import logging  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402
from types import ModuleType  # noqa: E402

import numpy as np  # noqa: E402

from sim.scenario import load_scenario  # noqa: E402
from sim.vehicle import load_vehicle  # noqa: E402
from sweep.chunk import run_chunk  # noqa: E402
from sweep.cluster import DEFAULT_CHUNK_RUNS, WORKER_ENV, chunks, run_sweep  # noqa: E402
from sweep.fast import ProbeCache  # noqa: E402
from sweep.metrics import METRIC_NAMES  # noqa: E402
from sweep.spec import make_spec  # noqa: E402

VARY = ["restoring_scale=normal(1, 0.05)", "damping_scale=normal(1, 0.1)",
        "roll_rate_scale=normal(1, 0.05)", "pitch_rate_rad_s=normal(0.882, 0.1)",
        "yaw_rad=normal(0.035, 0.005)"]
ROOT = Path(__file__).resolve().parent.parent
OLD_MODULES = ("fast", "metrics", "coefficients", "batch", "chunk", "cluster")


def load_old(rev: str, where: Path) -> dict[str, ModuleType]:
    """The sweep modules OLD_MODULES of git revision `rev` as `bsl_sweep_NAME` modules
    under `where` (put on sys.path), importing each other."""
    for name in OLD_MODULES:
        text = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:sweep/{name}.py"],
                              capture_output=True, text=True, check=True).stdout
        for other in OLD_MODULES:
            text = text.replace(f"from sweep.{other} import", f"from bsl_sweep_{other} import")
        (where / f"bsl_sweep_{name}.py").write_text(text)
    sys.path.insert(0, str(where))
    return {name: importlib.import_module(f"bsl_sweep_{name}") for name in OLD_MODULES}


def spread(times: list[float], runs: int) -> str:
    rates = sorted(runs / t for t in times)
    return f"{rates[0]:.0f}-{rates[-1]:.0f}"


def timed_pairs(label: str, runs: int, impls: dict[str, Callable[[], float]],
                repeats: int, cores: int = 1) -> None:
    """Time `impls` ("old", "new": each returns the CPU seconds it used) in turns, round
    by round, the order swapped every round; print medians and ratios. From the CPU
    time: flights per CPU-second times `cores`, the rate on that many cores of its own."""
    wall: dict[str, list[float]] = {"old": [], "new": []}
    cpu: dict[str, list[float]] = {"old": [], "new": []}
    for rnd in range(repeats + 1):  # round 0: warm-up (probe tables, imports, workers)
        for which in (("old", "new") if rnd % 2 else ("new", "old")):
            t0 = time.perf_counter()
            c = impls[which]()
            if rnd:
                wall[which].append(time.perf_counter() - t0)
                cpu[which].append(c)
    rw = [o / n for o, n in zip(wall["old"], wall["new"], strict=True)]
    rc = [o / n for o, n in zip(cpu["old"], cpu["new"], strict=True)]
    print(f"{label}: old {runs / statistics.median(wall['old']):.0f} "
          f"[{spread(wall['old'], runs)}], new {runs / statistics.median(wall['new']):.0f} "
          f"[{spread(wall['new'], runs)}] flights/s wall; from the CPU time, on {cores} "
          f"core(s) of their own: old {cores * runs / statistics.median(cpu['old']):.0f}, new "
          f"{cores * runs / statistics.median(cpu['new']):.0f} flights/s; new/old wall "
          f"{statistics.median(rw):.2f} (rounds {', '.join(f'{r:.2f}' for r in rw)}), CPU "
          f"{statistics.median(rc):.2f} (rounds {', '.join(f'{r:.2f}' for r in rc)})",
          flush=True)


def measure(duration: float, args: argparse.Namespace, vehicle: object,
            old: dict[str, ModuleType], clients: dict[int, object], tmp: Path) -> None:
    """The figures of one flight duration (module docstring)."""
    base = load_scenario("normal").with_overrides({"duration_s": duration,
                                                   "rate_hz": 200.0})
    spec = make_spec(base, VARY, args.runs, 7, "normal")
    tasks = chunks(range(args.runs), DEFAULT_CHUNK_RUNS)
    caches = {"old": old["fast"].ProbeCache(), "new": ProbeCache()}
    chunk_fn = {"old": old["chunk"].run_chunk, "new": run_chunk}

    def in_process(which: str) -> Callable[[], float]:
        def go() -> float:
            c0 = time.process_time()
            for idx in tasks:
                chunk_fn[which](spec, vehicle, idx, cache=caches[which])
            return time.process_time() - c0
        return go

    print(f"{duration:g} s flights at 200 Hz, elastic normal, vary "
          f"{', '.join(VARY)}", flush=True)
    a = chunk_fn["old"](spec, vehicle, tasks[0], cache=caches["old"])
    b = run_chunk(spec, vehicle, tasks[0], cache=caches["new"])
    diffs = ", ".join(
        f"{m} {np.nanmax(np.abs(getattr(a, m) - getattr(b, m)), initial=0.0):.1e}"
        for m in METRIC_NAMES)
    print(f"  largest difference old vs new ({len(tasks[0])} runs): {diffs}")
    timed_pairs("  fast path in process (one core)", args.runs,
                {w: in_process(w) for w in ("old", "new")}, args.repeats)
    sweeps = {"old": old["cluster"].run_sweep, "new": run_sweep}
    for nw, client in clients.items():
        def on_cluster(which: str, client: object = client) -> Callable[[], float]:
            def go() -> float:
                c0 = client.run(time.process_time)  # type: ignore[attr-defined]
                out = tmp / "r.csv"
                sweeps[which](spec, vehicle, out, client=client, progress=None)
                out.unlink()
                c1 = client.run(time.process_time)  # type: ignore[attr-defined]
                return float(sum(c1[k] - c0[k] for k in c1))
            return go

        timed_pairs(f"  run_sweep, LocalCluster {nw} worker process(es) x 1 thread",
                    args.runs, {w: on_cluster(w) for w in ("old", "new")},
                    args.repeats, nw)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1024)
    ap.add_argument("--durations", default="60")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", default="1,2", help="worker processes of the clusters")
    ap.add_argument("--no-cluster", action="store_true", help="in process only")
    ap.add_argument("--baseline", default="d94082e", metavar="REV")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f} at start; {os.cpu_count()} cpus; "
          f"baseline {args.baseline}; {args.runs} runs; median of {args.repeats} rounds",
          flush=True)
    vehicle = load_vehicle("nitehawk9")
    with contextlib.ExitStack() as stack:
        where = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="bench-cone-")))
        old = load_old(args.baseline, where)
        clients: dict[int, object] = {}
        if not args.no_cluster:
            import dask
            from distributed import Client, LocalCluster

            env = dict(WORKER_ENV, PYTHONPATH=os.pathsep.join(
                [str(where), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
            for nw in (int(w) for w in args.workers.split(",")):
                with dask.config.set({"distributed.nanny.pre-spawn-environ": env}):
                    cluster = stack.enter_context(LocalCluster(
                        n_workers=nw, threads_per_worker=1, processes=True,
                        host="127.0.0.1", dashboard_address=None,
                        silence_logs=logging.ERROR,
                        scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}))
                clients[nw] = stack.enter_context(Client(cluster))
        tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="bench-cone-out-")))
        for duration in (float(d) for d in args.durations.split(",")):
            measure(duration, args, vehicle, old, clients, tmp)
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
    print(f"load average {os.getloadavg()[0]:.2f} at the end", flush=True)


if __name__ == "__main__":
    main()

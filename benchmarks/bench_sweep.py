"""Benchmark: flights per second of `burnout sweep` against the single-run path, and workers.

    python benchmarks/bench_sweep.py [--runs 10000] [--duration 60] [--loop-runs 4]
                                     [--repeats 3] [--workers 1,2] [--no-cluster]
                                     [--baseline REV]

The issue's case: `--runs` runs of the elastic `normal` scenario over `--duration` s
(default 60 s: issue 13's exo cone needs vacuum, 24.5 s, and is read at the end; 10 s was
the default before it) at the sweep's default output rate (200 Hz), with `--vary` of the
restoring, damping and roll-rate scales and of the initial yaw angle and pitch rate
(VARY below; tolerances assumed, the paper gives none). Measured in the same process, same run:

- the single-run path: `sim.integrate.integrate(build_model(vehicle, scenario))` and
  `run_metrics`, called in a loop, on the first `--loop-runs` runs only (0.3-0.5 s a
  10 s flight, 1.5 s a 60 s one: the whole 10 000 would take hours) and scaled to
  flights per second;
- the exact batch path (`run_chunk(method="exact")`, the pre-fast-path sweep) on the same
  subset;
- the fast path (`run_chunk`, the default), in process, on every run, chunks of
  `DEFAULT_CHUNK_RUNS`: the arithmetic alone, no dask and no results file;
- the whole sweep (`sweep.cluster.run_sweep`: draws checked up front, chunks as
  tasks, results file written and sorted) on a dask LocalCluster of 1 and 2 worker
  processes with one thread each and `sweep.cluster.WORKER_ENV` (one BLAS thread,
  glibc's allocator kept from returning memory at once), cluster start-up not timed:
  the 2-worker one is what `burnout sweep` starts by default on these machines; and on
  a thread cluster (one worker process, a thread per core:
  `local_client(processes=False)`), the default before the fast path. The clusters are
  timed in turns, round by round, with the CPU time the hypervisor stole.

`--baseline REV` (e.g. d94082e, the sweep before the long steps and sparse metrics of
issue 13's performance, or b79e154, before the `sweep` package) times the code of
that git revision beside this one, in turns, round by round in the same run, and prints
the ratio new / old of each figure: the fast path in process, the exact batch path, and
`run_sweep` on a LocalCluster of 2 worker processes. The old modules (at a REV with the
`sweep` package: its fast, metrics, coefficients, batch, chunk and cluster modules, as
bench_sweep_cone.py loads them; before it: sim/dispersion.py, sim/integrate.py,
replay/sweep_cluster.py, replay/dispersion_report.py) are written to a temporary
directory under other names, with their imports pointed at each other, and the workers
find them through PYTHONPATH.

Each figure is the median of `--repeats` timed calls after an untimed warm-up call. The
fast path's metrics are compared with the single-run path's on the subset. This process
sets OPENBLAS_NUM_THREADS=1 (unless already set) before numpy loads, as docs/sweep.md
recommends: a multithreaded BLAS fights the workers for the two cores.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402 - after the BLAS thread settings, which numpy reads on import
import contextlib  # noqa: E402
import logging  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from sim.integrate import integrate  # noqa: E402
from sim.model import build_model  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.vehicle import load_vehicle  # noqa: E402
from sweep.chunk import run_chunk  # noqa: E402
from sweep.cluster import (  # noqa: E402
    DEFAULT_CHUNK_RUNS,
    WORKER_ENV,
    chunks,
    local_client,
    run_sweep,
    worker_env,
)
from sweep.fast import ProbeCache  # noqa: E402
from sweep.metrics import METRIC_NAMES, run_metrics  # noqa: E402
from sweep.spec import make_spec, run_scenario  # noqa: E402

VARY = ["restoring_scale=normal(1, 0.05)", "damping_scale=normal(1, 0.1)",
        "roll_rate_scale=normal(1, 0.05)", "pitch_rate_rad_s=normal(0.882, 0.1)",
        "yaw_rad=normal(0.035, 0.005)"]
DURATION_S = 60.0  # default --duration
RATE_HZ = 200.0


def median_time(fn: Callable[[], object], repeats: int) -> tuple[float, list[float]]:
    """Median and all wall times (s) of `repeats` calls of `fn`, after one untimed call."""
    fn()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times


def spread(times: list[float], runs: int) -> str:
    rates = sorted(runs / t for t in times)
    return f"{rates[0]:.0f}-{rates[-1]:.0f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10_000)
    ap.add_argument("--duration", type=float, default=DURATION_S, help="flight length (s)")
    ap.add_argument("--loop-runs", type=int, default=4)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--workers", default="1,2", help="worker processes of the scaling series")
    ap.add_argument("--no-cluster", action="store_true", help="skip the dask series")
    ap.add_argument("--baseline", metavar="REV",
                    help="time this git revision's sweep beside this code (ratios)")
    args = ap.parse_args()
    cpu = "?"
    try:
        text = Path("/proc/cpuinfo").read_text()
        cpu = next(line.split(":", 1)[1].strip() for line in text.splitlines()
                   if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    print(f"machine: {platform.machine()}, {cpu}, {os.cpu_count()} cpus, "
          f"Python {platform.python_version()}, numpy {np.__version__}, "
          f"load average {os.getloadavg()[0]:.2f}, "
          f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")
    vehicle = load_vehicle("nitehawk9")
    duration = args.duration
    base = load_scenario("normal").with_overrides({"duration_s": duration, "rate_hz": RATE_HZ})
    spec = make_spec(base, VARY, args.runs, 0, "normal")
    build_model(vehicle, base)  # the FE modes, cached on the vehicle: not part of any figure
    print(f"normal (elastic, {build_model(vehicle, base).layout.dim} states), {args.runs} runs, "
          f"{duration:g} s at {RATE_HZ:g} Hz, vary {', '.join(VARY)}; "
          f"median of {args.repeats} (range in brackets, flights/s)")

    sub = list(range(min(args.loop_runs, args.runs)))
    scen = [run_scenario(spec, i) for i in sub]

    def loop() -> list:
        return [run_metrics(integrate(build_model(vehicle, sc), duration, RATE_HZ))
                for sc in scen]

    t_loop, ts = median_time(loop, args.repeats)
    ref = loop()
    loop_rate = len(sub) / t_loop
    print(f"single-run loop ({len(sub)} runs, scaled): {loop_rate:8.2f} flights/s "
          f"[{spread(ts, len(sub))}]")
    t_exact, ts = median_time(lambda: run_chunk(spec, vehicle, sub, method="exact"),
                              args.repeats)
    print(f"exact batch path ({len(sub)} runs):       {len(sub) / t_exact:8.2f} flights/s "
          f"[{spread(ts, len(sub))}]")

    if args.baseline:
        compare(args.baseline, spec, vehicle, sub, args)
        return
    tasks = chunks(range(args.runs), DEFAULT_CHUNK_RUNS)
    cache = ProbeCache()  # one per sweep, as run_sweep's in-process loop
    t_fast, ts = median_time(lambda: [run_chunk(spec, vehicle, idx, cache=cache)
                                      for idx in tasks], args.repeats)
    fast_rate = args.runs / t_fast
    print(f"fast path, in process ({args.runs} runs):  {fast_rate:8.1f} flights/s "
          f"[{spread(ts, args.runs)}], {fast_rate / loop_rate:.0f}x the single-run loop")
    fast = run_chunk(spec, vehicle, sub)
    diffs = []
    for name in METRIC_NAMES:
        a = getattr(fast, name)
        b = np.array([getattr(m, name) for m in ref])
        assert np.array_equal(np.isnan(a), np.isnan(b)), name
        d = np.abs(a - b)[~np.isnan(b)]
        diffs.append(f"{name} {np.max(d, initial=0.0):.1e}")
    print("fast vs single-run metrics, largest difference: " + ", ".join(diffs))
    if args.no_cluster:
        return

    from distributed import Client, LocalCluster

    # The clusters are started together and timed in turns (1 worker, 2 workers, threads,
    # then again): the host's speed drifts by 2x within minutes, so a series timed one
    # cluster after the other compares different machines. Each round's 2-to-1 ratio is
    # printed as well as the medians.
    configs: dict[str, Callable[[], object]] = {}
    with contextlib.ExitStack() as stack:
        for n_workers in (int(w) for w in args.workers.split(",")):
            t0 = time.perf_counter()
            with worker_env():
                cluster = stack.enter_context(LocalCluster(
                    n_workers=n_workers, threads_per_worker=1, processes=True,
                    host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR,
                    scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}))
            configs[f"{n_workers} worker process(es) x 1 thread"] = stack.enter_context(
                Client(cluster))
            print(f"LocalCluster of {n_workers} worker process(es) started in "
                  f"{time.perf_counter() - t0:.1f} s (not timed below)")
        configs[f"thread cluster, 1 worker x {os.cpu_count()} threads"] = stack.enter_context(
            local_client(processes=False))
        tmp = stack.enter_context(tempfile.TemporaryDirectory(prefix="bench-sweep-"))
        times: dict[str, list[float]] = {k: [] for k in configs}
        steal: dict[str, list[float]] = {k: [] for k in configs}
        for rnd in range(args.repeats + 1):  # round 0: warm-up (workers' probe tables)
            for label, client in configs.items():
                out = Path(tmp) / f"r{rnd}.csv"
                s0, t0 = cpu_steal(), time.perf_counter()
                run_sweep(spec, vehicle, out, client=client, progress=None)
                dt = time.perf_counter() - t0
                out.unlink()
                if rnd:
                    times[label].append(dt)
                    steal[label].append((cpu_steal() - s0) / dt)
        rates = {}
        for label, ts in times.items():
            rates[label] = args.runs / statistics.median(ts)
            print(f"run_sweep, {label}: {rates[label]:7.1f} flights/s [{spread(ts, args.runs)}]"
                  f", cpu stolen by the host up to {100 * max(steal[label]):.0f} % of a core")
        # Closing three clusters logs heartbeat errors from workers whose scheduler went
        # first: harmless, not results.
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
        keys = list(times)
        if len(keys) >= 2 and keys[0].startswith("1 ") and keys[1].startswith("2 "):
            ratios = [a / b for a, b in zip(times[keys[0]], times[keys[1]], strict=True)]
            print(f"scaling 1 -> 2 workers: median {statistics.median(ratios):.2f}x, rounds "
                  + ", ".join(f"{r:.2f}" for r in ratios) + " (linear: 2.00)")


BASELINE_MODULES = {  # path at the baseline revision -> module name it is loaded as
    "sim/integrate.py": "baseline_sim_integrate",
    "sim/dispersion.py": "baseline_sim_dispersion",
    "replay/dispersion_report.py": "baseline_replay_dispersion_report",
    "replay/sweep_cluster.py": "baseline_replay_sweep_cluster",
}


def load_baseline(rev: str, where: Path) -> dict[str, object]:
    """The sweep of git revision `rev` as modules under `where` (on sys.path): its
    run_chunk, run_sweep and local cluster helpers."""
    import importlib
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    has_package = subprocess.run(["git", "-C", str(root), "cat-file", "-e",
                                  f"{rev}:sweep/fast.py"], capture_output=True).returncode == 0
    if has_package:
        from bench_sweep_cone import load_old

        from sweep.spec import make_spec

        old = load_old(rev, where)
        return {"run_chunk": old["chunk"].run_chunk, "make_spec": make_spec,
                "run_sweep": old["cluster"].run_sweep}
    for path, name in BASELINE_MODULES.items():
        text = subprocess.run(["git", "-C", str(root), "show", f"{rev}:{path}"],
                              capture_output=True, text=True, check=True).stdout
        for other, other_name in BASELINE_MODULES.items():
            dotted = other.removesuffix(".py").replace("/", ".")
            text = text.replace(f"from {dotted} import", f"from {other_name} import")
        (where / f"{name}.py").write_text(text)
    sys.path.insert(0, str(where))
    disp = importlib.import_module("baseline_sim_dispersion")
    cluster = importlib.import_module("baseline_replay_sweep_cluster")
    return {"run_chunk": disp.run_chunk, "make_spec": disp.make_spec,
            "run_sweep": cluster.run_sweep}


def compare(rev: str, spec, vehicle, sub: list[int], args: argparse.Namespace) -> None:
    """This code against revision `rev`, timed in turns round by round: ratios new/old."""
    from distributed import Client, LocalCluster

    with contextlib.ExitStack() as stack:
        where = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="bench-base-")))
        old = load_baseline(rev, where)
        old_spec = old["make_spec"](spec.base, VARY, args.runs, 0, "normal")
        tasks = chunks(range(args.runs), DEFAULT_CHUNK_RUNS)
        cache = ProbeCache()
        figures: dict[str, dict[str, Callable[[], object]]] = {
            "fast path, in process": {
                "old": lambda: [old["run_chunk"](old_spec, vehicle, idx) for idx in tasks],
                "new": lambda: [run_chunk(spec, vehicle, idx, cache=cache) for idx in tasks]},
            f"exact batch path ({len(sub)} runs)": {
                "old": lambda: old["run_chunk"](old_spec, vehicle, sub, method="exact"),
                "new": lambda: run_chunk(spec, vehicle, sub, method="exact")},
        }
        runs = {"fast path, in process": args.runs}
        if not args.no_cluster:
            # One cluster for both: the workers import the old modules through PYTHONPATH.
            env = dict(WORKER_ENV, PYTHONPATH=os.pathsep.join(
                [str(where), os.environ.get("PYTHONPATH", "")]).rstrip(os.pathsep))
            import dask

            with dask.config.set({"distributed.nanny.pre-spawn-environ": env}):
                cluster = stack.enter_context(LocalCluster(
                    n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                    dashboard_address=None, silence_logs=logging.ERROR,
                    scheduler_kwargs={"dashboard_address": "127.0.0.1:0"}))
            client = stack.enter_context(Client(cluster))
            tmp = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="bench-sweep-")))

            def sweep_with(fn: Callable[..., object], sp: object) -> Callable[[], object]:
                def go() -> object:
                    out = tmp / "r.csv"
                    fn(sp, vehicle, out, client=client, progress=None)
                    out.unlink()
                    return None
                return go

            figures["run_sweep, LocalCluster 2 worker processes x 1 thread"] = {
                "old": sweep_with(old["run_sweep"], old_spec),
                "new": sweep_with(run_sweep, spec)}
            runs["run_sweep, LocalCluster 2 worker processes x 1 thread"] = args.runs
        for label, impls in figures.items():
            n = runs.get(label, len(sub))
            wall: dict[str, list[float]] = {"old": [], "new": []}
            cpu: dict[str, list[float]] = {"old": [], "new": []}
            for rnd in range(args.repeats + 1):  # round 0: warm-up (probe tables, imports)
                order = ("old", "new") if rnd % 2 else ("new", "old")  # no first-mover bias
                for which in order:
                    fn = impls[which]
                    c0, t0 = time.process_time(), time.perf_counter()
                    fn()
                    if rnd:
                        wall[which].append(time.perf_counter() - t0)
                        cpu[which].append(time.process_time() - c0)
            ratios = [o / w for o, w in zip(wall["old"], wall["new"], strict=True)]
            line = (f"{label}: old ({rev}) {n / statistics.median(wall['old']):7.1f} "
                    f"[{spread(wall['old'], n)}], new {n / statistics.median(wall['new']):7.1f}"
                    f" [{spread(wall['new'], n)}] flights/s; speed new/old, wall: median "
                    f"{statistics.median(ratios):.3f} (rounds "
                    + ", ".join(f"{r:.2f}" for r in ratios) + ")")
            if "cluster" not in label.lower():  # this process's CPU time: less load noise
                cr = [o / w for o, w in zip(cpu["old"], cpu["new"], strict=True)]
                line += (f", CPU time: median {statistics.median(cr):.3f} "
                         f"(range {min(cr):.2f}-{max(cr):.2f})")
            print(line, flush=True)
        logging.getLogger("distributed").setLevel(logging.CRITICAL)


def cpu_steal() -> float:
    """CPU seconds the hypervisor gave to others (all cpus; /proc/stat), 0 if unknown."""
    try:
        fields_ = Path("/proc/stat").read_text().splitlines()[0].split()
        return float(fields_[8]) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return 0.0


if __name__ == "__main__":
    main()

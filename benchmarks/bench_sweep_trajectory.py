"""Benchmark: flights per second of the trajectory sweep against the single-run loop.

    python benchmarks/bench_sweep_trajectory.py [--runs 2048] [--loop-runs 6] [--repeats 3]
                                                [--chunk 1024] [--no-cluster]

The issue's case (issue 14, "Performance": "the sweep can vary trajectory parameters
(launch angle, thrust scale, wind) at no less than 200 flights per second on 2 cores"):
`burnout sweep flight` with `--vary` of the launch elevation, thrust scale and a constant
wind (VARY below; dispersions assumed), every run its trajectory pad to impact and its
burnout window (33 s to vacuum at the sweep's 200 Hz) on its own f1, f2. Measured in the
same process and run:

- the single-run loop on the first `--loop-runs` runs: per run `sim.trajectory.fly` of its
  launch conditions, `sim.flight_aero.with_trajectory_aero`, `sim.integrate.integrate` of
  the window and `run_metrics`, plus the trajectory metrics' samples (what one run of the
  sweep computes, one at a time); and `sim.flight.simulate_flight` of the whole flight
  (900 s at 100 Hz, what `burnout simulate flight` computes: more than the sweep needs);
- the trajectory sweep in process (`run_chunk` in chunks of `--chunk`, one core, no dask,
  no results file; its probe setup shared by the chunks as in `run_sweep`);
- `sweep.cluster.run_sweep` on a dask LocalCluster of 2 worker processes, one thread each
  (what `burnout sweep` starts on these machines), draws checked, results file written
  and sorted, cluster start-up not timed.

Each figure is the median of `--repeats` timed calls after an untimed warm-up: CPU time
(`time.process_time`) of this process for the in-process figures, wall time for the
cluster; the load average (`os.getloadavg`) is printed beside each. The host is shared:
the ratios within one run are what to compare.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402 - after the BLAS thread settings, which numpy reads on import
import statistics  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from sim.flight import simulate_flight  # noqa: E402
from sim.flight_aero import launch_vehicle_of, with_trajectory_aero  # noqa: E402
from sim.integrate import integrate  # noqa: E402
from sim.model import build_model  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.trajectory import fly  # noqa: E402
from sim.vehicle import load_vehicle  # noqa: E402
from sweep.cluster import local_client, run_sweep  # noqa: E402
from sweep.fast import ProbeCache  # noqa: E402
from sweep.metrics import run_metrics  # noqa: E402
from sweep.spec import make_spec, run_scenario  # noqa: E402
from sweep.trajectory import (  # noqa: E402
    TRAJECTORY_CHUNK_RUNS,
    launch_conditions,
    trajectory_chunk,
)

VARY = ["launch_elevation_deg=normal(85, 1)", "thrust_scale=normal(1, 0.02)",
        "wind_east_m_s=normal(0, 5)", "wind_north_m_s=normal(0, 5)"]
WINDOW_S = 33.0
RATE_HZ = 200.0


def _load() -> str:
    return f"load average {os.getloadavg()[0]:.2f}"


def _median_cpu(fn, repeats: int) -> tuple[float, list[float]]:
    fn()  # warm-up, untimed
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return statistics.median(times), times


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=2048)
    ap.add_argument("--loop-runs", type=int, default=6)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--chunk", type=int, default=TRAJECTORY_CHUNK_RUNS)
    ap.add_argument("--no-cluster", action="store_true")
    args = ap.parse_args()
    flight = load_scenario("flight")
    vehicle = load_vehicle(flight.vehicle)
    lv = launch_vehicle_of(vehicle)
    window = flight.with_overrides({"flight": False, "duration_s": WINDOW_S,
                                    "rate_hz": RATE_HZ})
    spec = make_spec(window, VARY, args.runs, 0, "flight", trajectory=True)
    print(f"{args.runs} runs of `burnout sweep flight`, window {WINDOW_S:g} s at "
          f"{RATE_HZ:g} Hz; {_load()}")

    loop = [run_scenario(spec, i) for i in range(args.loop_runs)]

    def single_loop() -> None:
        for sc in loop:
            tr = fly(lv, launch_conditions(sc))
            veh = with_trajectory_aero(vehicle, tr, WINDOW_S + 1.0)
            m = build_model(veh, sc.with_overrides({"aero_source": "paper-reconstruction"}))
            run_metrics(integrate(m, WINDOW_S, RATE_HZ))
            tr.sample([tr.event_time("apogee") or 0.0, tr.event_time("impact") or 0.0,
                       tr.burnout_s])

    t_loop, ts = _median_cpu(single_loop, args.repeats)
    rate_loop = args.loop_runs / t_loop
    print(f"single-run loop (fly + window), {args.loop_runs} runs: {rate_loop:6.1f} "
          f"flights/s CPU [{min(ts):.2f}-{max(ts):.2f} s]; {_load()}")

    whole = flight.with_overrides({"flight": True})
    t_sim, ts = _median_cpu(lambda: simulate_flight(whole, vehicle), max(1, args.repeats))
    print(f"simulate_flight, whole flight at 100 Hz, 1 run: {1 / t_sim:6.2f} flights/s CPU "
          f"[{min(ts):.2f}-{max(ts):.2f} s]; {_load()}")

    cache = ProbeCache()
    idx = np.arange(args.runs)

    def in_process() -> None:
        for a in range(0, args.runs, args.chunk):
            trajectory_chunk(spec, vehicle, idx[a : a + args.chunk], cache)

    w0 = time.perf_counter()
    t_fast, ts = _median_cpu(in_process, args.repeats)
    wall = (time.perf_counter() - w0) / (args.repeats + 1)
    rate_fast = args.runs / t_fast
    print(f"trajectory sweep in process, one core: {rate_fast:6.1f} flights/s CPU "
          f"[{args.runs / max(ts):.1f}-{args.runs / min(ts):.1f}], {rate_fast / rate_loop:.0f}x "
          f"the loop ({args.runs / wall:.1f} flights/s wall); {_load()}")
    if args.no_cluster:
        return
    with local_client(2) as client, tempfile.TemporaryDirectory() as tmp:
        walls, cpus = [], []
        for k in range(args.repeats + 1):
            out = Path(tmp) / f"r{k}.csv"
            c0 = client.run(time.process_time)
            t0 = time.perf_counter()
            run_sweep(spec, vehicle, out, chunk=args.chunk, client=client, progress=None)
            if k:  # the first is the warm-up (imports in the workers)
                walls.append(time.perf_counter() - t0)
                c1 = client.run(time.process_time)
                # The busier worker's CPU time: the sweep's time on 2 cores of its own.
                cpus.append(max(c1[w] - c0[w] for w in c1))
        rate = args.runs / statistics.median(walls)
        rate_cpu = args.runs / statistics.median(cpus)
        print(f"run_sweep, LocalCluster 2 worker processes: {rate:6.1f} flights/s wall "
              f"[{args.runs / max(walls):.1f}-{args.runs / min(walls):.1f}], "
              f"{rate_cpu:6.1f} flights/s by the busier worker's CPU time "
              f"[{args.runs / max(cpus):.1f}-{args.runs / min(cpus):.1f}], "
              f"{rate_cpu / rate_loop:.0f}x the loop; {_load()}")


if __name__ == "__main__":
    main()

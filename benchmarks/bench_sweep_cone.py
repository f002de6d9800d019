"""Benchmark: what the exo-cone columns (issue 13) cost the sweep's fast path.

    python benchmarks/bench_sweep_cone.py [--runs 512] [--durations 10,30,60] [--repeats 3]
                                          [--baseline REV]

Flights per second of `sweep.fast.fast_metrics` (in process, one core, no dask, no
results file) on the elastic `normal` scenario of bench_sweep.py (its VARY) at 200 Hz,
for each duration, against the fast path of git revision REV (default 4550dfd, before
the exo cone: the angles only and the peak-angle metric), timed in turns, round by
round, in the same process. The old `sweep/fast.py` and `sweep/metrics.py` are written
to a temporary directory under other names with their imports pointed at each other (the
rest of the package is today's). Each figure is the median of `--repeats` timed calls
after an untimed warm-up; the ratio new / old is printed per duration.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402 - after the BLAS thread settings, which numpy reads on import
import importlib  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from types import ModuleType  # noqa: E402

from sim.scenario import load_scenario  # noqa: E402
from sim.vehicle import load_vehicle  # noqa: E402
from sweep.fast import ProbeCache, fast_metrics  # noqa: E402
from sweep.spec import make_spec, run_scenario  # noqa: E402

VARY = ["restoring_scale=normal(1, 0.05)", "damping_scale=normal(1, 0.1)",
        "roll_rate_scale=normal(1, 0.05)", "pitch_rate_rad_s=normal(0.882, 0.1)",
        "yaw_rad=normal(0.035, 0.005)"]
ROOT = Path(__file__).resolve().parent.parent


def _old_fast(rev: str, tmp: Path) -> ModuleType:
    """`sweep/fast.py` of `rev`, importing `sweep/metrics.py` of `rev`."""
    def show(path: str) -> str:
        return subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{path}"],
                              capture_output=True, text=True, check=True).stdout

    (tmp / "old_sweep_metrics.py").write_text(show("sweep/metrics.py"))
    (tmp / "old_sweep_fast.py").write_text(
        show("sweep/fast.py").replace("from sweep.metrics import", "from old_sweep_metrics import"))
    sys.path.insert(0, str(tmp))
    return importlib.import_module("old_sweep_fast")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=512)
    ap.add_argument("--durations", default="10,30,60")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline", default="4550dfd")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        old = _old_fast(args.baseline, Path(tmp))
        for duration in (float(d) for d in args.durations.split(",")):
            base = load_scenario("normal").with_overrides({"duration_s": duration,
                                                           "rate_hz": 200.0})
            spec = make_spec(base, VARY, args.runs, 7, "normal")
            vehicle = load_vehicle(base.vehicle)
            scenarios = [run_scenario(spec, i) for i in range(spec.n)]
            paths = {"old (peak angle only)": (old.fast_metrics, old.ProbeCache()),
                     "new (with exo cone)": (fast_metrics, ProbeCache())}
            times: dict[str, list[float]] = {k: [] for k in paths}
            for fn, cache in paths.values():
                fn(spec, vehicle, scenarios, cache)  # warm-up: probes, caches
            for _ in range(args.repeats):
                for name, (fn, cache) in paths.items():
                    t0 = time.perf_counter()
                    fn(spec, vehicle, scenarios, cache)
                    times[name].append(time.perf_counter() - t0)
            rate = {k: args.runs / statistics.median(v) for k, v in times.items()}
            line = ", ".join(f"{k} {v:.0f} flights/s" for k, v in rate.items())
            new, base_rate = rate["new (with exo cone)"], rate["old (peak angle only)"]
            print(f"{duration:g} s flights, {args.runs} runs, one core: {line}; "
                  f"new/old {new / base_rate:.2f}", flush=True)


if __name__ == "__main__":
    main()

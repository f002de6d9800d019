"""Benchmark: runs per second of the sweep's batch path against a loop over the single run.

    python benchmarks/bench_sweep.py [--runs 64] [--repeats 3] [--rate 200]

Both paths integrate the same drawn scenarios (case5, 6 s, `--vary
joint_stiffness_scale=lognormal(0, 0.5) --vary roll_rate_scale=normal(1, 0.05)`), rigid
and elastic: `sim.dispersion.integrate_batch` (runs batched through one expm_batch per time
chunk) against `sim.integrate.integrate` called once per run. Model building (the FE modes of
each joint stiffness) is done once beforehand and not timed. Prints the median of the
repeats, the largest state difference, and the machine.
"""

from __future__ import annotations

import argparse
import os
import platform

import numpy as np
from timing import timed  # benchmarks/timing.py (scripts run from their folder)

from sim.dispersion import integrate_batch, make_spec, run_scenario
from sim.integrate import integrate
from sim.model import build_model
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle

VARY = ["joint_stiffness_scale=lognormal(0, 0.5)", "roll_rate_scale=normal(1, 0.05)"]
DURATION_S = 6.0




def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--rate", type=float, default=200.0)
    args = ap.parse_args()
    print(f"machine: {platform.machine()}, {os.cpu_count()} cpus, {platform.processor() or '?'}, "
          f"Python {platform.python_version()}, numpy {np.__version__}")
    print(f"case5, {args.runs} runs, {DURATION_S:g} s at {args.rate:g} Hz, "
          f"median of {args.repeats}")
    vehicle = load_vehicle("nitehawk9")
    for rigid in (True, False):
        base = load_scenario("case5").with_overrides(
            {"rigid": rigid, "duration_s": DURATION_S, "rate_hz": args.rate})
        spec = make_spec(base, VARY, args.runs, 0, "case5")
        models = [build_model(vehicle, run_scenario(spec, i)) for i in range(args.runs)]
        t_loop, singles = timed(lambda ms=models: [integrate(m, DURATION_S, args.rate)
                                                   for m in ms], args.repeats)
        t_batch, batch = timed(lambda ms=models: integrate_batch(ms, DURATION_S, args.rate),
                               args.repeats)
        diff = max(float(np.max(np.abs(a.states - b.states)))
                   for a, b in zip(batch, singles, strict=True))  # type: ignore[arg-type]
        label = "rigid  " if rigid else "elastic"
        print(f"{label} (state dim {models[0].layout.dim}): batch {args.runs / t_batch:7.1f} "
              f"runs/s, single-run loop {args.runs / t_loop:7.1f} runs/s, "
              f"ratio {t_loop / t_batch:4.2f}x, max state difference {diff:.1e}")


if __name__ == "__main__":
    main()

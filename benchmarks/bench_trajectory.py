"""Benchmark: the whole-flight trajectory, and a whole-flight `burnout simulate`, beside RocketPy.

    python benchmarks/bench_trajectory.py [--repeats N]

Prints medians of N repeats for: the two-stage nitehawk9 trajectory from the pad to
impact (sim.trajectory.fly), the same sampled at 100 Hz, the whole-flight simulation
of the packaged `flight` scenario at 100 Hz (trajectory + rigid attitude model from
burnout, what `burnout simulate flight` computes), and, in the same run, the single-stage
check vehicle to apogee in burnout and in RocketPy (6 DOF, rtol 1e-8: the flight of
docs/trajectory-comparison.md). Targets (issue 14): trajectory < 0.5 s; whole-flight
simulate at 100 Hz < 2 s.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import sys
from pathlib import Path

import numpy as np
from timing import timed  # benchmarks/timing.py (scripts run from their folder)

from sim.flight import simulate_flight
from sim.launch import LaunchConditions
from sim.launch_vehicle import load_launch_vehicle
from sim.scenario import load_scenario
from sim.trajectory import fly
from sim.vehicle import load_vehicle

ROOT = Path(__file__).resolve().parents[1]


def _comparison():
    spec = importlib.util.spec_from_file_location("trajectory_comparison",
                                                  ROOT / "docs" / "trajectory_comparison.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, numpy {np.__version__}")
    lv = load_launch_vehicle("nitehawk9")
    cond = LaunchConditions(pad_hold_s=2.0)
    t_fly, tr = timed(lambda: fly(lv, cond), args.repeats)
    grid = np.arange(0.0, tr.end_s, 0.01)
    t_sample, _ = timed(lambda: tr.sample(grid), args.repeats)
    print(f"nitehawk9 trajectory pad to impact ({tr.end_s:.0f} s, {tr.integration_steps} "
          f"steps): {t_fly * 1e3:.0f} ms (target < 500 ms); sampled at 100 Hz "
          f"({grid.size} samples): {t_sample * 1e3:.0f} ms")
    sc, veh = load_scenario("flight"), load_vehicle("nitehawk9")
    t_sim, run = timed(lambda: simulate_flight(sc, veh), args.repeats)
    print(f"whole-flight simulation, 100 Hz ({len(run.track)} samples): {t_sim * 1e3:.0f} ms "
          "(target < 2000 ms)")
    tc = _comparison()
    single = load_launch_vehicle(tc.VEHICLE)
    t_ours, _ = timed(lambda: fly(single, tc.CONDITIONS), args.repeats)
    t_rp, _ = timed(lambda: tc.rocketpy_flight(single, tc.CONDITIONS),
                    max(1, args.repeats // 2))
    print(f"single-stage check vehicle to apogee: burnout {t_ours * 1e3:.1f} ms (to impact), "
          f"RocketPy {t_rp * 1e3:.0f} ms (to apogee); ratio {t_rp / t_ours:.0f}x")


if __name__ == "__main__":
    main()

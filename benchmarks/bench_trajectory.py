"""Benchmark: the whole-flight trajectory, the precompute before `burnout run flight`, and
a whole-flight `burnout simulate`, beside RocketPy.

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_trajectory.py [--repeats N] [--starts N]

CPU-time medians (`time.process_time`: a loaded shared machine slows the wall clock far
more) of N repeats, each figure beside the trajectory alone measured in the same run:

- the nitehawk9 trajectory from the pad to impact (sim.trajectory.fly): the baseline;
- the same sampled at 100 Hz;
- `sim.flight.simulate_flight` of the packaged `flight` scenario at 100 Hz (trajectory,
  f1/f2 tables to the vacuum hand-over, the paper's model to it, the torque-free closed
  form after): what `burnout simulate flight` computes;
- the whole precompute of `burnout run flight` (`telemetry.flight_feed.build_flight`:
  the above plus barometer, GPS and magnetometer);
- the same attitude with the linear model integrated over the whole flight (the
  pre-closed-form cost, `closed_form=False`), for the ratio;
- time to first sample of `burnout run flight` (wall time from the spawn to its first
  ATTITUDE on a loopback UDP socket) against `burnout run` of the paper scenario in the
  same rounds: the difference is what the flight adds before the pacer starts;
- the single-stage check vehicle in burnout and in RocketPy (6 DOF, rtol 1e-8, to
  apogee), as docs/trajectory-comparison.md flies it.

Targets (issue 14): trajectory < 0.5 s before a real-time run; whole-flight simulate at
100 Hz < 2 s. The load average is printed with the figures.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import statistics
import sys
from pathlib import Path

import numpy as np
from timing import cpu_timed, first_message_s  # benchmarks/timing.py (run from the folder)

from sim.flight import simulate_flight
from sim.launch import LaunchConditions
from sim.launch_vehicle import load_launch_vehicle
from sim.scenario import load_scenario
from sim.trajectory import fly
from sim.vehicle import load_vehicle
from telemetry.flight_feed import build_flight

ROOT = Path(__file__).resolve().parents[1]
ATTITUDE_ID = 30


def _comparison():
    spec = importlib.util.spec_from_file_location("trajectory_comparison",
                                                  ROOT / "docs" / "trajectory_comparison.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def first_sample_s(scenario: str, timeout_s: float = 60.0) -> float:
    """Wall time from spawning `burnout run SCENARIO` to its first ATTITUDE."""
    return first_message_s([scenario, "--no-mcap", "--duration", "30"], ATTITUDE_ID, timeout_s,
                           env=dict(os.environ, OPENBLAS_NUM_THREADS="1"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--starts", type=int, default=3, help="rounds of the start-up timing")
    ap.add_argument("--no-rocketpy", action="store_true")
    args = ap.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
          f"Python {platform.python_version()}, numpy {np.__version__}; load average "
          f"{os.getloadavg()[0]:.1f} at the start")
    lv = load_launch_vehicle("nitehawk9")
    cond = LaunchConditions(pad_hold_s=2.0)
    t_fly, tr = cpu_timed(lambda: fly(lv, cond), args.repeats)
    grid = np.arange(0.0, tr.end_s, 0.01)
    t_sample, _ = cpu_timed(lambda: tr.sample(grid), args.repeats)
    sc, veh = load_scenario("flight"), load_vehicle("nitehawk9")
    t_sim, run = cpu_timed(lambda: simulate_flight(sc, veh), args.repeats)
    t_pre, _ = cpu_timed(lambda: build_flight(sc, veh, 0), args.repeats)
    t_int, _ = cpu_timed(lambda: simulate_flight(sc, veh, closed_form=False), args.repeats)
    print(f"trajectory pad to impact ({tr.end_s:.0f} s, {tr.integration_steps} steps): "
          f"{t_fly * 1e3:.0f} ms CPU (target < 500 ms); sampled at 100 Hz ({grid.size}): "
          f"{t_sample * 1e3:.0f} ms")
    print(f"simulate_flight, 100 Hz ({len(run.track)} samples, torque-free from "
          f"{run.vacuum_s:.2f} s): {t_sim * 1e3:.0f} ms CPU = {t_sim / t_fly:.2f} x trajectory "
          "(target < 2000 ms)")
    print(f"run-flight precompute (build_flight): {t_pre * 1e3:.0f} ms CPU = "
          f"{t_pre / t_fly:.2f} x trajectory")
    print(f"same attitude, linear model integrated to impact: {t_int * 1e3:.0f} ms CPU = "
          f"{t_int / t_fly:.2f} x trajectory ({t_int / t_sim:.1f} x simulate_flight)")
    print(f"load average {os.getloadavg()[0]:.1f}")
    paper, flight = [], []
    for _ in range(args.starts):
        paper.append(first_sample_s("rigid-normal"))
        flight.append(first_sample_s("flight"))
    mp, mf = statistics.median(paper), statistics.median(flight)
    print(f"first ATTITUDE, wall (median of {args.starts}): burnout run flight {mf:.2f} s, "
          f"burnout run rigid-normal {mp:.2f} s, difference {mf - mp:+.2f} s; load average "
          f"{os.getloadavg()[0]:.1f}")
    if args.no_rocketpy:
        return
    tc = _comparison()
    single = load_launch_vehicle(tc.VEHICLE)
    t_ours, _ = cpu_timed(lambda: fly(single, tc.CONDITIONS), args.repeats)
    t_rp, _ = cpu_timed(lambda: tc.rocketpy_flight(single, tc.CONDITIONS),
                        max(1, args.repeats // 2))
    print(f"single-stage check vehicle: burnout {t_ours * 1e3:.1f} ms CPU (to impact), "
          f"RocketPy {t_rp * 1e3:.0f} ms (to apogee); ratio {t_rp / t_ours:.0f}x; load "
          f"average {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()

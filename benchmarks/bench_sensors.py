"""Benchmark: sensor cost per sample, and what is left of a 1 kHz real-time loop.

    python benchmarks/bench_sensors.py [--repeats N]

Prints medians of N repeats for: one gyroscope + accelerometer `step` (one sample at a
time, mems-typical preset with noise), the chunked path the real-time loop uses
(InstrumentedStepper: dynamics + both sensors, 32-sample chunks), and the batch
throughput of InstrumentSuite.measure over a 10 s run. Target (issue): the sensors
leave the 1 kHz loop at least 90 % idle, i.e. under 100 us per sample.
"""

from __future__ import annotations

import argparse

import numpy as np
from timing import timed  # benchmarks/timing.py (scripts run from their folder)

from sim.instruments import InstrumentedStepper, InstrumentSuite
from sim.integrate import Stepper
from sim.model import build_model
from sim.scenario import load_scenario
from sim.sensors import from_preset
from sim.simulation import simulate
from sim.vehicle import load_vehicle

RATE_HZ = 1000.0




def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    n = 2000
    imu = from_preset("mems-typical", RATE_HZ, np.random.default_rng(0))
    w, f = np.array([27.7, 0.3, -0.2]), np.array([1.0, 2.0, 3.0])

    def steps() -> None:
        for _ in range(n):
            imu.gyroscope.step(w, specific_force=f)
            imu.accelerometer.step(f)

    t_step = timed(steps, args.repeats)[0] / n
    model = build_model(load_vehicle("nitehawk9"), load_scenario("case5"))

    def chunked() -> None:
        suite = InstrumentSuite.from_preset("mems-typical", RATE_HZ, np.random.default_rng(0))
        ist = InstrumentedStepper(Stepper(model, 1.0 / RATE_HZ), suite)
        ist.first()
        for _ in range(n):
            ist.advance()

    def dynamics_only() -> None:
        st = Stepper(model, 1.0 / RATE_HZ)
        for _ in range(n):
            st.advance()

    t_chunk = timed(chunked, args.repeats)[0] / n
    t_dyn = timed(dynamics_only, args.repeats)[0] / n
    obs = simulate(load_scenario("case5").with_overrides({"duration_s": 10.0})).observation
    t_batch = timed(lambda: InstrumentSuite.from_preset(
        "mems-typical", RATE_HZ, np.random.default_rng(0)).measure(obs), args.repeats)[0]
    print(f"step(), gyro + accel, one sample at a time: {t_step * 1e6:.1f} us per sample "
          f"({100 * (1 - t_step * RATE_HZ):.0f} % of a 1 kHz loop left)")
    print(f"real-time path, dynamics + gyro + accel in 32-sample chunks: {t_chunk * 1e6:.1f} us "
          f"per sample ({100 * (1 - t_chunk * RATE_HZ):.0f} % idle); dynamics alone "
          f"{t_dyn * 1e6:.1f} us, so the sensors add {(t_chunk - t_dyn) * 1e6:.1f} us")
    print(f"batch measure of a 10 s run ({len(obs.t_s)} samples): {t_batch * 1e3:.1f} ms, "
          f"{len(obs.t_s) / t_batch / 1e3:.0f} k samples/s")


if __name__ == "__main__":
    main()

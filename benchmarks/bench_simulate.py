"""Benchmark: a 10 s normal flight at 1 kHz output, batch path, against solve_ivp.

    python benchmarks/bench_simulate.py [--repeats N]

Prints medians of N repeats for: our batch path (Magnus, vectorised), the baseline
scipy solve_ivp(DOP853, rtol 1e-9) on the same right-hand side (model.derivative)
in the same run, their ratio, the largest state difference, the real-time factor,
and the per-sample cost of the sample-by-sample Stepper used by the real-time loop.
Targets (issue): >= 20x the baseline at a state difference < 1e-6 rad, >= 200x real
time. The baseline runs with atol 1e-12 (the angles are ~1e-3 rad, so the default
atol 1e-6 would not resolve a 1e-6 rad comparison); its figure with the default atol
is printed too.
"""

from __future__ import annotations

import argparse
import os
import platform

import numpy as np
from scipy.integrate import solve_ivp
from timing import timed  # benchmarks/timing.py (scripts run from their folder)

from sim.integrate import Stepper, integrate
from sim.model import build_model
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle

DURATION_S = 10.0
RATE_HZ = 1000.0




def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    args = ap.parse_args()
    # The targets are for the rigid equations (3)-(5): `rigid-normal`. The elastic
    # model is timed below, against the rigid one in the same run.
    model = build_model(
        load_vehicle("nitehawk9"),
        load_scenario("rigid-normal").with_overrides({"duration_s": DURATION_S}),
    )
    t_ours, run = timed(lambda: integrate(model, DURATION_S, RATE_HZ), args.repeats)
    grid = run.t_s

    def baseline(atol: float):
        return solve_ivp(
            model.derivative,
            (0.0, DURATION_S),
            model.initial_state(),
            method="DOP853",
            rtol=1e-9,
            atol=atol,
            t_eval=grid,
        )

    base_repeats = max(3, args.repeats // 2)
    t_base, sol = timed(lambda: baseline(1e-12), base_repeats)
    t_base_default, sol_default = timed(lambda: baseline(1e-6), base_repeats)
    diff = float(np.max(np.abs(sol.y.T - run.states)))
    diff_angles = float(np.max(np.abs(sol.y[:2].T - run.states[:, :2])))

    n_steps = 5000
    stepper = Stepper(model, 1.0 / RATE_HZ)

    def step_all():
        for _ in range(n_steps):
            stepper.advance()

    t_step, _ = timed(step_all, 3)

    # Elastic against rigid (issue: the elastic case5 10 s flight >= 100x real time).
    vehicle = model.vehicle
    case5 = load_scenario("case5").with_overrides({"duration_s": DURATION_S})
    normal_el = build_model(
        vehicle, load_scenario("normal").with_overrides({"duration_s": DURATION_S})
    )
    elastic = build_model(vehicle, case5)
    rigid = build_model(vehicle, case5.with_overrides({"rigid": True}))
    integrate(elastic, 0.1, RATE_HZ)  # modes computed and cached outside the timing
    t_el, _ = timed(lambda: integrate(elastic, DURATION_S, RATE_HZ), args.repeats)
    t_rg, _ = timed(lambda: integrate(rigid, DURATION_S, RATE_HZ), args.repeats)
    integrate(normal_el, 0.1, RATE_HZ)
    t_nel, _ = timed(lambda: integrate(normal_el, DURATION_S, RATE_HZ), args.repeats)
    print(
        f"machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, "
        f"python {platform.python_version()}, numpy {np.__version__}"
    )
    print(
        f"batch path (10 s at 1 kHz, {len(grid)} samples): median {t_ours * 1e3:.1f} ms "
        f"over {args.repeats}"
    )
    print(
        f"baseline solve_ivp DOP853 rtol 1e-9 atol 1e-12: median {t_base * 1e3:.0f} ms "
        f"({sol.nfev} evaluations) -> ratio {t_base / t_ours:.1f}x"
    )
    print(
        f"baseline with the default atol 1e-6: median {t_base_default * 1e3:.0f} ms "
        f"({sol_default.nfev} evaluations) -> ratio {t_base_default / t_ours:.1f}x"
    )
    print(
        f"max state difference vs baseline (atol 1e-12): {diff:.2e} (angles {diff_angles:.2e} rad)"
    )
    print(f"real-time factor of the batch path: {DURATION_S / t_ours:.0f}x")
    print(
        f"stepper: {t_step / n_steps * 1e6:.1f} us per sample (median of 3 x {n_steps}), "
        f"{t_step / n_steps * RATE_HZ * 100:.1f} % of one core at {RATE_HZ:g} Hz"
    )
    print(
        f"case5 elastic ({elastic.layout.dim} states): median {t_el * 1e3:.1f} ms, "
        f"{DURATION_S / t_el:.0f}x real time; rigid ({rigid.layout.dim} states) "
        f"{t_rg * 1e3:.1f} ms, {DURATION_S / t_rg:.0f}x; elastic / rigid {t_el / t_rg:.1f}"
    )
    print(f"normal elastic: median {t_nel * 1e3:.1f} ms, {DURATION_S / t_nel:.0f}x real time")


if __name__ == "__main__":
    main()

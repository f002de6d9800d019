"""Benchmark: the two-body joint model (issue 13) against its pure-Python RK4 of git d94082e.

    python benchmarks/bench_twobody.py [--duration 60] [--repeats 3] [--baseline REV]
                                       [--sweep-runs 16]

CPU time (`time.process_time`) of `sim.twobody.simulate_two_body` on Case 5 inputs with
5 % joint damping at 7.6e4 and 1e6 lb-in/rad, for `--duration` s of flight from burnout,
today's (numba-compiled kernel, compile cache warmed by an untimed call) against the
pure-Python version of revision REV (written to a temporary directory under another
module name, so both run in this process, in turns). Medians of `--repeats`. Then the
sweep's two-body path (`sweep.twobody.two_body_metrics`) in flights per second for
`--sweep-runs` flights. Prints `uptime` beside the figures: the machine is shared.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402 - after the BLAS thread settings, which numpy reads on import
import importlib.util  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

from sim.scenario import load_scenario  # noqa: E402
from sim.twobody import simulate_two_body  # noqa: E402
from sim.units import N_M_PER_LBF_IN  # noqa: E402
from sim.vehicle import load_vehicle  # noqa: E402

LBIN = N_M_PER_LBF_IN  # N m/rad per lb-in/rad


def _old_module(rev: str):
    """sim/twobody.py of `rev` as module `twobody_old` (the rest of sim is today's)."""
    root = Path(__file__).resolve().parents[1]
    text = subprocess.run(["git", "-C", str(root), "show", f"{rev}:sim/twobody.py"],
                          check=True, capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / "twobody_old.py"
    path.write_text(text)
    spec = importlib.util.spec_from_file_location("twobody_old", path)
    mod = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    sys.modules["twobody_old"] = mod
    spec.loader.exec_module(mod)  # type: ignore[union-attr]
    return mod


def _cpu(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append(time.process_time() - t0)
    return statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline", default="d94082e")
    ap.add_argument("--sweep-runs", type=int, default=16)
    args = ap.parse_args()
    old = _old_module(args.baseline)
    veh = load_vehicle("nitehawk9")
    k0 = veh.structure.joint_stiffness_n_m_rad
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    simulate_two_body(veh, load_scenario("case5"), 0.1)  # compile (or load the cache)
    for k_lbin in (7.6e4, 1e6):
        sc = load_scenario("case5").with_overrides({
            "joint_stiffness_scale": k_lbin * LBIN / k0, "joint_damping_ratio": 0.05,
            "two_body": True})
        new = _cpu(lambda sc=sc: simulate_two_body(veh, sc, args.duration), args.repeats)
        base = _cpu(lambda sc=sc: old.simulate_two_body(veh, sc, args.duration), args.repeats)
        a = simulate_two_body(veh, sc, args.duration).final()
        b = old.simulate_two_body(veh, sc, args.duration).final()
        print(f"{k_lbin:.2g} lb-in/rad, {args.duration:g} s: kernel {new:.3f} s CPU, "
              f"pure Python ({args.baseline}) {base:.3f} s, ratio {base / new:.0f}x; "
              f"final cones/bend new {a[0]:.4f} {a[1]:.4f} {a[2]:.4f}, "
              f"old {b[0]:.4f} {b[1]:.4f} {b[2]:.4f}")
    from sweep.twobody import two_body_metrics

    sc = load_scenario("case5").with_overrides({"joint_stiffness_scale": 7.6e4 * LBIN / k0,
                                                "joint_damping_ratio": 0.05, "two_body": True})
    scs = [sc.with_overrides({"roll_rate_scale": 0.9 + 0.2 * i / max(1, args.sweep_runs - 1)})
           for i in range(args.sweep_runs)]
    two_body_metrics(veh, scs[:1], 0.1)
    cpu = _cpu(lambda: two_body_metrics(veh, scs, args.duration), 1)
    print(f"sweep two-body path: {args.sweep_runs} flights of {args.duration:g} s in "
          f"{cpu:.2f} s CPU: {args.sweep_runs / cpu:.1f} flights/s (one core)")
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()

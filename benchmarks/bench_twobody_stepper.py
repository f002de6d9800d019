"""Benchmark: the two-body joint in the real-time loop (sim.twobody_stepper.TwoBodyStepper).

    python benchmarks/bench_twobody_stepper.py [--seconds 10] [--repeats 3]

CPU time per output sample at 1 kHz of `InstrumentedStepper` (ideal sensors, the
instrument pipeline of `burnout run`) over a two-body Case 5 scenario (7.6e4 and 1e6
lb-in/rad, 5 % joint damping), against the default `sim.integrate.Stepper` of the same
scenario without the joint (the elastic modal model, the run loop's usual path) in the
same process. Medians of `--repeats`; `uptime` printed beside.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402

from sim.instruments import InstrumentedStepper, build_instruments  # noqa: E402
from sim.integrate import Stepper  # noqa: E402
from sim.model import build_model  # noqa: E402
from sim.scenario import load_scenario  # noqa: E402
from sim.twobody_stepper import TwoBodyStepper  # noqa: E402
from sim.units import N_M_PER_LBF_IN  # noqa: E402
from sim.vehicle import load_vehicle  # noqa: E402


def per_sample_us(make, n: int, repeats: int) -> float:
    out = []
    for _ in range(repeats):
        st = make()
        t0 = time.process_time()
        st.first()
        for _ in range(n):
            st.advance()
        out.append((time.process_time() - t0) / n * 1e6)
        st.stepper.close()
    return statistics.median(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    veh = load_vehicle("nitehawk9")
    k0 = veh.structure.joint_stiffness_n_m_rad
    n = round(args.seconds * 1000)
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    base = load_scenario("case5").with_overrides({"duration_s": args.seconds})

    def modal():
        return InstrumentedStepper(Stepper(build_model(veh, base), 1e-3),
                                   build_instruments(veh, base, None))

    print(f"modal Stepper (baseline): {per_sample_us(modal, n, args.repeats):.1f} us/sample")
    for k_lbin in (7.6e4, 1e6):
        sc = base.with_overrides({"two_body": True, "joint_damping_ratio": 0.05,
                                  "joint_stiffness_scale": k_lbin * N_M_PER_LBF_IN / k0})

        def two(sc=sc):
            return InstrumentedStepper(TwoBodyStepper(veh, sc, 1e-3),
                                       build_instruments(veh, sc, None))

        print(f"TwoBodyStepper {k_lbin:.2g} lb-in/rad: "
              f"{per_sample_us(two, n, args.repeats):.1f} us/sample")
    print(subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()

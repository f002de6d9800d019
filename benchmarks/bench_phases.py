"""Benchmark: how long each phase of a real-time chunk takes (sim.lookahead `work`), and the
stepper's CPU per sample, at a high rate's policy (a chunk of lead, every phase urgent).

    python benchmarks/bench_phases.py [--baseline DIR] [--turns 3] [--samples 4096]
                                      [--rate 4000] [--sensors PRESET ...]
                                      [--sensor-faults SPEC] [--models ...]

Each model is stepped as `burnout run` builds it (telemetry/runner.py: the Stepper or the
TwoBodyStepper with prefetch, `pace_phases(128, 128)` above 1.5 kHz, the instruments as
the chunk's stage, then the prepared samples of telemetry.sample_prep without the
stream payloads, `LOOKAHEAD_SAMPLES` = 128), unpaced: after each sample one `work`
call with a slack too short for any phase, which (every phase urgent) runs exactly one
phase, as the 4 kHz loop does each time it has caught up. Every such call is timed
(`time.perf_counter` and process CPU time); per model: the longest, 99th percentile
and median phase (over every phase of every chunk, and per phase of the chunk), and the
process CPU per sample of the whole loop (advance + work). The collector is off while
timed, as in the paced loop (which runs it in its own slack).

`--sensors`: the instruments, `ideal` (the default, as `burnout run`) or sensor presets
(`burnout run --sensors`), each a table of its own; `--sensor-faults`: extra sensor
faults, as `burnout run --sensor-faults` (e.g. 'gyro.z:stuck=0.1@0.2-0.6', within the
run's samples). The stage's phases are the chunk's last ones (sim.instruments).

`--baseline DIR`: a checkout of the code before the change (e.g. `git archive main`);
each turn runs the baseline then this tree (A B A B ...) in fresh processes, the
medians over turns and the ratios printed at the end, `uptime` beside.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import gc  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

HERE = Path(__file__).resolve().parent.parent
MODELS = {"elastic": ("normal", {}), "rigid": ("rigid-normal", {}),
          "twobody": ("normal", {"two_body": True})}
LOOKAHEAD = 128  # telemetry/runner.py LOOKAHEAD_SAMPLES
TOO_SHORT_S = 1e-9  # a slack no phase fits: `work` runs one urgent phase
IDEAL = "ideal"  # --sensors: no preset


def _pct(xs: list[float], q: float) -> float:
    s = sorted(xs)
    return s[min(len(s) - 1, int(q * len(s)))]


def _build(name: str, rate_hz: float, sensors: str | None, faults: str):
    from sim.instruments import InstrumentedStepper, build_instruments
    from sim.integrate import Stepper
    from sim.model import build_model
    from sim.scenario import load_scenario
    from sim.vehicle import load_vehicle

    scenario, overrides = MODELS[name]
    sc = load_scenario(scenario).with_overrides({"rate_hz": rate_hz, **overrides})
    veh = load_vehicle(sc.vehicle)
    if sc.two_body:
        from sim.twobody_stepper import TwoBodyStepper

        st = TwoBodyStepper(veh, sc, 1.0 / sc.rate_hz, prefetch=True)
    else:
        st = Stepper(build_model(veh, sc), 1.0 / sc.rate_hz, prefetch=True,
                     lookahead=LOOKAHEAD)
    st.pace_phases(LOOKAHEAD, LOOKAHEAD)
    from telemetry.sample_prep import prepare_chunks

    # With the runner's prepared samples (telemetry.sample_prep), their phases included;
    # the stream payloads need a vehicle and are left out.
    ist = InstrumentedStepper(st, build_instruments(veh, sc, sensors, extra_faults=faults),
                              lookahead=LOOKAHEAD, annotate=prepare_chunks())
    return st, ist


def child(name: str, samples: int, rate_hz: float, sensors: str | None,
          faults: str = "") -> dict:
    """One model's figures in this process (the tree on sys.path)."""
    import sim

    st, ist = _build(name, rate_hz, sensors, faults)
    ist.first()
    ist.prime()
    for _ in range(2 * LOOKAHEAD):  # warm-up: every phase run once at least
        ist.advance()
        ist.work(lambda: TOO_SHORT_S)
    gc.collect()
    gc.disable()
    by_phase: dict[int, list[tuple[float, float]]] = {}
    clock, cpu = time.perf_counter, time.process_time
    c0 = cpu()
    for _ in range(samples):
        ist.advance()
        i = st._phase if st._next is not None else 0
        w, c = clock(), cpu()
        ran = ist.work(lambda: TOO_SHORT_S)
        c, w = cpu() - c, clock() - w
        if ran:
            by_phase.setdefault(i, []).append((w, c))
    total_cpu = cpu() - c0
    gc.enable()
    st.close()
    every_w = [w for v in by_phase.values() for w, _ in v]
    every_c = [c for v in by_phase.values() for _, c in v]
    return {
        "tree": str(Path(sim.__file__).parent.parent),
        "phases_per_chunk": max(by_phase) + 1,
        "max_ms": max(every_c) * 1e3, "p99_ms": _pct(every_c, 0.99) * 1e3,
        "median_ms": statistics.median(every_c) * 1e3,
        "wall_max_ms": max(every_w) * 1e3, "wall_p99_ms": _pct(every_w, 0.99) * 1e3,
        "cpu_per_sample_us": total_cpu / samples * 1e6,
        "per_phase_p99_ms": [_pct([c for _, c in by_phase[i]], 0.99) * 1e3
                             for i in sorted(by_phase)],
        "per_phase_median_ms": [statistics.median(c for _, c in by_phase[i]) * 1e3
                                for i in sorted(by_phase)],
    }


def _run(tree: Path, name: str, sensors: str, args) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", name,
           "--samples", str(args.samples), "--rate", str(args.rate), "--sensors", sensors,
           "--sensor-faults", args.sensor_faults]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def _uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--baseline", type=Path, help="checkout of the code before the change")
    ap.add_argument("--turns", type=int, default=3)
    ap.add_argument("--samples", type=int, default=4096)
    ap.add_argument("--rate", type=float, default=4000.0)
    ap.add_argument("--sensors", nargs="+", default=[IDEAL], metavar="PRESET",
                    help=f"sensor presets, or {IDEAL} (the default, as `burnout run`)")
    ap.add_argument("--sensor-faults", default="", metavar="SPEC",
                    help="extra sensor faults, as `burnout run --sensor-faults`")
    ap.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    ap.add_argument("--child", choices=list(MODELS), help=argparse.SUPPRESS)
    ap.add_argument("--verbose", action="store_true", help="each run's figures")
    args = ap.parse_args()
    if args.child:
        preset = None if args.sensors[0] == IDEAL else args.sensors[0]
        print(json.dumps(child(args.child, args.samples, args.rate, preset,
                               args.sensor_faults)))
        return
    trees = ([("main", args.baseline.resolve())] if args.baseline else []) + [("this", HERE)]
    print(_uptime())
    results: dict[tuple[str, str], list[dict]] = {}
    for _ in range(args.turns):
        for sensors in args.sensors:
            for name in args.models:
                for label, tree in trees:  # in turns: A B A B ...
                    r = _run(tree, name, sensors, args)
                    results.setdefault((label, f"{name}/{sensors}"), []).append(r)
                    if args.verbose:
                        print(label, name, sensors, json.dumps(r))
    print(_uptime())
    for sensors in args.sensors:
        _table(results, sensors, [f"{m}/{sensors}" for m in args.models], trees, args)


def _table(results, sensors: str, names: list[str], trees, args) -> None:
    keys = ("phases_per_chunk", "max_ms", "p99_ms", "median_ms", "wall_max_ms",
            "wall_p99_ms", "cpu_per_sample_us")
    print(f"{args.rate:g} Hz, sensors {sensors}"
          + (f", sensor faults '{args.sensor_faults}'" if args.sensor_faults else "")
          + f", {args.samples} samples, medians of {args.turns} turns (phase times: "
          "process CPU, ms; wall_*: perf_counter)")
    print(f"{'model':8} {'tree':5} " + " ".join(f"{k:>17}" for k in keys))
    for name in names:
        for label, _tree in trees:
            rs = results[(label, name)]
            med = {k: statistics.median(r[k] for r in rs) for k in keys}
            print(f"{name.split('/')[0]:8} {label:5} "
                  + " ".join(f"{med[k]:17.3f}" for k in keys))
            for stat in ("median", "p99"):
                per = [statistics.median(r[f"per_phase_{stat}_ms"][i] for r in rs)
                       for i in range(len(rs[0][f"per_phase_{stat}_ms"]))]
                worst = max(range(len(per)), key=per.__getitem__)
                print(f"{'':14} per-phase {stat:6} (ms; longest #{worst}): "
                      + " ".join(f"{x:.2f}" for x in per))
        if args.baseline:
            a, b = results[("main", name)], results[("this", name)]
            ratio = {k: statistics.median(y[k] for y in b) / statistics.median(x[k] for x in a)
                     for k in ("max_ms", "p99_ms", "cpu_per_sample_us")}
            print(f"{name.split('/')[0]:8} this/main: "
                  + ", ".join(f"{k} {v:.2f}" for k, v in ratio.items()))


if __name__ == "__main__":
    main()

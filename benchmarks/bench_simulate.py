"""Benchmark: a 10 s flight at 1 kHz output, the batch path, against baselines in the same run.

    python benchmarks/bench_simulate.py [--repeats N] [--baseline REV]

CPU time (time.process_time), medians of N repeats, on a machine others may share: each
figure comes with a ratio against a baseline timed in the same run, interleaved with it
(one call of each per round, so both see the same load), and the load average.
- rigid `rigid-normal`: `integrate` against scipy solve_ivp(DOP853, rtol 1e-9) on the
  same right-hand side (model.derivative), its largest state difference (the method's
  own error), the real-time factor (issue 17: >= 400x).
- elastic `normal` and `case5` (12 states: 2 modes per plane; issue 17: >= 800x real
  time), and `rigid-normal` again, against the batch path of git revision REV (default
  d94082e, before the issue 17 speed-up: its sim/integrate.py and sim/elastic.py loaded
  from git under other module names, the rest of sim shared), and the largest
  difference between the two relative to each state's scale.
- the structured route's coefficient tables of `case5` (30 001 times), the numpy
  evaluation against the compiled one (sim.pchip_kernel), in turns, and their bits.
- the real-time Stepper (lookahead 32, no prefetch), us per sample.
- numba's start-up for the structured route's kernel (sim/structured_kernel.py): a
  fresh process importing numba, its first structured run with an empty kernel cache
  (compiling) and with the cache filled (loading), and its second run.
Ends with a markdown table for docs/benchmarks.md. `--profile`: instead, where the
time of one elastic `normal` run goes, old and new (cProfile, own time per function).
`--against DIR`: instead, the structured route (`burnout simulate --integrator
structured`) of `case5`, `normal` and `rigid-normal` in this tree against the same in
the checkout DIR (e.g. `git worktree add /tmp/main main`), in fresh processes taking
turns (this tree, DIR, this tree, ...: `--rounds` of each, `--repeats` runs of every
scenario in each process), with the medians, the ratio and the load average.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np
from scipy.integrate import solve_ivp

from sim.integrate import Stepper, integrate
from sim.model import AttitudeModel, build_model
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle

DURATION_S = 10.0
RATE_HZ = 1000.0
ROOT = Path(__file__).resolve().parents[1]


def cpu_times(fns: dict[str, Callable[[], object]], repeats: int) -> dict[str, list[float]]:
    """CPU seconds of each call, `repeats` rounds of one call of every function in turn
    (after one untimed warm-up call each)."""
    for fn in fns.values():
        fn()
    out: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for k, fn in fns.items():
            t0 = time.process_time()
            fn()
            out[k].append(time.process_time() - t0)
    return out


def load_old(rev: str, where: Path) -> tuple[ModuleType, ModuleType]:
    """sim/integrate.py and sim/elastic.py of revision `rev`, as modules of other names."""
    mods = []
    for path, name in (("sim/elastic.py", "old_sim_elastic"),
                       ("sim/integrate.py", "old_sim_integrate")):
        text = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:{path}"],
                              capture_output=True, text=True, check=True).stdout
        file = where / f"{name}.py"
        file.write_text(text)
        spec = importlib.util.spec_from_file_location(name, file)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod
        spec.loader.exec_module(mod)
        mods.append(mod)
    return mods[0], mods[1]


def model_of(name: str, elastic_module: ModuleType | None = None) -> AttitudeModel:
    sc = load_scenario(name).with_overrides({"duration_s": DURATION_S})
    vehicle = load_vehicle(sc.vehicle)
    coupling = None
    if elastic_module is not None and not sc.rigid:
        coupling = elastic_module.modal_coupling(vehicle, sc)
    return build_model(vehicle, sc, coupling)


def profile(rev: str, old_integrate: ModuleType, old_elastic: ModuleType,
            runs: int = 5) -> None:
    """cProfile's own time per function (ms per run) of `runs` elastic `normal` runs."""
    import cProfile
    import pstats

    def structured(m: AttitudeModel, duration_s: float, rate_hz: float) -> object:
        return integrate(m, duration_s, rate_hz, method="structured")

    for label, fn, m in (
            ("structured", structured, model_of("normal")),
            ("exact (default)", integrate, model_of("normal")),
            (rev, old_integrate.integrate, model_of("normal", old_elastic))):
        fn(m, DURATION_S, RATE_HZ)
        pr = cProfile.Profile()
        pr.enable()
        for _ in range(runs):
            fn(m, DURATION_S, RATE_HZ)
        pr.disable()
        stats = pstats.Stats(pr).stats  # type: ignore[attr-defined]
        total = sum(v[2] for v in stats.values()) / runs
        print(f"\n{label}: {total * 1e3:.1f} ms per run under cProfile ({load()})")
        top = sorted(stats.items(), key=lambda kv: -kv[1][2])[:14]
        for (file, line, func), v in top:
            where = f"{Path(file).name}:{func}" if line else func
            print(f"  {v[2] / runs * 1e3:6.2f} ms {100 * v[2] / runs / total:4.0f} %  {where}")


_STARTUP = """
import json, sys, time
sys.path.insert(0, {bench!r})
t0 = time.process_time()
import numba  # noqa: F401
t1 = time.process_time()
from bench_simulate import model_of
from sim.integrate import integrate
m = model_of("normal")
t2 = time.process_time()
integrate(m, 10.0, 1000.0, method="structured")
t3 = time.process_time()
integrate(m, 10.0, 1000.0, method="structured")
t4 = time.process_time()
print(json.dumps({{"import": t1 - t0, "first": t3 - t2, "second": t4 - t3}}))
"""


def startup() -> list[tuple[str, str]]:
    """What numba costs a fresh process (the structured route's kernel): importing it,
    and the first structured run with an empty kernel cache (compiling) and with a
    filled one (loading), beside the second run; CPU seconds inside the child."""
    rows = []
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for label in ("empty cache (compiles)", "filled cache (loads)"):
            code = _STARTUP.format(bench=str(ROOT / "benchmarks"))
            out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                                 text=True, check=True).stdout
            f = json.loads(out.strip().splitlines()[-1])
            print(f"numba start-up, {label}: import numba {f['import'] * 1e3:.0f} ms, first "
                  f"structured `normal` run {f['first'] * 1e3:.0f} ms, second "
                  f"{f['second'] * 1e3:.1f} ms (CPU time in a fresh process); {load()}")
            rows.append((f"fresh process, kernel {label}",
                         f"import numba {f['import'] * 1e3:.0f} ms; first structured run "
                         f"{f['first'] * 1e3:.0f} ms, second {f['second'] * 1e3:.1f} ms"))
    return rows


_TURN = """
import json, statistics, sys, time
sys.path.insert(0, {bench!r})
import sim
assert sim.__file__.startswith({root!r}), sim.__file__  # the tree asked for
from bench_simulate import model_of
from sim.integrate import integrate
names = {names!r}
models = {{n: model_of(n) for n in names}}
for n in names:
    for _ in range(2):  # the kernel loaded, the caches warm
        integrate(models[n], 10.0, 1000.0, method="structured")
times = {{n: [] for n in names}}
for _ in range({repeats}):
    for n in names:
        t0 = time.process_time()
        integrate(models[n], 10.0, 1000.0, method="structured")
        times[n].append(time.process_time() - t0)
print(json.dumps({{n: statistics.median(v) for n, v in times.items()}}))
"""

TURN_SCENARIOS = ("case5", "normal", "rigid-normal")


def in_turns(other: Path, rounds: int, repeats: int) -> None:
    """The structured route of this tree and of the checkout `other` in fresh processes
    taking turns (each sees the host's load of its minute); CPU seconds, medians."""
    trees = {"this tree": ROOT, str(other): other.resolve()}
    got: dict[str, dict[str, list[float]]] = {k: {n: [] for n in TURN_SCENARIOS}
                                              for k in trees}
    print(f"structured route, 10 s at 1 kHz, {rounds} turns of each tree, {repeats} runs "
          f"of each scenario a turn; start: {load()}")
    for r in range(rounds):
        for label, root in trees.items():
            code = _TURN.format(bench=str(root / "benchmarks"), root=str(root),
                                names=TURN_SCENARIOS, repeats=repeats)
            env = dict(os.environ, PYTHONPATH=str(root))
            # In the tree's own directory: `python -c` puts the working directory first.
            out = subprocess.run([sys.executable, "-c", code], env=env, cwd=root,
                                 capture_output=True, text=True, check=True).stdout
            medians = json.loads(out.strip().splitlines()[-1])
            for n, v in medians.items():
                got[label][n].append(v)
            print(f"  turn {r + 1} {label}: " + ", ".join(
                f"{n} {v * 1e3:.2f} ms" for n, v in medians.items()) + f"; {load()}")
    this, that = got["this tree"], got[str(other)]
    print(f"\n| scenario ({load()}) | this tree | {other} | ratio |\n|---|---|---|---|")
    for n in TURN_SCENARIOS:
        a, b = statistics.median(this[n]), statistics.median(that[n])
        ratios = [y / x for x, y in zip(this[n], that[n], strict=True)]
        print(f"| `{n}` | {a * 1e3:.2f} ms, {DURATION_S / a:.0f}x real time | "
              f"{b * 1e3:.2f} ms, {DURATION_S / b:.0f}x | {statistics.median(ratios):.2f}x "
              f"faster (turns {min(ratios):.2f}-{max(ratios):.2f}) |")


def coefficient_tables(repeats: int) -> tuple[str, str]:
    """CPU time of case5's coefficient tables on the structured route's times (one span),
    the numpy evaluation (the exact route's) against the compiled one the structured
    route asks for (Profile tables by sim.pchip_kernel), interleaved; and whether the
    two are the same numbers bit for bit."""
    from dataclasses import fields

    from sim.structured import _C1, _C2

    m = model_of("case5")
    h_s = 1.0 / RATE_HZ
    t0 = np.arange(round(DURATION_S * RATE_HZ)) * h_s
    t = np.concatenate([t0 + _C1 * h_s, t0 + _C2 * h_s, np.linspace(0.0, DURATION_S,
                                                                     t0.size + 1)])
    a, b = m.coefficients(t), m.coefficients(t, compiled=True)
    same = all(getattr(a, f.name).tobytes() == getattr(b, f.name).tobytes()
               for f in fields(a))
    got = cpu_times({"numpy": lambda: m.coefficients(t),
                     "compiled": lambda: m.coefficients(t, compiled=True)}, 5 * repeats)
    ratios = [x / y for x, y in zip(got["numpy"], got["compiled"], strict=True)]
    num, comp = statistics.median(got["numpy"]), statistics.median(got["compiled"])
    print(f"case5 coefficient tables ({t.size} times): numpy {num * 1e3:.2f} ms, compiled "
          f"{comp * 1e3:.2f} ms, {statistics.median(ratios):.2f}x (rounds "
          f"{min(ratios):.2f}-{max(ratios):.2f}); bit for bit the same: {same}; {load()}")
    return (f"`case5` coefficient tables ({t.size} times)",
            f"numpy {num * 1e3:.2f} ms, compiled (structured route) {comp * 1e3:.2f} ms: "
            f"**{statistics.median(ratios):.2f}x**; the same bits: {same}")


def load() -> str:
    a, b, c = os.getloadavg()
    return f"load average {a:.2f} {b:.2f} {c:.2f}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--baseline", default="d94082e", help="git revision of the old batch path")
    ap.add_argument("--profile", action="store_true", help="where the time goes, old and new")
    ap.add_argument("--against", type=Path, metavar="DIR",
                    help="the structured route against the checkout DIR's, in turns")
    ap.add_argument("--rounds", type=int, default=5, help="turns of each tree (--against)")
    args = ap.parse_args()
    if args.against is not None:
        in_turns(args.against, args.rounds, args.repeats)
        return
    if args.profile:
        with tempfile.TemporaryDirectory() as tmp:
            old_elastic, old_integrate = load_old(args.baseline, Path(tmp))
            profile(args.baseline, old_integrate, old_elastic)
        return
    print(f"machine: {platform.machine()} {platform.processor() or ''} {os.cpu_count()} cores, "
          f"python {platform.python_version()}, numpy {np.__version__}; CPU time, medians of "
          f"{args.repeats} interleaved rounds")
    print(f"start: {load()}")
    rows: list[tuple[str, str]] = []

    # Rigid against DOP853 (the method's own error and the classic ratio).
    rigid = model_of("rigid-normal")
    run = integrate(rigid, DURATION_S, RATE_HZ)

    def dop853(atol: float):
        return solve_ivp(rigid.derivative, (0.0, DURATION_S), rigid.initial_state(),
                         method="DOP853", rtol=1e-9, atol=atol, t_eval=run.t_s)

    base_repeats = max(3, args.repeats // 2)
    t = cpu_times({"ours": lambda: integrate(rigid, DURATION_S, RATE_HZ),
                   "dop853": lambda: dop853(1e-12)}, base_repeats)
    sol = dop853(1e-12)
    ours, base = statistics.median(t["ours"]), statistics.median(t["dop853"])
    diff = np.abs(sol.y.T - run.states)
    scale = np.max(np.abs(sol.y.T), axis=0)
    print(f"rigid-normal: ours {ours * 1e3:.1f} ms, DOP853 rtol 1e-9 atol 1e-12 "
          f"{base * 1e3:.0f} ms ({sol.nfev} evaluations): ratio {base / ours:.1f}x; largest "
          f"difference {diff.max():.2e} (angles {diff[:, :2].max():.2e} rad), "
          f"{np.max(diff.max(axis=0) / scale):.1e} of the state scale; {load()}")
    rows.append(("rigid vs DOP853 (rtol 1e-9, atol 1e-12)",
                 f"{ours * 1e3:.1f} ms vs {base * 1e3:.0f} ms: **{base / ours:.1f}x**; method "
                 f"error {np.max(diff.max(axis=0) / scale):.1e} of the state scale"))

    # The batch path against the old one, interleaved.
    with tempfile.TemporaryDirectory() as tmp:
        old_elastic, old_integrate = load_old(args.baseline, Path(tmp))
        for name in ("normal", "case5", "rigid-normal"):
            new_m, old_m = model_of(name), model_of(name, old_elastic)
            def run_new(m: AttitudeModel = new_m) -> object:
                return integrate(m, DURATION_S, RATE_HZ, method="structured")

            def run_exact(m: AttitudeModel = new_m) -> object:
                return integrate(m, DURATION_S, RATE_HZ)  # the default: the Stepper's bits

            def run_old(m: AttitudeModel = old_m) -> object:
                return old_integrate.integrate(m, DURATION_S, RATE_HZ)

            t = cpu_times({"new": run_new, "exact": run_exact, "old": run_old}, args.repeats)
            new, old = statistics.median(t["new"]), statistics.median(t["old"])
            exact = statistics.median(t["exact"])
            ratios = [o / n for o, n in zip(t["old"], t["new"], strict=True)]
            a = integrate(new_m, DURATION_S, RATE_HZ, method="structured").states
            b = old_integrate.integrate(old_m, DURATION_S, RATE_HZ).states
            rel = float(np.max(np.abs(a - b).max(axis=0) / np.abs(b).max(axis=0)))
            print(f"{name} ({new_m.layout.dim} states): structured {new * 1e3:.1f} ms "
                  f"[{min(t['new']) * 1e3:.1f}-{max(t['new']) * 1e3:.1f}] = "
                  f"{DURATION_S / new:.0f}x real time; exact (default) {exact * 1e3:.1f} ms = "
                  f"{DURATION_S / exact:.0f}x; {args.baseline} {old * 1e3:.1f} ms = "
                  f"{DURATION_S / old:.0f}x; speed-up {statistics.median(ratios):.1f}x "
                  f"(rounds {min(ratios):.1f}-{max(ratios):.1f}); states differ by "
                  f"{rel:.1e} of their scale; {load()}")
            rows.append((f"`{name}` ({new_m.layout.dim} states) batch",
                         f"structured {new * 1e3:.1f} ms: **{DURATION_S / new:.0f}x real time**; "
                         f"exact (default) {exact * 1e3:.1f} ms, {DURATION_S / exact:.0f}x "
                         f"({args.baseline}: {old * 1e3:.1f} ms, {DURATION_S / old:.0f}x; "
                         f"structured speed-up {statistics.median(ratios):.1f}x; "
                         f"difference {rel:.0e})"))

    # The structured route's coefficient tables (case5, 10 s at 1 kHz: the two Magnus
    # nodes of every step and the samples, 30 001 times), numpy and compiled in turns.
    rows.append(coefficient_tables(args.repeats))

    # The real-time Stepper: per sample (the path the wire is fed from).
    n_steps = 5000
    for name in ("normal", "rigid-normal"):
        m = model_of(name)

        def step_all(m: AttitudeModel = m) -> None:
            st = Stepper(m, 1.0 / RATE_HZ)
            for _ in range(n_steps):
                st.advance()

        per = statistics.median(cpu_times({"s": step_all}, 3)["s"]) / n_steps
        print(f"Stepper {name}: {per * 1e6:.1f} us per sample (median of 3 x {n_steps}), "
              f"{per * RATE_HZ * 100:.1f} % of one core at {RATE_HZ:g} Hz; {load()}")
        rows.append((f"Stepper (real time) `{name}`, per sample",
                     f"{per * 1e6:.1f} us ({per * RATE_HZ * 100:.1f} % of a core at 1 kHz)"))

    rows.extend(startup())

    print(f"\n| figure ({load()}) | measured |\n|---|---|")
    for k, v in rows:
        print(f"| {k} | {v} |")


if __name__ == "__main__":
    main()

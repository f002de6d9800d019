"""`burnout simulate` as a user types it: wall and CPU time of the whole command (issue 13).

    OPENBLAS_NUM_THREADS=1 python benchmarks/bench_simulate_cli.py --repeat 7 [--out]

Each timing is a fresh process (the same interpreter, the installed package) from spawn
to exit, interleaved round by round so that a loaded machine slows all of them alike:

- baselines: `python -c pass`, `python -c "import numpy, scipy"` and the two-body
  path's dependency floor `python -c "import numpy, scipy.linalg, numba"`;
- two-body: `burnout simulate case5 --duration 60 --set two_body=true` (the 60 s
  exo-cone run: 60 001 samples at 1 kHz, the exo-cone and two-body summaries);
- rigid: `burnout simulate case5 --duration 60 --rigid`;
- with `--out`, the same two writing `--out FILE.csv` (60 001 rows of full-precision
  reprs) and `--out FILE.npz`;
- with `--baseline REV`, the two simulate commands of git revision REV (its tree from
  `git archive`, first on PYTHONPATH: the same interpreter and dependencies), in the
  same rounds, and each command's CPU ratio REV / now.

Reported per command: the median wall time and the median CPU time (user + system of
the child, `resource.getrusage(RUSAGE_CHILDREN)`), and the CPU median as a ratio to the
`import numpy, scipy` baseline's; the load average before and after. On a loaded host
the CPU times are the figures to read (the wall times are mostly waiting for a core).
Target (issue 13): the two commands under 1 s of wall time on a quiet host.

The children run without PYTHONDONTWRITEBYTECODE, as an installed package runs (its
modules' bytecode cached); one untimed warm-up round writes that cache and loads (or
compiles) numba's. `--fresh-cache` also times the two-body command once with an empty
numba cache (NUMBA_CACHE_DIR in a temporary folder): what the first run after installing
costs, when sim.twobody_kernel is compiled.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from datetime import UTC, datetime
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SIM = [sys.executable, "-m", "burnout", "simulate", "case5", "--duration", "60"]
TWO_BODY = [*SIM, "--set", "two_body=true"]
RIGID = [*SIM, "--rigid"]


def _child_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _run(cmd: list[str], env: dict[str, str], cwd: str) -> tuple[float, float]:
    """(wall s, CPU s) of one run of `cmd` to its exit."""
    c0, t0 = _child_cpu_s(), time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env=env, cwd=cwd)
    return time.perf_counter() - t0, _child_cpu_s() - c0


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="timed rounds (default 7)")
    ap.add_argument("--out", action="store_true", help="also time --out .csv and .npz")
    ap.add_argument("--fresh-cache", action="store_true",
                    help="also time one two-body run with an empty numba cache")
    ap.add_argument("--baseline", metavar="REV", help="also time the commands of git REV")
    args = ap.parse_args()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    work = tempfile.mkdtemp(prefix="bench-simulate-")
    cases: dict[str, list[str]] = {
        "python -c pass": [sys.executable, "-c", "pass"],
        "python -c 'import numpy, scipy'": [sys.executable, "-c", "import numpy, scipy"],
        "python -c 'import numpy, scipy.linalg, numba'":
            [sys.executable, "-c", "import numpy, scipy.linalg, numba"],
        "simulate case5 --duration 60 --set two_body=true": TWO_BODY,
        "simulate case5 --duration 60 --rigid": RIGID,
    }
    if args.out:
        for ext in ("csv", "npz"):
            cases[f"two-body ... --out run.{ext}"] = [*TWO_BODY, "--out", f"tb.{ext}"]
            cases[f"rigid ... --out run.{ext}"] = [*RIGID, "--out", f"rigid.{ext}"]
    envs = {name: env for name in cases}
    old_src = None
    if args.baseline:
        old_src = tempfile.mkdtemp(prefix="bench-simulate-src-")
        tar = subprocess.run(["git", "-C", str(ROOT), "archive", args.baseline],
                             check=True, capture_output=True).stdout
        subprocess.run(["tar", "-x", "-C", old_src], input=tar, check=True)
        for label, cmd in (("--set two_body=true", TWO_BODY), ("--rigid", RIGID)):
            name = f"{args.baseline}: simulate case5 --duration 60 {label}"
            cases[name] = cmd
            envs[name] = dict(env, PYTHONPATH=old_src)
    load_before = _load()
    # Untimed: writes the bytecode caches and numba's (a baseline tree compiles its kernel).
    warm = {name: _run(cmd, envs[name], work) for name, cmd in cases.items()}
    wall: dict[str, list[float]] = {n: [] for n in cases}
    cpu: dict[str, list[float]] = {n: [] for n in cases}
    for _ in range(args.repeat):
        for name, cmd in cases.items():
            w, c = _run(cmd, envs[name], work)
            wall[name].append(w)
            cpu[name].append(c)
    fresh = None
    if args.fresh_cache:
        with tempfile.TemporaryDirectory() as cache:
            fresh = _run(TWO_BODY, dict(env, NUMBA_CACHE_DIR=cache), work)
    load_after = _load()
    base = statistics.median(cpu["python -c 'import numpy, scipy'"])
    when = datetime.now(UTC).isoformat(timespec="minutes")
    print(f"{when}  {platform.processor() or platform.machine()}, Python "
          f"{platform.python_version()}; load average {load_before} -> {load_after}; "
          f"{args.repeat} rounds, medians [range]")
    print()
    print("| command | wall s | CPU s | CPU / `import numpy, scipy` | warm-up wall s |")
    print("|---|---|---|---|---|")
    for name in cases:
        ws, cs = wall[name], cpu[name]
        print(f"| `{name}` | {statistics.median(ws):.3f} [{min(ws):.2f}-{max(ws):.2f}] | "
              f"{statistics.median(cs):.3f} [{min(cs):.2f}-{max(cs):.2f}] | "
              f"{statistics.median(cs) / base:.2f} | {warm[name][0]:.2f} |")
    if args.baseline:
        print()
        for label in ("--set two_body=true", "--rigid"):
            now = f"simulate case5 --duration 60 {label}"
            old = f"{args.baseline}: {now}"
            ratio = statistics.median(o / n for o, n in zip(cpu[old], cpu[now], strict=True))
            print(f"{label}: CPU {args.baseline} / now, median of the rounds' ratios: "
                  f"{ratio:.2f}")
    if old_src is not None:
        shutil.rmtree(old_src, ignore_errors=True)
    if fresh is not None:
        print()
        print(f"two-body with an empty numba cache (compiles sim.twobody_kernel): "
              f"wall {fresh[0]:.2f} s, CPU {fresh[1]:.2f} s")
    shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

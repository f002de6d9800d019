"""Start-up benchmark: how soon `burnout` answers, against `python -c "import numpy"`.

    python benchmarks/bench_startup.py --repeat 7

Three timings per round, each a fresh process (the same interpreter, the installed
package), interleaved so that a loaded machine slows all three alike:

- baseline: `python -c "import numpy"` to exit;
- scenarios: `python -m burnout scenarios` to exit;
- first heartbeat: `python -m burnout run --no-mcap --mavlink udpout:127.0.0.1:PORT`
  from the spawn to the first HEARTBEAT arriving at a UDP socket bound to PORT (then the
  process is stopped with SIGINT, which it handles from its first line).

Reported: the median of each, and each median as a ratio to the baseline's median (the
ratio carries over between machines better than seconds do). Targets (issue 12):
scenarios within 0.3 s, first heartbeat within 0.5 s, on a quiet machine.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import time
from datetime import UTC, datetime

from timing import first_message_s  # benchmarks/timing.py (scripts run from their folder)

HEARTBEAT_ID = 0


def _time_exit(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def _time_first_heartbeat(timeout_s: float = 30.0) -> float:
    return first_message_s(["--no-mcap", "--duration", "2"], HEARTBEAT_ID, timeout_s)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7, help="rounds (default 7)")
    ap.add_argument("--json", action="store_true", help="machine-readable output")
    args = ap.parse_args()
    base, scen, beat = [], [], []
    for _ in range(args.repeat):
        base.append(_time_exit([sys.executable, "-c", "import numpy"]))
        scen.append(_time_exit([sys.executable, "-m", "burnout", "scenarios"]))
        beat.append(_time_first_heartbeat())
    b = statistics.median(base)
    out = {
        "date_utc": datetime.now(UTC).isoformat(timespec="minutes"),
        "machine": f"{platform.processor() or platform.machine()}, {platform.system()}, "
                   f"Python {platform.python_version()}",
        "rounds": args.repeat,
        "baseline_import_numpy_s": b,
        "scenarios_s": statistics.median(scen),
        "first_heartbeat_s": statistics.median(beat),
        "scenarios_ratio": statistics.median(scen) / b,
        "first_heartbeat_ratio": statistics.median(beat) / b,
        "ranges_s": {"baseline": [min(base), max(base)], "scenarios": [min(scen), max(scen)],
                     "first_heartbeat": [min(beat), max(beat)]},
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(f"{out['date_utc']}  {out['machine']}  ({args.repeat} rounds, medians)")
        print(f"  python -c 'import numpy'   {b:.3f} s")
        print(f"  burnout scenarios          {out['scenarios_s']:.3f} s  "
              f"({out['scenarios_ratio']:.2f} x baseline; target 0.3 s)")
        print(f"  first HEARTBEAT of run     {out['first_heartbeat_s']:.3f} s  "
              f"({out['first_heartbeat_ratio']:.2f} x baseline; target 0.5 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Regenerate the sweep regression oracle in this directory (see README.md).

    python tests/data/sweep_golden/make_golden.py [OUTDIR]

Runs `burnout sweep` (the CLI only, so the same script runs on the code before and after
a refactoring) for each case of CASES and writes NAME.csv (the results file) and
NAME.txt (stdout) to OUTDIR (default: this directory).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

NORMAL_VARY = ["restoring_scale=normal(1, 0.05)", "damping_scale=normal(1, 0.1)",
               "roll_rate_scale=normal(1, 0.05)", "pitch_rate_rad_s=normal(0.882, 0.1)",
               "yaw_rad=normal(0.035, 0.005)"]

# name -> arguments after `burnout sweep`. Each exercises one route of the sweep:
CASES: dict[str, list[str]] = {
    # the affine fast path on the elastic vehicle, coarse rigid steps after 0.94 s
    "normal_affine": ["normal", "--n", "6", "--duration", "3", "--seed", "5",
                      *(a for v in NORMAL_VARY for a in ("--vary", v))],
    # one model per run (roll angle turns the bent-payload moment), correlated draws
    "lockin_per_run": ["lock-in", "--n", "4", "--duration", "3", "--seed", "2",
                       "--vary", "roll_rate_scale=normal(1,0.05)",
                       "--vary", "damping_scale=normal(1,0.1)",
                       "--correlate", "roll_rate_scale,damping_scale=0.5"],
    # rigid and elastic layouts mixed, new modes per run, two chunks
    "case5_layouts": ["case5", "--n", "4", "--duration", "2.6", "--seed", "3", "--chunk", "2",
                      "--vary", "rigid=[true,false]",
                      "--vary", "joint_stiffness_scale=lognormal(0,0.5)",
                      "--vary", "restoring_scale=uniform(0.9,1.1)"],
    # affine path with the static modal start and a field outside A, b (yaw_rad)
    "case5_static": ["case5", "--n", "5", "--duration", "2", "--seed", "4",
                     "--vary", "restoring_scale=normal(1,0.1)",
                     "--vary", "yaw_rad=normal(0.035,0.01)",
                     "--vary", "thrust_misalignment_rad=normal(0,0.002)"],
    # the default duration (past vacuum, issue 13): the exo cone columns and the summary's
    # fraction of the exo cone; the affine path with coarse steps to 30 s
    "case5_vacuum": ["case5", "--n", "3", "--seed", "6",
                     "--vary", "restoring_scale=normal(1,0.1)",
                     "--vary", "roll_rate_scale=normal(1,0.05)"],
}


def main() -> None:
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent
    out.mkdir(parents=True, exist_ok=True)
    for name, args in CASES.items():
        csv = out / f"{name}.csv"
        csv.unlink(missing_ok=True)
        res = subprocess.run([sys.executable, "-m", "burnout", "sweep", *args, "--in-process",
                              "--quiet", "--out", str(csv)],
                             capture_output=True, text=True, check=True)
        # The last line names the --out path, which differs between runs: drop it.
        lines = [ln for ln in res.stdout.splitlines() if not ln.startswith("wrote ")]
        (out / f"{name}.txt").write_text("\n".join(lines) + "\n")
        print(f"{name}: {csv}")


if __name__ == "__main__":
    main()

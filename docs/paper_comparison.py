"""Regenerate docs/paper-comparison.md and its figures: each claim of the paper against the model.

    python docs/paper_comparison.py            # write the markdown and docs/figures/*.png
    python docs/paper_comparison.py --check    # exit 1 if the markdown is out of date

Runs last 10 s: the paper's window is burnout to exit from the atmosphere (Table 1
covers 0-6 s); past 6 s the restoring and damping curves continue their exponential
decay (see the vehicle file), which is where "as the vehicle leaves the atmosphere"
is read. Nothing here tunes a parameter: the numbers are what the model gives.
"""


from __future__ import annotations

import argparse
import sys
from pathlib import Path

# The rows live beside this script (docs/comparison/), one module per topic; the test
# loads this file by path, so its folder is put on the path here.
sys.path.insert(0, str(Path(__file__).resolve().parent))

from comparison.cases import case_rows
from comparison.common import Row, paper_cases, run
from comparison.elastic import elastic_rows
from comparison.instrumentation import case5_spectra, instrumentation_row
from comparison.render import render
from comparison.trajectory import trajectory_rows
from comparison.two_body import two_body_rows

from sim.model import Observation
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle

DOCS = Path(__file__).resolve().parent
OUT = DOCS / "paper-comparison.md"
FIGURES = DOCS / "figures"


def measure() -> tuple[list[Row], dict[str, Observation]]:
    """Every row, in the order of the table, and the 10 s runs behind the figures."""
    runs = {n: run(n) for n in paper_cases()}
    vehicle = load_vehicle("nitehawk9")
    rows = case_rows(runs, vehicle)
    rows += elastic_rows(runs, vehicle)
    rows.append(instrumentation_row())
    rows.extend(two_body_rows(vehicle))
    rows.extend(trajectory_rows())
    return rows, runs


def write_figures(runs: dict[str, Observation]) -> None:
    from replay.figures import spectrum_figure, yaw_trace_figure
    from telemetry.trace import Trace

    FIGURES.mkdir(exist_ok=True)
    spectrum_figure(
        case5_spectra(),
        FIGURES / "case5-spectra.png",
        "Case 5: the vibration is in the gyro's band, not the accelerometer's",
        marks_hz=(4.3, 50.0),
    )
    for name, o in runs.items():
        sc = load_scenario(name)
        yaw_trace_figure(
            {name: Trace.from_columns(o.columns())},
            FIGURES / f"{name}.png",
            f"{name} ({sc.figure}): {sc.description}"[:90],
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the markdown is stale")
    args = ap.parse_args(argv)
    rows, runs = measure()
    text = render(rows)
    if args.check:
        current = OUT.read_text(encoding="utf-8") if OUT.exists() else ""
        if current != text:
            print(f"{OUT} is out of date: run python docs/paper_comparison.py", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text, encoding="utf-8")
    write_figures(runs)
    print(f"wrote {OUT} and {len(runs)} figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""`burnout scenarios`: the scenario catalogue (one per case of the paper)."""

from __future__ import annotations

import argparse
import json


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "scenarios",
        help="list the packaged scenarios",
        description="List the packaged scenarios: name, paper figure, description.",
    )
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from sim.scenario import load_scenario, packaged_scenario_names

    rows = [load_scenario(n) for n in packaged_scenario_names()]
    if args.json:
        print(
            json.dumps(
                [{"name": s.name, "figure": s.figure, "description": s.description} for s in rows],
                indent=2,
            )
        )
        return 0
    w = max(len(s.name) for s in rows)
    wf = max(len(s.figure) for s in rows)
    print(f"{'name':<{w}}  {'paper':<{wf}}  description")
    for s in rows:
        print(f"{s.name:<{w}}  {s.figure:<{wf}}  {s.description}")
    return 0

"""`burnout modes`: free-free bending modes of the vehicle, continuous and with the loose joint."""

from __future__ import annotations

import argparse
import json
from typing import Any

from burnout.commands.common import positive_float
from sim.errors import InputError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "modes", help="bending modes of the vehicle (continuous and loose joint)",
        description="Free-free bending frequencies and mode shapes from the vehicle's "
                    "structural table, for the continuous vehicle and with the payload joint.")
    p.add_argument("--vehicle", default="nitehawk9", metavar="FILE",
                   help="packaged vehicle name or vehicle .toml file (default nitehawk9)")
    p.add_argument("--joint-stiffness", type=positive_float("a joint stiffness in lb-in/rad"),
                   metavar="LB_IN_RAD",
                   help="payload joint spring (default: the vehicle file's, 1e6 for nitehawk9)")
    p.add_argument("--count", type=int, default=4, metavar="N", help="modes to list (default 4)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument("--plot", metavar="FILE.png", help="draw the mode shapes to a PNG")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from sim.units import N_M_PER_LBF_IN
    from sim.vehicle import load_vehicle

    if not 1 <= args.count <= 12:
        raise InputError(f"--count: expected 1 to 12, got {args.count}")
    if args.plot and not args.plot.lower().endswith(".png"):
        raise InputError(f"--plot: expected a file name ending in .png, got {args.plot!r}")
    vehicle = load_vehicle(args.vehicle)
    table = vehicle.structure
    if table is None:
        raise InputError(f"{vehicle.source_file}: no structure table ([structure] table_file)")
    joint = (args.joint_stiffness * N_M_PER_LBF_IN if args.joint_stiffness is not None
             else table.joint_stiffness_n_m_rad)
    cases = {"continuous": vehicle.modes(None, args.count)}
    loose: tuple[float, float] | None = None  # (joint stiffness N m/rad, joint station m)
    if joint is not None and table.joint_station_m is not None:
        loose = (joint, table.joint_station_m)
        cases["loose joint"] = vehicle.modes(joint, args.count)
    if args.json:
        out: dict[str, dict[str, Any]] = {
            label: {"frequencies_hz": [round(float(f), 6) for f in m.frequencies_hz]}
            for label, m in cases.items()}
        if loose is not None:
            out["loose joint"]["joint_stiffness_lb_in_rad"] = loose[0] / N_M_PER_LBF_IN
            out["loose joint"]["joint_station_in"] = loose[1] / 0.0254
        print(json.dumps(out, indent=2))
    else:
        for label, m in cases.items():
            extra = (f" ({loose[0] / N_M_PER_LBF_IN:.3g} lb-in/rad at station "
                     f"{loose[1] / 0.0254:.0f} in)"
                     if label == "loose joint" and loose is not None else "")
            freqs = ", ".join(f"{f:.2f}" for f in m.frequencies_hz)
            print(f"{label}{extra}: {freqs} Hz")
    if args.plot:
        from replay.figures import mode_shapes_figure

        try:
            mode_shapes_figure({k: (m.x_m, m.shapes, m.frequencies_hz) for k, m in cases.items()},
                               args.plot, f"{vehicle.name}: free-free bending modes")
        except OSError as exc:
            raise InputError(f"--plot: cannot write {args.plot}: {exc.strerror}") from None
        print(f"wrote {args.plot}")
    return 0 if np.all(np.isfinite(cases["continuous"].frequencies_hz)) else 1

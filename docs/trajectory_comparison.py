"""Regenerate docs/trajectory-comparison.md and its figure: burnout's trajectory against RocketPy.

    python docs/trajectory_comparison.py            # write the markdown and the figure
    python docs/trajectory_comparison.py --check    # exit 1 if the markdown is out of date

RocketPy (an independent 6-DOF flight simulator, its own ISA standard atmosphere and
integrator) flies the same single-stage vehicle (sim/data/vehicles/
single-stage-check.toml): the same thrust curve (linear between points), propellant
and inert mass (mass flow proportional to thrust in both), drag curve against Mach,
launch rail, elevation and heading, no wind, flat Earth, gravity g0 (R / (R + h))^2.
What differs is what a point mass leaves out: RocketPy's vehicle has an attitude
(nose, fins, inertia: it weathercocks into the flight path), burnout's flies at zero
angle of attack. Verdicts: apogee, time to apogee and maximum Mach within 2 %.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim.launch import LaunchConditions
from sim.launch_vehicle import LaunchVehicle, load_launch_vehicle
from sim.trajectory import Trajectory, fly
from sim.units import G0_M_S2

DOCS = Path(__file__).resolve().parent
OUT = DOCS / "trajectory-comparison.md"
FIGURE = DOCS / "figures" / "trajectory-rocketpy.png"
VEHICLE = "single-stage-check"
TOLERANCE = 0.02
CONDITIONS = LaunchConditions(elevation_deg=84.0, azimuth_deg=90.0, rail_length_m=6.0,
                              earth="flat", gravity="inverse-square")


def rocketpy_flight(lv: LaunchVehicle, cond: LaunchConditions) -> Any:
    """The same vehicle in RocketPy (6 DOF), flown to apogee."""
    from rocketpy import Environment, Flight, Function, GenericMotor, Rocket

    stage = lv.stages[0]
    radius_earth = cond.site.earth_radius_m
    env = Environment(gravity=lambda h: G0_M_S2 * (radius_earth / (radius_earth + h)) ** 2,
                      latitude=cond.site.latitude_deg, longitude=cond.site.longitude_deg,
                      elevation=cond.site.altitude_m)
    env.set_atmospheric_model(type="standard_atmosphere")
    thrust = [[t, f] for t, f in zip(stage.thrust_n.x, stage.thrust_n.y, strict=True)]
    motor = GenericMotor(thrust_source=thrust, burn_time=stage.thrust_n.x[-1],
                         chamber_radius=0.9 * stage.diameter_m / 2, chamber_height=1.0,
                         chamber_position=0.5, propellant_initial_mass=stage.propellant_kg,
                         nozzle_radius=0.3 * stage.diameter_m, dry_mass=0.0,
                         dry_inertia=(0.0, 0.0, 0.0), center_of_dry_mass_position=0.5)
    # Linear between points and held outside, as sim.launch_vehicle reads the curve
    # (RocketPy would otherwise fit a spline through a list of points).
    drag = Function([[m, c] for m, c in zip(stage.drag_coefficient.x, stage.drag_coefficient.y,
                                            strict=True)],
                    interpolation="linear", extrapolation="constant")
    length = 3.0
    rocket = Rocket(radius=stage.diameter_m / 2, mass=stage.inert_kg,
                    inertia=(stage.inert_kg * length**2 / 12, stage.inert_kg * length**2 / 12,
                             stage.inert_kg * stage.diameter_m**2 / 8),
                    power_off_drag=drag, power_on_drag=drag,
                    center_of_mass_without_motor=1.8, coordinate_system_orientation="tail_to_nose")
    rocket.add_motor(motor, position=0.0)
    rocket.add_nose(length=0.6, kind="vonKarman", position=length)
    rocket.add_trapezoidal_fins(4, root_chord=0.3, tip_chord=0.15, span=0.15, position=0.35)
    return Flight(rocket=rocket, environment=env, rail_length=cond.rail_length_m,
                  inclination=cond.elevation_deg, heading=cond.azimuth_deg,
                  terminate_on_apogee=True, rtol=1e-8)


@dataclass(frozen=True)
class Comparison:
    ours_apogee_m: float
    ours_apogee_time_s: float
    ours_max_mach: float
    rp_apogee_m: float
    rp_apogee_time_s: float
    rp_max_mach: float
    ours_s: float
    rocketpy_s: float
    trajectory: Trajectory
    rp_t_s: np.ndarray
    rp_alt_m: np.ndarray

    def rows(self) -> list[tuple[str, float, float, float, bool]]:
        out = []
        for name, a, b in (("apogee (m above the site)", self.ours_apogee_m, self.rp_apogee_m),
                           ("time to apogee (s)", self.ours_apogee_time_s, self.rp_apogee_time_s),
                           ("maximum Mach", self.ours_max_mach, self.rp_max_mach)):
            rel = a / b - 1.0
            out.append((name, a, b, rel, abs(rel) <= TOLERANCE))
        return out


def compare() -> Comparison:
    lv = load_launch_vehicle(VEHICLE)
    t0 = time.perf_counter()
    tr = fly(lv, CONDITIONS)
    ours_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    rp = rocketpy_flight(lv, CONDITIONS)
    rocketpy_s = time.perf_counter() - t0
    t_ap = tr.event_time("apogee")
    assert t_ap is not None
    dense = tr.sample(np.linspace(0.0, t_ap, 4001))
    sol = np.asarray(rp.solution)
    rp_t, rp_z = sol[:, 0], sol[:, 3] - CONDITIONS.site.altitude_m
    rp_mach = np.asarray(rp.mach_number[:, 1])
    return Comparison(
        ours_apogee_m=float(tr.sample([t_ap]).alt_msl_m[0]) - CONDITIONS.site.altitude_m,
        ours_apogee_time_s=t_ap, ours_max_mach=float(np.max(dense.mach)),
        rp_apogee_m=float(rp.apogee - rp.env.elevation), rp_apogee_time_s=float(rp.apogee_time),
        rp_max_mach=float(np.max(rp_mach)), ours_s=ours_s, rocketpy_s=rocketpy_s,
        trajectory=tr, rp_t_s=rp_t, rp_alt_m=rp_z)


def write_figure(c: Comparison) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = np.linspace(0.0, c.ours_apogee_time_s, 800)
    ours = c.trajectory.sample(t).alt_msl_m - CONDITIONS.site.altitude_m
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(t, ours / 1e3, label="burnout (point mass)")
    ax.plot(c.rp_t_s, c.rp_alt_m / 1e3, "--", label="RocketPy (6 DOF)")
    ax.set_xlabel("time from ignition (s)")
    ax.set_ylabel("altitude above the site (km)")
    ax.set_title(f"{VEHICLE}: liftoff to apogee")
    ax.grid(True, alpha=0.3)
    ax.legend()
    FIGURE.parent.mkdir(exist_ok=True)
    fig.tight_layout()
    fig.savefig(FIGURE, dpi=110, metadata={"Software": None})
    plt.close(fig)


def render(c: Comparison) -> str:
    lines = [
        "# Trajectory against RocketPy",
        "",
        "Generated by `docs/trajectory_comparison.py` (do not edit by hand). The check that",
        "runs in CI is `tests/test_trajectory_rocketpy.py`.",
        "",
        "RocketPy (an independent 6-DOF flight simulator with its own ISA standard atmosphere",
        "and integrator) flies the same single-stage vehicle as `sim.trajectory`",
        f"(`sim/data/vehicles/{VEHICLE}.toml`): the same thrust curve (linear between",
        "points), propellant and inert mass (mass flow proportional to thrust in both), drag",
        "curve against Mach (power-on and power-off alike), 6 m rail at 84 deg elevation,",
        "heading 90 deg, no wind, flat Earth, gravity g0 (R / (R + h))^2. What differs is what a",
        "point mass leaves out: RocketPy's vehicle has an attitude (nose, fins, inertia) and",
        "weathercocks into the flight path; ours flies at zero angle of attack.",
        "",
        f"Verdict: each quantity within {TOLERANCE:.0%} of RocketPy's.",
        "",
        "| quantity | burnout | RocketPy | difference | verdict |",
        "|---|---|---|---|---|",
    ]
    for name, a, b, rel, ok in c.rows():
        lines.append(f"| {name} | {a:.4g} | {b:.4g} | {rel:+.2%} | "
                     f"{'agrees' if ok else 'DIFFERS'} |")
    lines += [
        "",
        "![altitude against time, burnout and RocketPy](figures/trajectory-rocketpy.png)",
        "",
        "## Other checks (tests)",
        "",
        "- Vacuum, flat Earth, constant gravity: the flight after rail exit against the",
        "  parabola x0 + v0 t, z0 + w0 t - g t^2 / 2, to 1e-6 relative",
        "  (`tests/test_trajectory.py`).",
        "- The atmosphere against the ICAO Standard Atmosphere (Doc 7488/3) table values",
        "  (`tests/test_atmosphere.py`); above 81 km it is an isothermal extension",
        "  (`sim/atmosphere.py`).",
        "- Geodetic round trips through pymap3d (`tests/test_trajectory.py`).",
        "- Barometer altitude against the trajectory, and a flight-computer double detecting",
        "  liftoff, burnout and apogee (`tests/test_flight_sensors.py`).",
        "",
        "Timings of this run (informative; see docs/benchmarks.md for the benchmark):",
        f"burnout {c.ours_s * 1e3:.0f} ms, RocketPy {c.rocketpy_s * 1e3:.0f} ms.",
    ]
    return "\n".join(lines) + "\n"


def _stable(text: str) -> str:
    return "\n".join(line for line in text.splitlines() if not line.startswith("burnout "))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the markdown is stale")
    args = ap.parse_args(argv)
    c = compare()
    text = render(c)
    if args.check:
        current = OUT.read_text(encoding="utf-8") if OUT.exists() else ""
        if _stable(current) != _stable(text):
            print(f"{OUT} is out of date: run python docs/trajectory_comparison.py")
            return 1
        return 0
    OUT.write_text(text, encoding="utf-8")
    write_figure(c)
    print(f"wrote {OUT} and {FIGURE}")
    for row in c.rows():
        print(row)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The vehicle as the trajectory sees it: stages, thrust, mass flow, drag, spin and the
aerodynamic moment coefficients, read from the ``[flight]`` section of a vehicle file.

A vehicle file (``sim/data/vehicles/nitehawk9.toml``) describes the burnout vehicle
for the attitude model; its ``[flight]`` section adds what a point-mass trajectory
from the pad needs. Imperial units in key names are converted to SI here, once::

    [flight]
    spin_rate_rad_s = { time_s = [...], value = [...], source = "..." }  # from liftoff
    [flight.aero]
    cm_alpha_per_rad = { mach = [...], value = [...], source = "..." }
    cmq_per_rad = { mach = [...], value = [...], source = "..." }
    damping_reference_length_in = { value = ..., source = "..." }
    [[flight.stages]]            # bottom stage first
    name = "booster"
    ignition_s = { value = 0.0, source = "..." }  # flight time, from first ignition
    thrust_lb = { time_s = [...], value = [...], source = "..." }  # from this ignition
    propellant_weight_lb = { value = ..., source = "..." }
    inert_weight_lb = { value = ..., source = "..." }
    diameter_in = { value = ..., source = "..." }
    drag_coefficient = { mach = [...], value = [...], source = "..." }

Tables of Mach and time are interpolated linearly and held past their ends (thrust
drops to zero past its last point), the convention of RocketPy and of motor files
(RASP .eng), so the same data fly the same in both.
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim import units as u
from sim.errors import InputError

Array = NDArray[np.float64]


@dataclass(frozen=True)
class LinearTable:
    """y(x) by linear interpolation of ascending `x`; the end values are held outside,
    or (``zero_outside``) the value is 0 outside [x0, x_end]."""

    x: tuple[float, ...]
    y: tuple[float, ...]
    zero_outside: bool = False

    def __call__(self, x: ArrayLike) -> Array:
        xv = np.asarray(x, dtype=float)
        if self.zero_outside:
            return np.interp(xv, self.x, self.y, left=0.0, right=0.0)
        return np.interp(xv, self.x, self.y)

    def integral(self, x: ArrayLike) -> Array:
        """Integral from x[0] to `x` (trapezoids: exact for the linear interpolant);
        only for tables that are zero outside."""
        xs, ys = np.asarray(self.x), np.asarray(self.y)
        cum = np.concatenate([[0.0], np.cumsum(0.5 * (ys[1:] + ys[:-1]) * np.diff(xs))])
        xv = np.clip(np.asarray(x, dtype=float), xs[0], xs[-1])
        i = np.clip(np.searchsorted(xs, xv, side="right") - 1, 0, xs.size - 2)
        dx = xv - xs[i]
        slope = (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i])
        return np.asarray(cum[i] + ys[i] * dx + 0.5 * slope * dx * dx, dtype=float)

    @functools.cached_property
    def total(self) -> float:
        return float(self.integral(self.x[-1]))


@dataclass(frozen=True)
class Stage:
    """One propulsive stage. Times in s (ignition: flight time from first ignition;
    thrust table: time from this stage's ignition), SI units.

    Mass flow is proportional to thrust (a constant effective exhaust speed, the
    total impulse over the propellant mass), as RocketPy's and most motor models
    assume. A stage below the last separates when its thrust curve ends (drag
    separation: a spent booster decelerates faster than the stage above it).
    `drag_coefficient` is that of the stack while this stage is its bottom stage,
    on this stage's `diameter_m`.
    """

    name: str
    ignition_s: float
    thrust_n: LinearTable
    propellant_kg: float
    inert_kg: float
    diameter_m: float
    drag_coefficient: LinearTable

    @property
    def burn_end_s(self) -> float:
        """Flight time at which the thrust table ends (s)."""
        return self.ignition_s + self.thrust_n.x[-1]

    @property
    def exhaust_speed_m_s(self) -> float:
        return self.thrust_n.total / self.propellant_kg

    @property
    def reference_area_m2(self) -> float:
        return math.pi * self.diameter_m**2 / 4.0

    def propellant_burnt_kg(self, t_s: ArrayLike) -> Array:
        """Propellant burnt by flight time `t_s` (kg): mass flow proportional to the thrust
        table, the whole load by the end of the table. A thrust scale does not change it
        (`LaunchVehicle.thrust_n`)."""
        t = np.asarray(t_s, dtype=float) - self.ignition_s
        burnt = self.thrust_n.integral(t) / self.exhaust_speed_m_s
        return np.minimum(burnt, self.propellant_kg)


@dataclass(frozen=True)
class LaunchVehicle:
    """What the point-mass trajectory and the trajectory-derived f1, f2 need (SI).

    `stages` bottom first. `burnout_s` is the flight time (from first ignition) of the
    paper's "motor burnout", the start of the last stage's thrust tailoff, which is the
    attitude model's t = 0. `cm_alpha_per_rad` (magnitude, reference: the last
    stage's area and diameter) and `cmq_per_rad` (Eq. 7's C_mq, reference: that area
    and `damping_reference_length_m`) are functions of Mach; `spin_rate_rad_s` of
    flight time; `jet_arm_m` is the mass center to nozzle exit distance of the last
    stage for the jet damping mdot l^2.
    """

    name: str
    source_file: str
    stages: tuple[Stage, ...]
    burnout_s: float
    spin_rate_rad_s: LinearTable
    cm_alpha_per_rad: LinearTable
    cmq_per_rad: LinearTable
    damping_reference_length_m: float
    atmosphere_exit_dynamic_pressure_pa: float
    jet_arm_m: float
    sources: dict[str, str]

    @property
    def last(self) -> Stage:
        return self.stages[-1]

    def liftoff_mass_kg(self) -> float:
        return sum(s.inert_kg + s.propellant_kg for s in self.stages)

    def attached(self, t_s: float) -> int:
        """Index of the bottom stage attached at flight time `t_s` (a stage below the
        last drops off when its thrust ends)."""
        i = 0
        while i + 1 < len(self.stages) and t_s >= self.stages[i].burn_end_s:
            i += 1
        return i

    def mass_kg(self, t_s: ArrayLike) -> Array:
        """Mass of what is attached at flight times `t_s` (kg)."""
        t = np.asarray(t_s, dtype=float)
        out = np.zeros_like(t)
        for i, s in enumerate(self.stages):
            on = np.ones_like(t, dtype=bool)
            if i + 1 < len(self.stages):
                # Attached until its thrust ends; the last stage is always on board.
                on = t < s.burn_end_s
            out += np.where(on, s.inert_kg + s.propellant_kg
                            - s.propellant_burnt_kg(t), 0.0)
        return out

    def thrust_n(self, t_s: ArrayLike, thrust_scale: float = 1.0) -> Array:
        """Thrust at flight times `t_s` (N): the sum over firing stages, times
        `thrust_scale`. The scale disperses the total impulse at the same propellant
        load, burn time and mass flow (the specific impulse scales with it), as
        RocketPy's motors do (mass flow = thrust / total impulse x propellant mass), so
        thrust, mass and the propellant load stay consistent for any scale."""
        t = np.asarray(t_s, dtype=float)
        out = np.zeros_like(t)
        for s in self.stages:
            out += s.thrust_n(t - s.ignition_s)
        return out * thrust_scale

    def mass_flow_kg_s(self, t_s: ArrayLike) -> Array:
        """Propellant mass flow at flight times `t_s` (kg/s); a thrust scale does not
        change it (`thrust_n`)."""
        t = np.asarray(t_s, dtype=float)
        out = np.zeros_like(t)
        for s in self.stages:
            out += s.thrust_n(t - s.ignition_s) / s.exhaust_speed_m_s
        return out

    def breakpoints_s(self) -> tuple[float, ...]:
        """Flight times where the force model changes form (ignitions, ends of thrust)."""
        pts = {0.0}
        for s in self.stages:
            pts.add(s.ignition_s)
            pts.add(s.burn_end_s)
        return tuple(sorted(pts))


class _Fields:
    """Field access with one-line errors naming the file and the dotted field."""

    def __init__(self, node: dict[str, Any], file: str, prefix: str,
                 sources: dict[str, str]) -> None:
        self.node, self.file, self.prefix, self.sources = node, file, prefix, sources

    def fail(self, name: str, expected: str) -> InputError:
        return InputError(f"{self.file}: field '{self.prefix}{name}': expected {expected}")

    def entry(self, name: str) -> dict[str, Any]:
        e = self.node.get(name)
        if not isinstance(e, dict):
            raise self.fail(name, "an inline table with 'value' and 'source'")
        src = e.get("source")
        if not isinstance(src, str) or not src.strip():
            raise self.fail(name + ".source", "a non-empty string saying where the value "
                            "comes from")
        self.sources[self.prefix + name] = src
        return e

    def scalar(self, name: str, factor: float = 1.0, *, low: float | None = None,
               strict: bool = True) -> float:
        v = self.entry(name).get("value")
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.fail(name + ".value", "a finite number")
        if low is not None and (v <= low if strict else v < low):
            rel = ">" if strict else ">="
            raise self.fail(name + ".value", f"a number {rel} {low:g}, got {v}")
        return float(v) * factor

    def table(self, name: str, x_key: str, factor: float, *, zero_outside: bool = False,
              nonnegative: bool = True) -> LinearTable:
        e = self.entry(name)
        xs, ys = e.get(x_key), e.get("value")
        for key, arr in ((x_key, xs), ("value", ys)):
            if (not isinstance(arr, list) or len(arr) < 2 or not all(
                    isinstance(v, int | float) and not isinstance(v, bool)
                    and math.isfinite(v) for v in arr)):
                raise self.fail(f"{name}.{key}", "a list of at least two finite numbers")
        assert isinstance(xs, list) and isinstance(ys, list)
        if len(xs) != len(ys):
            raise self.fail(name, f"'{x_key}' and 'value' of equal length, got {len(xs)} "
                            f"and {len(ys)}")
        if any(b <= a for a, b in itertools.pairwise(xs)):
            raise self.fail(f"{name}.{x_key}", f"strictly ascending values (monotonic in "
                            f"{'time' if x_key == 'time_s' else x_key})")
        if xs[0] < 0:
            raise self.fail(f"{name}.{x_key}", f"values >= 0, got {xs[0]}")
        if nonnegative and any(v < 0 for v in ys):
            raise self.fail(f"{name}.value", "values >= 0")
        return LinearTable(tuple(float(v) for v in xs), tuple(float(v) * factor for v in ys),
                           zero_outside)


def parse_launch_vehicle(doc: dict[str, Any], file: str, *, name: str,
                         length_m: float | None = None,
                         cg_from_nose_m: float | None = None) -> LaunchVehicle:
    """The ``[flight]`` section of a parsed vehicle document. `length_m` and
    `cg_from_nose_m` (the burnout vehicle's) give the default jet-damping arm."""
    flight = doc.get("flight")
    if not isinstance(flight, dict):
        raise InputError(f"{file}: field 'flight': expected a [flight] section (stages, "
                         "aerodynamics) for a trajectory")
    sources: dict[str, str] = {}
    top = _Fields(flight, file, "flight.", sources)
    aero_node = flight.get("aero")
    if not isinstance(aero_node, dict):
        raise top.fail("aero", "a [flight.aero] section")
    aero = _Fields(aero_node, file, "flight.aero.", sources)
    raw_stages = flight.get("stages")
    if not isinstance(raw_stages, list) or not raw_stages or not all(
            isinstance(s, dict) for s in raw_stages):
        raise top.fail("stages", "one or more [[flight.stages]] tables")
    stages: list[Stage] = []
    for i, node in enumerate(raw_stages):
        f = _Fields(node, file, f"flight.stages[{i}].", sources)
        sname = node.get("name")
        if not isinstance(sname, str) or not sname:
            raise f.fail("name", "a non-empty string")
        thrust = f.table("thrust_lb", "time_s", u.N_PER_LBF, zero_outside=True)
        if thrust.total <= 0:
            raise f.fail("thrust_lb.value", "a thrust curve with a positive total impulse")
        ignition = f.scalar("ignition_s", low=0.0, strict=False)
        if i == 0 and ignition != 0.0:
            raise f.fail("ignition_s.value", "0 for the bottom stage (flight time counts "
                         "from its ignition)")
        if stages and ignition < stages[-1].burn_end_s:
            raise f.fail("ignition_s.value", f"a time at or after the stage below stops "
                         f"thrusting ({stages[-1].burn_end_s:g} s)")
        stages.append(Stage(
            name=sname, ignition_s=ignition, thrust_n=thrust,
            propellant_kg=f.scalar("propellant_weight_lb", u.KG_PER_LB, low=0.0),
            inert_kg=f.scalar("inert_weight_lb", u.KG_PER_LB, low=0.0),
            diameter_m=f.scalar("diameter_in", u.M_PER_IN, low=0.0),
            drag_coefficient=f.table("drag_coefficient", "mach", 1.0),
        ))
    last = stages[-1]
    burnout_after = top.scalar("burnout_after_ignition_s", low=0.0)
    if burnout_after >= last.thrust_n.x[-1]:
        raise top.fail("burnout_after_ignition_s.value",
                       f"a time inside the last stage's thrust curve (< {last.thrust_n.x[-1]:g} s)")
    if top.node.get("jet_arm_in") is not None:
        arm = top.scalar("jet_arm_in", u.M_PER_IN, low=0.0)
    elif length_m is not None and cg_from_nose_m is not None:
        arm = length_m - cg_from_nose_m
    else:
        raise top.fail("jet_arm_in", "the mass center to nozzle exit distance")
    return LaunchVehicle(
        name=name, source_file=file, stages=tuple(stages),
        burnout_s=last.ignition_s + burnout_after,
        spin_rate_rad_s=top.table("spin_rate_rad_s", "time_s", 1.0, nonnegative=False),
        cm_alpha_per_rad=aero.table("cm_alpha_per_rad", "mach", 1.0),
        cmq_per_rad=aero.table("cmq_per_rad", "mach", 1.0),
        damping_reference_length_m=aero.scalar("damping_reference_length_in", u.M_PER_IN,
                                               low=0.0),
        atmosphere_exit_dynamic_pressure_pa=top.scalar("atmosphere_exit_dynamic_pressure_pa",
                                                       low=0.0),
        jet_arm_m=arm, sources=sources)


def load_launch_vehicle(name_or_path: str | Path) -> LaunchVehicle:
    """The ``[flight]`` section of a packaged vehicle (by name) or a vehicle file (by path).

    The file may hold only ``format``, ``name`` and ``[flight]`` (a trajectory-only
    vehicle, e.g. the single-stage check vehicle); a full vehicle file's geometry then
    gives the jet-damping arm when ``jet_arm_in`` is absent.
    """
    import tomllib

    from sim.datafiles import packaged_names, read_data_file

    text, label = read_data_file(name_or_path, folder="vehicles", kind="vehicle",
                                 known=lambda: packaged_names("vehicles"))
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{label}: not valid TOML: {exc}") from None
    vname = doc.get("name")
    if not isinstance(vname, str) or not vname:
        raise InputError(f"{label}: field 'name': expected a non-empty string")
    geom = doc.get("geometry", {})
    length = cg = None
    if isinstance(geom, dict):
        try:
            length = float(geom["length_in"]["value"]) * u.M_PER_IN
            cg = float(geom["cg_station_in"]["value"]) * u.M_PER_IN
        except (KeyError, TypeError, ValueError):
            length = cg = None
    return parse_launch_vehicle(doc, label, name=vname, length_m=length, cg_from_nose_m=cg)

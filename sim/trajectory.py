"""A point-mass trajectory from the pad: the first step of the paper's integrated method.

The vehicle is a point of varying mass in the launch site's east-north-up frame
(`sim.geodesy`), under thrust, drag and gravity:

    m a = T u + D + m g(r),   D = -1/2 rho |v_rel| v_rel C_D(Mach) S,  v_rel = v - wind(h)

with the thrust along the body axis u. On the launch rail u is the rail direction
(elevation, azimuth) and the rail cancels the forces across it; off the rail the axis
follows the air-relative velocity (zero angle of attack: the point-mass assumption,
a gravity turn). The Earth is a non-rotating sphere (radius: `LaunchSite`) with
inverse-square gravity, or, for closed-form checks, flat with constant gravity. The
atmosphere is `sim.atmosphere` (ICAO, with its stated extension above 81 km).

Integration: scipy's `solve_ivp` (DOP853, rtol 1e-9) segment by segment between the
times where the force model changes form (ignitions, ends of thrust, rail exit), with
events for apogee, exit from the atmosphere and impact; samples come from the
solver's dense output, so any output rate costs the same integration.

Flight phases (`FlightPhase`, numeric codes fixed for the wire) follow the events.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, fields
from enum import IntEnum
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.integrate import solve_ivp

from sim.atmosphere import MIN_ALTITUDE_M, atmosphere, density_and_sound_speed
from sim.errors import InputError
from sim.geodesy import enu_to_geodetic
from sim.launch import LaunchConditions
from sim.launch_vehicle import LaunchVehicle
from sim.units import G0_M_S2

Array = NDArray[np.float64]

APOGEE_HOLD_S = 1.0  # the APOGEE phase is shown this long, so a 1 Hz ground station sees it


class FlightPhase(IntEnum):
    """Flight phase; the value is the code a telemetry link sends (e.g. custom_mode).

    PAD before first ignition; FIRST_STAGE_BOOST while the bottom stage thrusts (the
    only stage of a single-stage vehicle); COAST between stages; SECOND_STAGE_BOOST
    while an upper stage thrusts, up to the paper's "motor burnout" (start of the last
    stage's tailoff); BURNOUT from there until the vehicle leaves the atmosphere (the
    dynamic pressure falls below the vehicle's exit threshold): the paper's window;
    EXO_COAST after that until apogee; APOGEE for APOGEE_HOLD_S from apogee; DESCENT;
    IMPACT from ground contact on; END past the end of the computed flight.
    """

    PAD = 0
    FIRST_STAGE_BOOST = 1
    COAST = 2
    SECOND_STAGE_BOOST = 3
    BURNOUT = 4
    EXO_COAST = 5
    APOGEE = 6
    DESCENT = 7
    IMPACT = 8
    END = 9


@dataclass(frozen=True)
class FlightEvent:
    """A discrete event: `name` one of liftoff, rail_exit, stage_burnout, separation,
    ignition, burnout, atmosphere_exit, apogee, impact, end; `t_s` run time (s);
    `stage` the stage index it concerns, or -1."""

    name: str
    t_s: float
    stage: int = -1


@dataclass(frozen=True)
class FlightState:
    """The vehicle's state at one sample (the wire's view of the trajectory).

    t_s run time; phase (`FlightPhase`); lat/lon in deg (WGS 84), alt_msl_m above mean
    sea level (geoid undulation taken as zero); east/north/up_m from the pad in its
    ENU frame and the velocity in it (m/s, inertial, non-rotating Earth); NED
    velocity is (north, east, -up). speed_m_s inertial, airspeed_m_s against the
    wind; mach; dynamic_pressure_pa; static pressure/temperature/density of the air
    around it; specific_force_* what an accelerometer at the mass center senses (ENU,
    m/s^2, gravity excluded; +1 g up on the pad) and axial_specific_force_m_s2 its
    component along the body axis; mass_kg, thrust_n, drag_n; flight_path_angle_rad
    (velocity above the local horizontal), heading_rad (course over ground, clockwise
    from north); the body axis (axis_east/north/up, unit, ENU): the rail direction
    before rail exit, the air-relative velocity after; spin_rate_rad_s.
    """

    t_s: float
    phase: FlightPhase
    lat_deg: float
    lon_deg: float
    alt_msl_m: float
    east_m: float
    north_m: float
    up_m: float
    vel_east_m_s: float
    vel_north_m_s: float
    vel_up_m_s: float
    speed_m_s: float
    airspeed_m_s: float
    mach: float
    dynamic_pressure_pa: float
    pressure_pa: float
    temperature_k: float
    density_kg_m3: float
    specific_force_east_m_s2: float
    specific_force_north_m_s2: float
    specific_force_up_m_s2: float
    axial_specific_force_m_s2: float
    mass_kg: float
    thrust_n: float
    drag_n: float
    flight_path_angle_rad: float
    heading_rad: float
    axis_east: float
    axis_north: float
    axis_up: float
    spin_rate_rad_s: float


_STATE_NAMES = tuple(f.name for f in fields(FlightState))


@dataclass(frozen=True)
class FlightTrack:
    """FlightState fields as arrays over n samples (same names and units); phase is an
    int array of `FlightPhase` codes."""

    arrays: dict[str, Array]

    def __len__(self) -> int:
        return int(self.arrays["t_s"].size)

    def __getattr__(self, name: str) -> Array:
        try:
            return self.__dict__["arrays"][name]
        except KeyError:
            raise AttributeError(name) from None

    def part(self, sl: slice) -> FlightTrack:
        """The samples in `sl` as a FlightTrack."""
        return FlightTrack({k: v[sl] for k, v in self.arrays.items()})

    def take(self, i: int) -> FlightState:
        """Sample i as a FlightState."""
        vals: dict[str, Any] = {n: float(self.arrays[n][i]) for n in _STATE_NAMES}
        vals["phase"] = FlightPhase(int(self.arrays["phase"][i]))
        return FlightState(**vals)

    def columns(self) -> dict[str, Array]:
        """Column name -> array, as `burnout simulate` writes them (``flight_`` prefix
        where a name would clash with the attitude columns)."""
        out = {}
        for n in _STATE_NAMES:
            if n == "t_s":
                continue
            key = n if n not in ("phase",) else "flight_phase"
            out[key] = np.asarray(self.arrays[n])
        return out


def _lerp(xs: tuple[float, ...], ys: tuple[float, ...], x: float) -> float:
    """np.interp for one float (ends held), without numpy's per-call overhead."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect.bisect_right(xs, x) - 1
    f = (x - xs[i]) / (xs[i + 1] - xs[i])
    return ys[i] + f * (ys[i + 1] - ys[i])


class _Forces:
    """The force model on (3,) or (3, n) arrays. Flight time tf (s) from first ignition."""

    def __init__(self, vehicle: LaunchVehicle, cond: LaunchConditions) -> None:
        self.v, self.c = vehicle, cond
        self.h0 = cond.site.altitude_m
        self.radius = cond.site.earth_radius_m
        self.flat = cond.earth == "flat"
        self.inverse_square = cond.gravity == "inverse-square"
        self.rail = cond.rail_direction
        self.separations = np.array([s.burn_end_s for s in vehicle.stages[:-1]])
        self.sep_list = [float(t) for t in self.separations]
        # The float path's tables, converted once.
        self.motors = [(st.ignition_s, st.thrust_n.x[-1], st.thrust_n.x, st.thrust_n.y,
                        1.0 / st.exhaust_speed_m_s) for st in vehicle.stages]
        self.drag_tables = [(st.drag_coefficient.x, st.drag_coefficient.y,
                             st.reference_area_m2) for st in vehicle.stages]

    def altitude_and_gravity(self, r: Array) -> tuple[Array, Array]:
        """Altitude above MSL (m) and the gravity vector (m/s^2) at positions r (3, ...)."""
        if self.flat:
            h = r[2] + self.h0
            g = G0_M_S2 * (self.radius / (self.radius + h)) ** 2 if self.inverse_square \
                else G0_M_S2 * np.ones_like(h)
            gvec = np.stack([np.zeros_like(h), np.zeros_like(h), -g])
            return h, gvec
        c = r + np.array([0.0, 0.0, self.radius + self.h0]).reshape((3,) + (1,) * (r.ndim - 1))
        dist = np.sqrt(np.sum(c * c, axis=0))
        h = dist - self.radius
        g = G0_M_S2 * (self.radius / dist) ** 2 if self.inverse_square \
            else G0_M_S2 * np.ones_like(h)
        return h, -g * c / dist

    def local_up(self, r: Array) -> Array:
        if self.flat:
            return np.broadcast_to(np.array([0.0, 0.0, 1.0]).reshape((3,) + (1,) * (r.ndim - 1)),
                                   r.shape)
        c = r + np.array([0.0, 0.0, self.radius + self.h0]).reshape((3,) + (1,) * (r.ndim - 1))
        return c / np.sqrt(np.sum(c * c, axis=0))

    def derivative(self, tf: float, y: Array, on_rail: bool) -> tuple[list[float], float]:
        """The integrator's right-hand side for y = (r, v, m) at one flight time, and the
        dynamic pressure (Pa). The same physics as `evaluate`, written on floats: the
        solver calls it thousands of times per flight, where numpy's per-call overhead
        would dominate (tests check the two agree)."""
        x, yy, z, vx, vy, vz, m = y.tolist()
        r0, h0 = self.radius, self.h0
        if self.flat:
            h = z + h0
            g = G0_M_S2 * (r0 / (r0 + h)) ** 2 if self.inverse_square else G0_M_S2
            gx = gy = 0.0
            gz = -g
        else:
            cz = z + r0 + h0
            d = math.sqrt(x * x + yy * yy + cz * cz)
            h = d - r0
            g = G0_M_S2 * (r0 / d) ** 2 if self.inverse_square else G0_M_S2
            gx, gy, gz = -g * x / d, -g * yy / d, -g * cz / d
        rho, a = density_and_sound_speed(max(h, MIN_ALTITUDE_M))
        wind = self.c.wind
        if wind.calm:
            wx = wy = 0.0
        else:
            wx = _lerp(wind.altitude_m, wind.east_m_s, h)
            wy = _lerp(wind.altitude_m, wind.north_m_s, h)
        rx, ry, rz = vx - wx, vy - wy, vz
        air = math.sqrt(rx * rx + ry * ry + rz * rz)
        q = 0.5 * rho * air * air
        cd_x, cd_y, area = self.drag_tables[bisect.bisect_right(self.sep_list, tf)]
        drag = q * _lerp(cd_x, cd_y, air / a) * area if self.c.drag else 0.0
        thrust = mdot = 0.0
        for ignition, end, tx, ty, per_ve in self.motors:
            tt = tf - ignition
            if 0.0 <= tt <= end:
                ti = _lerp(tx, ty, tt)
                thrust += ti
                mdot += ti * per_ve
        thrust *= self.c.thrust_scale  # the impulse, not the mass flow (LaunchVehicle.thrust_n)
        ux, uy, uz = self.rail
        if air > 1e-9:
            dx, dy, dz = rx / air, ry / air, rz / air
            if not on_rail:
                ux, uy, uz = dx, dy, dz
        else:
            dx = dy = dz = 0.0
        ax = (thrust * ux - drag * dx) / m + gx
        ay = (thrust * uy - drag * dy) / m + gy
        az = (thrust * uz - drag * dz) / m + gz
        if on_rail:
            ex, ey, ez = self.rail
            along = max(ax * ex + ay * ey + az * ez, 0.0)
            ax, ay, az = along * ex, along * ey, along * ez
        return [vx, vy, vz, ax, ay, az, -mdot], q

    def evaluate(self, tf: Array, r: Array, v: Array, on_rail: Array) -> dict[str, Any]:
        """Accelerations and the quantities sampled with them; `on_rail` boolean."""
        veh, cond = self.v, self.c
        h, gvec = self.altitude_and_gravity(r)
        # A trial step of the solver may reach below the ground before the impact event
        # cuts it back; the air there is taken as at the table's floor.
        air = atmosphere(np.maximum(h, MIN_ALTITUDE_M))
        we, wn = cond.wind.at(h)
        vrel = v - np.stack([we, wn, np.zeros_like(we)])
        airspeed = np.sqrt(np.sum(vrel * vrel, axis=0))
        mach = airspeed / air.speed_of_sound_m_s
        q = 0.5 * air.density_kg_m3 * airspeed**2
        tf = np.asarray(tf, dtype=float)
        # A stage below the last drops off when its thrust ends (LaunchVehicle.attached).
        stage_idx = np.searchsorted(self.separations, tf, side="right")
        cd = np.zeros_like(q)
        area = np.zeros_like(q)
        for i, s in enumerate(veh.stages):
            here = stage_idx == i
            cd = np.where(here, s.drag_coefficient(mach), cd)
            area = np.where(here, s.reference_area_m2, area)
        drag = q * cd * area if cond.drag else np.zeros_like(q)
        thrust = veh.thrust_n(tf, cond.thrust_scale)
        mass = veh.mass_kg(tf)
        rail = self.rail.reshape((3,) + (1,) * (r.ndim - 1))
        safe = np.where(airspeed > 1e-9, airspeed, 1.0)
        axis = np.where(on_rail | (airspeed <= 1e-9), rail, vrel / safe)
        drag_vec = -drag * np.where(airspeed > 1e-9, vrel / safe, 0.0)
        f_aero = thrust * axis + drag_vec
        acc = f_aero / mass + gvec
        # On the rail only the component along it acts (the rail carries the rest),
        # and the vehicle does not slide back down before thrust exceeds its weight.
        along = np.sum(acc * rail, axis=0)
        acc = np.where(on_rail, np.maximum(along, 0.0) * rail, acc)
        return {"acc": acc, "specific": acc - gvec, "h": h, "air": air, "mach": mach,
                "q": q, "airspeed": airspeed, "axis": axis, "mass": mass,
                "thrust": thrust, "drag": drag}


@dataclass(frozen=True)
class _Segment:
    t0_s: float  # flight time (from first ignition)
    t1_s: float
    on_rail: bool
    sol: Any  # scipy OdeSolution (dense output), or None for a held state
    held: Array | None = None  # (6,) state when the vehicle is not moving


@dataclass(frozen=True)
class Trajectory:
    """A computed flight. Times are run times (s): first ignition at `pad_hold_s`."""

    vehicle: LaunchVehicle
    conditions: LaunchConditions
    segments: tuple[_Segment, ...]
    events: tuple[FlightEvent, ...]
    integration_steps: int

    def event_time(self, name: str) -> float | None:
        """Run time of the first event called `name`, or None."""
        for e in self.events:
            if e.name == name:
                return e.t_s
        return None

    @property
    def burnout_s(self) -> float:
        """Run time of the paper's motor burnout (attitude model t = 0)."""
        return self.conditions.pad_hold_s + self.vehicle.burnout_s

    @property
    def end_s(self) -> float:
        """Run time at which the computed flight ends (impact or max_time_s)."""
        return self.segments[-1].t1_s + self.conditions.pad_hold_s

    def states(self, t_s: ArrayLike) -> tuple[Array, Array]:
        """Position and velocity (3, n) ENU at run times `t_s` (held after the end)."""
        # Segments are kept in flight time, so stage boundaries are exact numbers.
        t = np.atleast_1d(np.asarray(t_s, dtype=float)) - self.conditions.pad_hold_s
        y = np.zeros((6, t.size))
        rail = np.zeros(t.size, dtype=bool)
        for seg in self.segments:
            m = (t >= seg.t0_s) & (t <= seg.t1_s)
            if not np.any(m):
                continue
            y[:, m] = (seg.sol(t[m])[:6] if seg.sol is not None
                       else np.repeat(np.asarray(seg.held).reshape(6, 1), int(m.sum()), 1))
            rail[m] = seg.on_rail
        last = self.segments[-1]
        after = t > last.t1_s
        if np.any(after):
            end = last.sol(last.t1_s)[:6] if last.sol is not None else np.asarray(last.held)
            end = np.asarray(end, dtype=float).copy()
            end[3:] = 0.0 if self.event_time("impact") is not None else end[3:]
            y[:, after] = end.reshape(6, 1)
        return y, rail

    def phase(self, t_s: ArrayLike) -> Array:
        """FlightPhase codes at run times `t_s`."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        out = np.full(t.size, int(FlightPhase.PAD))
        veh, t0 = self.vehicle, self.conditions.pad_hold_s
        n = len(veh.stages)
        marks: list[tuple[float, FlightPhase]] = []
        for i, s in enumerate(veh.stages):
            boost = FlightPhase.FIRST_STAGE_BOOST if i == 0 else FlightPhase.SECOND_STAGE_BOOST
            marks.append((t0 + s.ignition_s, boost))
            if i + 1 < n:
                marks.append((t0 + s.burn_end_s, FlightPhase.COAST))
        marks.append((self.burnout_s, FlightPhase.BURNOUT))
        for name, ph in (("atmosphere_exit", FlightPhase.EXO_COAST),
                         ("apogee", FlightPhase.APOGEE), ("impact", FlightPhase.IMPACT)):
            te = self.event_time(name)
            if te is not None:
                marks.append((te, ph))
                if name == "apogee":
                    marks.append((te + APOGEE_HOLD_S, FlightPhase.DESCENT))
        for tm, ph in sorted(marks, key=lambda m: m[0]):
            out = np.where(t >= tm, int(ph), out)
        if self.event_time("impact") is None:
            out = np.where(t > self.end_s, int(FlightPhase.END), out)
        return out

    def sample(self, t_s: ArrayLike) -> FlightTrack:
        """The flight state at run times `t_s` (any spacing): a FlightTrack."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        y, rail = self.states(t)
        forces = _Forces(self.vehicle, self.conditions)
        tf = t - self.conditions.pad_hold_s
        ev = forces.evaluate(tf, y[:3], y[3:], rail)
        phase = self.phase(t)
        still = (phase == FlightPhase.PAD) | (phase == FlightPhase.IMPACT) | (
            tf < (self.event_time("liftoff") or 0.0) - self.conditions.pad_hold_s)
        # On the ground nothing moves: the ground holds the vehicle up (specific force
        # = -gravity); before liftoff the rail does.
        _, gvec = forces.altitude_and_gravity(y[:3])
        specific = np.where(still, -gvec, ev["specific"])
        lat, lon, alt = enu_to_geodetic(self.conditions.site, y[0], y[1], y[2])
        up = forces.local_up(y[:3])
        vert = np.sum(y[3:] * up, axis=0)
        speed = np.sqrt(np.sum(y[3:] ** 2, axis=0))
        axis = ev["axis"]
        air = ev["air"]
        arrays = {
            "t_s": t, "phase": phase.astype(float), "lat_deg": lat, "lon_deg": lon,
            "alt_msl_m": alt, "east_m": y[0], "north_m": y[1], "up_m": y[2],
            "vel_east_m_s": y[3], "vel_north_m_s": y[4], "vel_up_m_s": y[5],
            "speed_m_s": speed, "airspeed_m_s": ev["airspeed"], "mach": ev["mach"],
            "dynamic_pressure_pa": ev["q"], "pressure_pa": air.pressure_pa,
            "temperature_k": air.temperature_k, "density_kg_m3": air.density_kg_m3,
            "specific_force_east_m_s2": specific[0], "specific_force_north_m_s2": specific[1],
            "specific_force_up_m_s2": specific[2],
            "axial_specific_force_m_s2": np.sum(specific * axis, axis=0),
            "mass_kg": ev["mass"], "thrust_n": ev["thrust"], "drag_n": ev["drag"],
            "flight_path_angle_rad": np.arcsin(np.clip(vert / np.where(speed > 0, speed, 1.0),
                                                       -1.0, 1.0)),
            "heading_rad": np.mod(np.arctan2(y[3], y[4]), 2.0 * np.pi),
            "axis_east": axis[0], "axis_north": axis[1], "axis_up": axis[2],
            "spin_rate_rad_s": np.where(still, 0.0, self.vehicle.spin_rate_rad_s(tf)),
        }
        return FlightTrack(arrays)


def fly(vehicle: LaunchVehicle, conditions: LaunchConditions | None = None, *,
        rtol: float = 1e-9, atol_m: float = 1e-6) -> Trajectory:
    """Compute the flight from the pad to impact (or `max_time_s`)."""
    cond = conditions if conditions is not None else LaunchConditions()
    forces = _Forces(vehicle, cond)
    t_pad = cond.pad_hold_s
    g0 = -float(forces.altitude_and_gravity(np.zeros(3))[1][2])
    # Liftoff: when thrust first exceeds the weight's component along the rail.
    first = vehicle.stages[0]
    tt = np.linspace(0.0, first.thrust_n.x[-1], 20001)
    weight = vehicle.mass_kg(tt) * g0 * cond.rail_direction[2]
    over = np.nonzero(vehicle.thrust_n(tt, cond.thrust_scale) > weight)[0]
    if over.size == 0:
        raise InputError(f"{vehicle.source_file}: field 'flight.stages[0].thrust_lb': "
                         "expected a thrust that exceeds the vehicle's weight (it does not "
                         "lift off)")
    tf_lift = float(tt[over[0]])
    # Integrated in flight time tf (from first ignition); events shift to run time below.
    events: list[FlightEvent] = [FlightEvent("liftoff", tf_lift, 0)]
    segments: list[_Segment] = [_Segment(-t_pad, tf_lift, True, None, np.zeros(6))]
    rail = cond.rail_direction
    steps = 0

    def rhs(on_rail: bool) -> Any:
        def f(t: float, y: Array) -> list[float]:
            return forces.derivative(t, y, on_rail)[0]
        return f

    def ev_rail(t: float, y: Array) -> float:
        return float(y[:3] @ rail) - cond.rail_length_m
    ev_rail.terminal = True  # type: ignore[attr-defined]
    ev_rail.direction = 1  # type: ignore[attr-defined]

    def ev_apogee(t: float, y: Array) -> float:
        return float(forces.local_up(y[:3]) @ y[3:6])
    ev_apogee.direction = -1  # type: ignore[attr-defined]

    def ev_impact(t: float, y: Array) -> float:
        return float(forces.altitude_and_gravity(y[:3])[0]) - cond.site.altitude_m
    ev_impact.terminal = True  # type: ignore[attr-defined]
    ev_impact.direction = -1  # type: ignore[attr-defined]

    q_exit = vehicle.atmosphere_exit_dynamic_pressure_pa

    def ev_exit(t: float, y: Array) -> float:
        return forces.derivative(t, y, False)[1] - q_exit
    ev_exit.direction = -1  # type: ignore[attr-defined]

    tf_max = cond.max_time_s - t_pad
    cuts = sorted({b for b in vehicle.breakpoints_s() if b > tf_lift} | {vehicle.burnout_s})
    cuts = [c for c in cuts if c < tf_max] + [tf_max]
    t0, y0, on_rail = tf_lift, np.zeros(7), cond.rail_length_m > 0
    if not on_rail:
        events.append(FlightEvent("rail_exit", t0))
    seen_apogee = seen_exit = False
    k = 0
    while k < len(cuts):
        t1 = cuts[k]
        evs: list[Any] = [ev_impact]
        if on_rail:
            evs.append(ev_rail)
        # The mass restarts from its closed form at every cut (a separation drops it).
        y0[6] = float(vehicle.mass_kg(t0))
        if not on_rail and t0 >= vehicle.burnout_s:
            if not seen_exit and ev_exit(t0, y0) <= 0.0:
                seen_exit = True  # burnout above the atmosphere: it has left already
                events.append(FlightEvent("atmosphere_exit", t0))
            evs += [ev_apogee] * (not seen_apogee) + [ev_exit] * (not seen_exit)
        sol = solve_ivp(rhs(on_rail), (t0, t1), y0, method="DOP853", rtol=rtol, atol=atol_m,
                        dense_output=True, events=evs)
        steps += int(sol.t.size)
        t_end = float(sol.t[-1])
        segments.append(_Segment(t0, t_end, on_rail, sol.sol))
        for fn, te in zip(evs, sol.t_events, strict=True):
            if te.size == 0:
                continue
            if fn is ev_apogee:
                seen_apogee = True
                events.append(FlightEvent("apogee", float(te[0])))
            elif fn is ev_exit:
                seen_exit = True
                events.append(FlightEvent("atmosphere_exit", float(te[0])))
        y0 = sol.y[:, -1].copy()
        if sol.status == 1 and on_rail and sol.t_events[evs.index(ev_rail)].size:
            on_rail = False
            events.append(FlightEvent("rail_exit", t_end))
            t0 = t_end
            continue  # same cut, now off the rail
        if sol.status == 1:  # impact
            events.append(FlightEvent("impact", t_end))
            break
        t0 = t_end
        k += 1
    else:
        events.append(FlightEvent("end", t0))
    for i, s in enumerate(vehicle.stages):
        if i > 0:
            events.append(FlightEvent("ignition", s.ignition_s, i))
        if i + 1 < len(vehicle.stages):
            events.append(FlightEvent("separation", s.burn_end_s, i))
    events.append(FlightEvent("burnout", vehicle.burnout_s, len(vehicle.stages) - 1))
    end = segments[-1].t1_s
    events = sorted((FlightEvent(e.name, e.t_s + t_pad, e.stage) for e in events
                     if e.t_s <= end), key=lambda e: e.t_s)
    return Trajectory(vehicle, cond, tuple(segments), tuple(events), steps)

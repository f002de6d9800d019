"""The point-mass trajectory of many runs at once: the sweep's trajectory integrator.

The same physics as `sim.trajectory` (point mass in the launch site's ENU frame, thrust
along the rail and then along the air-relative velocity, drag from C_D(Mach), the ICAO
atmosphere of `sim.atmosphere`, inverse-square or constant gravity on a spherical or
flat Earth, constant or layered wind), integrated for R runs together: one explicit
Dormand-Prince 5(4) step for every run, numpy arrays with the runs on the last axis.
`sim.trajectory.fly` calls scipy's DOP853 once per run with a float right-hand side
(about 0.1 s pad to impact); here one right-hand side evaluation costs a few dozen
numpy operations on (R,) arrays, whatever R, so the cost per run falls as R grows.

What is shared and what is per run:
- each run has its own step size from its own error estimate (the standard controller:
  safety 0.9, factors 0.2-10, error exponent 1/5, steps up to MAX_STEP_S); every
  iteration, every run still in flight takes one step, accepted or rejected, so the
  iterations are those of the hardest run (about 260 for the Nitehawk flight) and a
  run's numbers do not depend on the other runs of its batch (to rounding);
- steps end at the times where the thrust model changes form (every point of every
  stage's thrust table, the ignitions, separations and burnout), which are the same for
  all runs: a thrust scale scales the thrust (the impulse), not its times or the mass
  flow (`LaunchVehicle.thrust_n`). A step ending at
  a separation is integrated with the stage attached; the next starts without it;
- per run: site, elevation, azimuth, rail length, thrust scale and wind;
- shared (ValueError otherwise): pad hold, Earth and gravity model, drag switch, maximum
  time: they set the time axis or the equations' form.

The mass is the closed form of `LaunchVehicle.mass_kg` (exact; `sim.trajectory`
integrates the same mass flow). On the rail only the component along it acts and the
vehicle does not slide back: liftoff happens by itself when thrust exceeds the weight's
component along the rail. A step that leaves the rail is cut back to the rail exit,
located on the step's dense output (the 4th-order Dormand-Prince interpolant) by
Illinois iterations, as are the other events per run (atmosphere exit, apogee, impact);
states at the requested sample times come from the same interpolant. A run stops at
impact (its state then held, its velocity zero), as `sim.trajectory.Trajectory.states`
holds it.

Accuracy (tests/test_trajectory_batch.py): against `sim.trajectory.fly` apogee within
1e-4 relative and event times within 10 ms (measured about 1e-6 and under 1 ms at the
default rtol 1e-8, atol 1e-6); the vacuum parabola (drag off, flat Earth, constant
gravity) to 1e-6, as tests/test_trajectory.py checks the single path.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.integrate import RK45

from sim.atmosphere import MIN_ALTITUDE_M, density_and_sound_speed_array
from sim.geodesy import enu_to_geodetic
from sim.launch import LaunchConditions
from sim.launch_vehicle import LaunchVehicle
from sim.units import G0_M_S2

Array = NDArray[np.float64]
Index = NDArray[np.intp]  # run indices
Mask = NDArray[np.bool_]

# Dormand-Prince 5(4) tableau, error weights and dense-output matrix (scipy's RK45,
# Dormand & Prince 1980, Shampine 1986): the coefficients of a public class.
_C, _A, _B, _E, _P = RK45.C, RK45.A, RK45.B, RK45.E, RK45.P
EVENT_NAMES = ("rail_exit", "atmosphere_exit", "apogee", "impact")
_SAFETY, _MIN_FACTOR, _MAX_FACTOR = 0.9, 0.2, 10.0
_ALL = slice(None)
# Longest step (s): in the exo-atmospheric coast the step would grow to a minute and be
# rejected several times on re-entry; capped, a few more steps and far fewer rejections.
MAX_STEP_S = 10.0


@dataclass(frozen=True)
class BatchFlight:
    """R flights. Times are run times (s, from the start of the pad hold, as in
    `sim.trajectory`); `events[name]` (R,) run times of rail_exit, atmosphere_exit,
    apogee, impact (NaN where a run has none); `samples_t_s` (m,) the requested sample
    times and `samples` (6, R, m) the ENU position (m) and velocity (m/s) there;
    `event_states[name]` (6, R) the states there (zero where none); `end_state` (6, R)
    at each run's end (impact or max time); `max_mach` (R,) over the flight (the largest
    of each step's parabola through its start, middle and end); `steps` accepted steps
    and `rejected` rejected ones, summed over the runs."""

    conditions: tuple[LaunchConditions, ...]
    burnout_s: float
    end_s: Array
    events: dict[str, Array]
    event_states: dict[str, Array]
    samples_t_s: Array
    samples: Array
    end_state: Array
    max_mach: Array
    steps: int
    rejected: int


class _Batch:
    """The force model of R runs on (6, R) states; flight time tf from first ignition."""

    def __init__(self, vehicle: LaunchVehicle, conds: Sequence[LaunchConditions]) -> None:
        c0 = conds[0]
        for name in ("pad_hold_s", "earth", "gravity", "drag", "max_time_s"):
            if any(getattr(c, name) != getattr(c0, name) for c in conds):
                raise ValueError(f"fly_batch: '{name}' must be the same for every run")
        self.vehicle, self.c0 = vehicle, c0
        self.flat = c0.earth == "flat"
        self.inverse_square = c0.gravity == "inverse-square"
        self.h0 = np.array([c.site.altitude_m for c in conds])
        self.radius = np.array([c.site.earth_radius_m for c in conds])
        self.rail = np.stack([c.rail_direction for c in conds], axis=1)  # (3, R)
        self.rail_len = np.array([c.rail_length_m for c in conds])
        self.scale = np.array([c.thrust_scale for c in conds])
        self.separations = [s.burn_end_s for s in vehicle.stages[:-1]]
        last = vehicle.stages[-1]
        self.burnt_out_kg = last.inert_kg + last.propellant_kg - np.minimum(
            last.thrust_n.total / last.exhaust_speed_m_s, last.propellant_kg)
        self._wind(conds)

    def _wind(self, conds: Sequence[LaunchConditions]) -> None:
        winds = [c.wind for c in conds]
        self.wind_layers: Array | None = None
        if all(len(w.altitude_m) == 1 for w in winds):
            self.wind_e = np.array([w.east_m_s[0] for w in winds])
            self.wind_n = np.array([w.north_m_s[0] for w in winds])
            return
        alt = winds[0].altitude_m
        if any(w.altitude_m != alt for w in winds):
            raise ValueError("fly_batch: layered winds need the same layer altitudes in "
                             "every run")
        self.wind_layers = np.asarray(alt, dtype=float)
        self.wind_e = np.array([w.east_m_s for w in winds]).T  # (layers, R)
        self.wind_n = np.array([w.north_m_s for w in winds]).T

    def wind_at(self, h: Array, rr: Index | slice = _ALL) -> tuple[Array, Array]:
        """Wind east, north (m/s) at altitudes h of the runs `rr` (each column's run)."""
        if self.wind_layers is None:
            return self.wind_e[rr], self.wind_n[rr]
        a = self.wind_layers
        if a.size == 1:
            return self.wind_e[0, rr], self.wind_n[0, rr]
        i = np.clip(np.searchsorted(a, h, side="right") - 1, 0, a.size - 2)
        f = np.clip((h - a[i]) / (a[i + 1] - a[i]), 0.0, 1.0)
        r = np.arange(self.scale.size)[rr]
        e = self.wind_e[i, r] * (1 - f) + self.wind_e[i + 1, r] * f
        n = self.wind_n[i, r] * (1 - f) + self.wind_n[i + 1, r] * f
        return e, n

    def centre(self, y: Array, rr: Index | slice = _ALL) -> tuple[Array, Array]:
        """Altitude above MSL (m) and the unit local up (3, k) at states y (6, k) of the
        runs `rr`."""
        if self.flat:
            return y[2] + self.h0[rr], np.broadcast_to(np.array([[0.0], [0.0], [1.0]]),
                                                       (3, y.shape[1]))
        cz = y[2] + self.radius[rr] + self.h0[rr]
        d = np.sqrt(y[0] * y[0] + y[1] * y[1] + cz * cz)
        return d - self.radius[rr], np.stack([y[0] / d, y[1] / d, cz / d])

    def air(self, y: Array, rr: Index | slice = _ALL) -> tuple[Array, Array, Array, Array]:
        """Altitude h (m MSL), airspeed (m/s), density (kg/m^3), speed of sound (m/s) at
        states y (6, k) of the runs `rr`."""
        h, _ = self.centre(y, rr)
        # A trial stage below the ground before the impact event: the table's floor.
        rho, a = density_and_sound_speed_array(np.maximum(h, MIN_ALTITUDE_M))
        we, wn = self.wind_at(h, rr)
        rx, ry = y[3] - we, y[4] - wn
        airspeed = np.sqrt(rx * rx + ry * ry + y[5] * y[5])
        return h, airspeed, rho, a

    def thrust_mass(self, tf: Array, seg: Array) -> tuple[Array, Array, Index]:
        """Each run's thrust (N), mass (kg, the closed form of `LaunchVehicle.mass_kg`,
        thrust-scaled burn) and bottom-stage index at its flight time tf (R,), with the
        stages attached during the step that contains the flight time `seg` (R,)."""
        stages = self.vehicle.stages
        if float(np.min(seg)) >= stages[-1].burn_end_s:  # every run coasting: no thrust
            return (np.zeros_like(tf), self.burnt_out_kg,
                    np.full(tf.size, len(stages) - 1, dtype=np.intp))
        thrust = np.zeros_like(tf)
        mass = np.zeros_like(tf)
        seg_min = float(np.min(seg))
        for i, s in enumerate(stages):
            if i + 1 < len(stages) and seg_min >= s.burn_end_s:
                continue  # dropped by every run: it adds exact zeros to thrust and mass
            t = tf - s.ignition_s
            thrust += np.interp(t, s.thrust_n.x, s.thrust_n.y, left=0.0, right=0.0)
            burnt = np.minimum(s.thrust_n.integral(t) / s.exhaust_speed_m_s,
                               s.propellant_kg)
            left = s.inert_kg + s.propellant_kg - burnt
            # A stage below the last drops off when its thrust ends (LaunchVehicle.attached).
            mass += left if i + 1 == len(stages) else np.where(seg < s.burn_end_s, left, 0.0)
        stage = np.searchsorted(self.separations, seg, side="right").astype(np.intp)
        return thrust * self.scale, mass, stage

    def rhs(self, tf: Array, y: Array, on_rail: Mask,
            seg: Array | None = None) -> tuple[Array, Array, Array]:
        """(dy/dt (6, R), Mach, dynamic pressure) at each run's flight time tf (R,), on
        the rail where `on_rail`, with the stages attached in the step containing the
        flight time `seg` (default tf): a step ending at a separation is integrated with
        the stage still attached, the next one starts without it."""
        seg = tf if seg is None else seg
        if self.flat:
            h = y[2] + self.h0
            g = (G0_M_S2 * (self.radius / (self.radius + h)) ** 2 if self.inverse_square
                 else np.full_like(h, G0_M_S2))
            gx, gy, gz = 0.0, 0.0, -g
        else:
            cz = y[2] + self.radius + self.h0
            d = np.sqrt(y[0] * y[0] + y[1] * y[1] + cz * cz)
            h = d - self.radius
            gd = (G0_M_S2 * self.radius**2 / d**3 if self.inverse_square else G0_M_S2 / d)
            gx, gy, gz = -gd * y[0], -gd * y[1], -gd * cz
        rho, a = density_and_sound_speed_array(np.maximum(h, MIN_ALTITUDE_M))
        we, wn = self.wind_at(h)
        rx, ry, rz = y[3] - we, y[4] - wn, y[5]
        air = np.sqrt(rx * rx + ry * ry + rz * rz)
        q = 0.5 * rho * air * air
        mach = air / a
        thrust, m, stage = self.thrust_mass(tf, seg)
        if self.c0.drag:
            last = len(self.vehicle.stages) - 1
            if stage.min() == last:  # every run on its last stage
                st = self.vehicle.stages[last]
                cd_area = np.interp(mach, st.drag_coefficient.x, st.drag_coefficient.y) \
                    * st.reference_area_m2
            else:
                cd_area = np.zeros_like(q)
                for i, st in enumerate(self.vehicle.stages):
                    cd = np.interp(mach, st.drag_coefficient.x, st.drag_coefficient.y)
                    cd_area = np.where(stage == i, cd * st.reference_area_m2, cd_area)
            drag_m = q * cd_area / m
        else:
            drag_m = np.zeros_like(q)
        thrust_m = thrust / m
        moving = air > 1e-9
        rail = self.rail
        inv = 1.0 / np.where(moving, air, np.inf)
        dx, dy_, dz = rx * inv, ry * inv, rz * inv
        if not np.any(on_rail) and np.all(moving):
            # Off the rail the thrust is along the air-relative velocity, as the drag (the
            # same arithmetic as below: a run's numbers do not depend on its batch).
            ax = thrust_m * dx - drag_m * dx + gx
            ay = thrust_m * dy_ - drag_m * dy_ + gy
            az = thrust_m * dz - drag_m * dz + gz
        else:
            axis_rail = on_rail | ~moving
            ax = thrust_m * np.where(axis_rail, rail[0], dx) - drag_m * dx + gx
            ay = thrust_m * np.where(axis_rail, rail[1], dy_) - drag_m * dy_ + gy
            az = thrust_m * np.where(axis_rail, rail[2], dz) - drag_m * dz + gz
            # The rail carries everything across it; the vehicle does not slide back.
            along = np.maximum(ax * rail[0] + ay * rail[1] + az * rail[2], 0.0)
            ax = np.where(on_rail, along * rail[0], ax)
            ay = np.where(on_rail, along * rail[1], ay)
            az = np.where(on_rail, along * rail[2], az)
        return np.stack([y[3], y[4], y[5], ax, ay, az]), mach, q


def _dense(y0: Array, K: Array, h: Array, theta: Array, runs: Index) -> Array:
    """The Dormand-Prince interpolant at step fractions `theta` (k,) of the runs `runs`
    (k,; repeats allowed): states (6, k). y0 (6, R) the steps' starts, K (7, 6, R) their
    stages, h (R,) their lengths."""
    Q = np.einsum("sik,sp->ipk", K[:, :, runs], _P)  # (6, 4, k)
    pw = np.stack([theta, theta**2, theta**3, theta**4])  # (4, k)
    return y0[:, runs] + h[runs] * np.einsum("ipk,pk->ik", Q, pw)


def _locate(fn: Callable[[Array, Index], Array], y0: Array, K: Array, h: Array,
            runs: Index, g0: Array, g1: Array, iterations: int = 40) -> tuple[Array, Array]:
    """Step fractions (k,) where fn(states (6, k), runs) crosses zero between g0 and g1 of
    opposite signs (Illinois regula falsi on the interpolant), and the states there."""
    a, b = np.zeros(runs.size), np.ones(runs.size)
    fa, fb = g0.astype(float), g1.astype(float)
    side = np.zeros(runs.size)
    x = b.copy()
    todo = np.ones(runs.size, dtype=bool)  # each run stops on its own: batch-independent
    for _ in range(iterations):
        den = fb - fa
        xn = np.clip(np.where(den != 0, (a * fb - b * fa) / np.where(den != 0, den, 1.0), b),
                     0.0, 1.0)
        x = np.where(todo, xn, x)
        fx = fn(_dense(y0, K, h, x, runs), runs)
        left = todo & (np.sign(fx) == np.sign(fa))
        right = todo & ~left
        a, fa = np.where(left, x, a), np.where(left, fx, fa)
        b, fb = np.where(right, x, b), np.where(right, fx, fb)
        # Illinois: halve the value at the end kept twice in a row.
        fb = np.where(left & (side == 1), fb / 2, fb)
        fa = np.where(right & (side == -1), fa / 2, fa)
        side = np.where(left, 1, np.where(right, -1, side))
        todo &= ~((np.abs(b - a) * h[runs] < 1e-9) | (fx == 0))
        if not np.any(todo):
            break
    return x, _dense(y0, K, h, x, runs)


def _step_max_mach(F: _Batch, y0: Array, K: Array, h: Array, runs: Index, m0: Array,
                   m1: Array) -> Array:
    """The largest Mach number over the step of each run of `runs`: the parabola through
    the Mach numbers at the start, middle and end, and the interpolant's Mach at its
    vertex when that lies inside the step (the maximum in the second stage's tailoff
    falls between two cuts, where steps are long)."""
    mid = _dense(y0, K, h, np.full(runs.size, 0.5), runs)
    _, air, _, a = F.air(mid, runs)
    mm = air / a
    b = 4 * mm - 3 * m0 - m1
    c = 2 * m0 + 2 * m1 - 4 * mm
    best = np.maximum(np.maximum(m0, m1), mm)
    vertex = -b / (2 * np.where(c < 0, c, -1.0))
    inside = (c < 0) & (vertex > 0) & (vertex < 1)
    if np.any(inside):
        k = np.nonzero(inside)[0]
        _, air_v, _, a_v = F.air(_dense(y0, K, h, vertex[k], runs[k]), runs[k])
        best[k] = np.maximum(best[k], air_v / a_v)
    return best


def fly_batch(vehicle: LaunchVehicle, conditions: Sequence[LaunchConditions], *,
              sample_times_s: Sequence[float] | Array = (), rtol: float = 1e-8,
              atol_m: float = 1e-6, first_step_s: float = 1e-3,
              max_step_s: float = MAX_STEP_S) -> BatchFlight:
    """Fly every run of `conditions` from the pad to impact (or max_time_s), together.

    `sample_times_s` (run times, ascending) are where the states are kept (`samples`).
    Each run has its own step size (its own error estimate: `rtol` relative, `atol_m`
    absolute in m and m/s, the root mean square over its 6 states; the standard
    controller); all runs take one step, accepted or rejected, per iteration, with the
    numpy operations over the runs. Cuts: every thrust-table point of every stage and
    the vehicle's burnout (`LaunchVehicle.breakpoints_s`), where each run's step ends."""
    conds = tuple(conditions)
    if not conds:
        raise ValueError("fly_batch needs at least one run")
    F = _Batch(vehicle, conds)
    R = len(conds)
    pad = conds[0].pad_hold_s
    ts = np.asarray(sample_times_s, dtype=float) - pad  # flight times
    if ts.size and np.any(np.diff(ts) < 0):
        raise ValueError("fly_batch: sample times must be ascending")
    samples = np.zeros((6, R, ts.size))
    tf_max = conds[0].max_time_s - pad
    cuts = {b for b in vehicle.breakpoints_s() if 0.0 < b < tf_max} | {vehicle.burnout_s}
    for stage in vehicle.stages:
        cuts |= {stage.ignition_s + x for x in stage.thrust_n.x
                 if 0.0 < stage.ignition_s + x < tf_max}
    cut_arr = np.array([*sorted(cuts), tf_max])
    t_b = vehicle.burnout_s
    q_exit = vehicle.atmosphere_exit_dynamic_pressure_pa
    events = {n: np.full(R, math.nan) for n in EVENT_NAMES}
    ev_states = {n: np.zeros((6, R)) for n in EVENT_NAMES}
    all_runs = np.arange(R)
    y = np.zeros((6, R))
    tf = np.zeros(R)
    h = np.full(R, first_step_s)
    exited = F.rail_len <= 0.0
    events["rail_exit"][exited] = pad
    live = np.ones(R, dtype=bool)
    seen_apogee = np.zeros(R, dtype=bool)
    seen_exit = np.zeros(R, dtype=bool)
    max_mach = np.zeros(R)
    k_s = np.full(R, int(np.searchsorted(ts, 0.0, side="right")))  # next sample per run
    f0, mach0, q0 = F.rhs(tf, y, ~exited)
    K = np.empty((7, 6, R))
    steps = rejected = 0
    while np.any(live):
        next_cut = cut_arr[np.searchsorted(cut_arr, tf + 1e-12, side="right")]
        h = np.minimum(h, max_step_s)
        to_cut = next_cut - tf
        land = (h >= to_cut) | (to_cut - h < 1e-9 * np.maximum(1.0, next_cut))
        # Two even steps rather than a long one and a sliver before a cut.
        h = np.where(land, to_cut, np.where(to_cut < 2 * h, to_cut / 2, h))
        seg = tf + 0.5 * h  # inside the step: its stages (a cut ends it)
        rail_on = ~exited  # for the whole step: it is cut back to the rail exit below
        K[0] = f0
        for s in range(1, 6):
            K[s] = F.rhs(tf + _C[s] * h, y + h * np.tensordot(_A[s, :s], K[:s], axes=1),
                         rail_on, seg)[0]
        y_new = y + h * np.tensordot(_B, K[:6], axes=1)
        t_new = np.where(land, next_cut, tf + h)
        f_new, mach_new, q_new = F.rhs(t_new, y_new, rail_on, seg)
        K[6] = f_new
        err = h * np.tensordot(_E, K, axes=1)
        sc = atol_m + rtol * np.maximum(np.abs(y), np.abs(y_new))
        en = np.sqrt(np.mean((err / sc) ** 2, axis=0))
        ok = live & (en <= 1.0)
        steps += int(np.count_nonzero(ok))
        rejected += int(np.count_nonzero(live & ~ok))
        factor = np.where(ok, np.minimum(_MAX_FACTOR, _SAFETY * np.maximum(en, 1e-10) ** -0.2),
                          np.maximum(_MIN_FACTOR, _SAFETY * np.maximum(en, 1e-10) ** -0.2))
        h_next = h * factor
        if not np.any(ok):
            h = h_next
            continue
        # -- events of the runs whose step was accepted ---------------------------------
        stop = np.ones(R)  # step fraction each run is valid to (1, or its impact)
        newly = ok & ~exited & ((y_new[:3] * F.rail).sum(axis=0) >= F.rail_len)
        if np.any(newly):
            rr = np.nonzero(newly)[0]

            def rail_fn(st: Array, runs: Index) -> Array:
                return np.asarray((st[:3] * F.rail[:, runs]).sum(axis=0) - F.rail_len[runs])

            x, st = _locate(rail_fn, y, K, h, rr, rail_fn(y[:, rr], rr),
                            rail_fn(y_new[:, rr], rr))
            # The step ends at the rail exit (the force model changes form there).
            events["rail_exit"][rr] = pad + tf[rr] + x * h[rr]
            ev_states["rail_exit"][:, rr] = st
            stop[rr] = x
            y_new[:, rr] = st
            t_new[rr] = tf[rr] + x * h[rr]
            land = land & ~newly
        alt0, up0 = F.centre(y)
        alt1, up1 = F.centre(y_new)
        landing = ok & ~newly & (alt0 - F.h0 > 0) & (alt1 - F.h0 <= 0)
        if np.any(landing):
            rr = np.nonzero(landing)[0]

            def ground_fn(st: Array, runs: Index) -> Array:
                return np.asarray(F.centre(st, runs)[0] - F.h0[runs])

            x, st = _locate(ground_fn, y, K, h, rr, alt0[rr] - F.h0[rr], alt1[rr] - F.h0[rr])
            events["impact"][rr] = pad + tf[rr] + x * h[rr]
            ev_states["impact"][:, rr] = st
            stop[rr] = x
            y_new[:, rr] = st
            y_new[3:, rr] = 0.0  # on the ground: held, at rest
            t_new[rr] = tf[rr] + x * h[rr]
        vr0 = (up0 * y[3:]).sum(axis=0)
        vr1 = (up1 * y_new[3:]).sum(axis=0)
        top = ok & ~seen_apogee & (vr0 > 0) & (vr1 <= 0) & ~landing
        if np.any(top):
            rr = np.nonzero(top)[0]

            def vert_fn(st: Array, runs: Index) -> Array:
                return np.asarray((F.centre(st, runs)[1] * st[3:]).sum(axis=0))

            x, st = _locate(vert_fn, y, K, h, rr, vr0[rr], vr1[rr])
            events["apogee"][rr] = pad + tf[rr] + x * h[rr]
            ev_states["apogee"][:, rr] = st
            seen_apogee |= top
        # Atmosphere exit, from burnout on; at burnout itself when already above it.
        at_b = ok & ~seen_exit & (np.abs(t_new - t_b) < 1e-12) & (q_new <= q_exit)
        events["atmosphere_exit"][at_b] = pad + t_b
        ev_states["atmosphere_exit"][:, at_b] = y_new[:, at_b]
        seen_exit |= at_b
        leaving = (ok & ~seen_exit & (tf >= t_b - 1e-12) & (q0 > q_exit) & (q_new <= q_exit)
                   & ~landing)
        if np.any(leaving):
            rr = np.nonzero(leaving)[0]

            def q_fn(st: Array, runs: Index) -> Array:
                _, air, rho, _ = F.air(st, runs)
                return np.asarray(0.5 * rho * air**2 - q_exit)

            x, st = _locate(q_fn, y, K, h, rr, q0[rr] - q_exit, q_new[rr] - q_exit)
            events["atmosphere_exit"][rr] = pad + tf[rr] + x * h[rr]
            ev_states["atmosphere_exit"][:, rr] = st
            seen_exit |= leaving
        # -- samples inside the accepted steps -------------------------------------------
        k_end = np.where(ok, np.searchsorted(ts, t_new + 1e-12, side="right"), k_s)
        count = k_end - k_s
        if np.any(count):
            rr = np.repeat(all_runs, count)
            idx = np.concatenate([np.arange(a, b) for a, b in zip(k_s[count > 0],
                                                                  k_end[count > 0],
                                                                  strict=True)])
            th = np.clip((ts[idx] - tf[rr]) / h[rr], 0.0, 1.0)
            st = _dense(y, K, h, th, rr)
            past = th > stop[rr]  # after the run's impact: held there, at rest
            st[:, past] = y_new[:, rr[past]]
            samples[:, rr, idx] = st
            k_s = k_end
        flying = ok & ~landing
        if np.any(flying):
            rr = np.nonzero(flying)[0]
            max_mach[rr] = np.maximum(max_mach[rr], _step_max_mach(
                F, y, K, h, rr, mach0[rr], mach_new[rr]))
        live = live & ~landing & ~(ok & (t_new >= tf_max - 1e-12))
        exited = exited | newly
        y = np.where(ok, y_new, y)
        tf = np.where(ok, t_new, tf)
        f0 = np.where(ok, f_new, f0)
        q0 = np.where(ok, q_new, q0)
        mach0 = np.where(ok, mach_new, mach0)
        if np.any(newly | landing):  # the right-hand side switched at the step's end
            f0, mach0, q0 = F.rhs(tf, y, ~exited)
        h = h_next
    for r in range(R):  # past the end of the flight: held
        samples[:, r, k_s[r]:] = y[:, r, None]
    return BatchFlight(conds, pad + t_b, pad + tf, events, ev_states, ts + pad, samples, y,
                       max_mach, steps, rejected)


@dataclass(frozen=True)
class AirData:
    """Air data at sample states (shapes of the states' run and sample axes): altitude
    above MSL (m, spherical Earth), airspeed (m/s), Mach, dynamic pressure (Pa), density
    (kg/m^3)."""

    altitude_m: Array
    airspeed_m_s: Array
    mach: Array
    dynamic_pressure_pa: Array
    density_kg_m3: Array


def air_data(vehicle: LaunchVehicle, flight: BatchFlight, states: Array) -> AirData:
    """Air data of `states` (6, R, m) of the runs of `flight`."""
    F = _Batch(vehicle, flight.conditions)
    R, m = states.shape[1], states.shape[2]
    h, air, rho, a = F.air(states.reshape(6, R * m), np.repeat(np.arange(R), m))
    q = 0.5 * rho * air * air
    return AirData(*(v.reshape(R, m) for v in (h, air, air / a, q, rho)))


def geodetic(flight: BatchFlight, states: Array) -> tuple[Array, Array, Array]:
    """(latitude deg, longitude deg, altitude m MSL) of positions `states` (>= 3, R)
    through `sim.geodesy.enu_to_geodetic`, each run from its own site."""
    R = states.shape[1]
    lat, lon, alt = (np.empty(R) for _ in range(3))
    sites = [c.site for c in flight.conditions]
    for site in dict.fromkeys(sites):
        idx = np.array([k for k, s in enumerate(sites) if s == site])
        la, lo, al = enu_to_geodetic(site, states[0, idx], states[1, idx], states[2, idx])
        lat[idx], lon[idx], alt[idx] = la, lo, al
    return lat, lon, alt


def ground_range_m(flight: BatchFlight, states: Array) -> Array:
    """Distance (m) over the Earth's surface from each run's pad to the point below its
    position in `states` (>= 3, R): the great-circle arc on the integration's sphere, or
    the horizontal distance on a flat Earth."""
    x, y, z = states[0], states[1], states[2]
    if flight.conditions[0].earth == "flat":
        return np.asarray(np.hypot(x, y))
    r0 = np.array([c.site.earth_radius_m + c.site.altitude_m for c in flight.conditions])
    radius = np.array([c.site.earth_radius_m for c in flight.conditions])
    cz = z + r0
    return np.asarray(radius * np.arctan2(np.hypot(x, y), cz))

"""The trajectory sweep: each run flies its own trajectory, and its burnout window's
attitude is driven by that trajectory's f1 and f2 (issue 14).

A sweep is a trajectory sweep (`SweepSpec.trajectory`) when it varies a launch field
(`sim.flight_aero.LAUNCH_FIELDS`: launch elevation and azimuth, thrust scale, wind east
and north, rail length, site) or its scenario is a flight scenario. Per chunk:

1. every run's point-mass trajectory, pad to impact, at once (`sim.trajectory_batch`),
   with its states on the attitude tables' times (burnout + 0, 0.05, ... s);
2. the trajectory metrics (`TRAJECTORY_METRIC_NAMES`, below);
3. each run's f1, f2, jet damping and thrust on those times (`sim.flight_aero`'s
   formulas, `aero_coefficients`), interpolated as `sim.flight_aero.vehicle_with_aero`
   makes the model interpolate them (PCHIP, in log space and extrapolated exponentially for f1 and
   the aerodynamic damping), for all runs at once;
4. the burnout window's attitude by the fast path's integrator (`sweep.fast.
   integrate_angles`) on per-run coefficient tables (`RunTables`, a `CoefficientTables`),
   then the attitude metrics and the exo cone (`sweep.metrics.metrics_from_angles`).

Step 4's tables assemble the rigid model's matrices directly (the flight scenario is
rigid, with no perturbing moment); each chunk compares them with `build_model` of three
of its runs (AFFINE_RTOL, as the affine path checks itself) and otherwise, or for an
elastic or perturbed scenario, builds every run's model (`PerRunCoefficients`). The
fast path's plan (coarse step) comes from probe runs, the base and each varied field at
its distribution's 0.1 % and 99.9 % quantiles, computed once per sweep and process (kept
in the sweep's `ProbeCache`): a run's numbers do not depend on its chunk.

Trajectory metrics (run times count from the start of the pad hold, as in `burnout
simulate`; altitudes above mean sea level through `sim.geodesy`):
apogee_alt_m, apogee_time_s; max_mach (pad to impact); burnout_time_s, burnout_mach,
burnout_alt_m (the paper's motor burnout, the attitude model's t = 0);
atmosphere_exit_time_s (dynamic pressure below the vehicle's exit threshold);
vacuum_time_s (the attitude window's restoring and damping below 1e-4 of their burnout
values, `sim.coning.vacuum_time_s`; NaN if not within the window); impact_time_s,
impact_range_m (over the Earth's surface from the pad), impact_lat_deg, impact_lon_deg
(NaN when the flight does not land within the conditions' max_time_s).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from sim.coning import vacuum_time_s
from sim.errors import InputError
from sim.flight_aero import (
    LAUNCH_FIELDS,
    TrajectoryAero,
    aero_coefficients,
    launch_vehicle_of,
    positive_floor,
    table_times_s,
    vehicle_with_aero,
)
from sim.integrate import balance_ratio, gauss_times
from sim.launch import LaunchConditions, conditions_from
from sim.launch_vehicle import LaunchVehicle
from sim.model import AttitudeModel, Layout, build_model
from sim.pchip import Pchip
from sim.scenario import Scenario
from sim.trajectory_batch import BatchFlight, air_data, fly_batch, geodetic, ground_range_m
from sim.vehicle import Vehicle
from sweep.coefficients import CoefficientTables, NotReducibleError, PerRunCoefficients
from sweep.fast import (
    AFFINE_RTOL,
    PROBE_QUANTILE_Z,
    FastPlan,
    ProbeCache,
    integrate_angles,
    make_fast_plan,
)
from sweep.metrics import ConeInputs, RunMetrics, SweepResults, metrics_from_angles
from sweep.spec import Origins, SweepSpec, run_scenario

Array = NDArray[np.float64]

TRAJECTORY_METRIC_NAMES = (
    "apogee_alt_m", "apogee_time_s", "max_mach", "burnout_time_s", "burnout_mach",
    "burnout_alt_m", "atmosphere_exit_time_s", "vacuum_time_s", "impact_time_s",
    "impact_range_m", "impact_lat_deg", "impact_lon_deg")
ATTITUDE_RUNS_PER_BATCH = 128  # runs integrated together (the cone inputs: 3 x R x n floats)
# Runs per task of a trajectory sweep (`burnout sweep`'s default --chunk for it): the
# batched trajectory's cost per run falls with the runs flown together (its numpy calls
# are per step, not per run): 1024 runs a task were 1.3-1.4x faster than 256 (measured,
# docs/benchmarks.md, "Trajectory sweep").
TRAJECTORY_CHUNK_RUNS = 1024
HORIZON_MARGIN_S = 1.0  # tables past the window, as sim.flight_aero.trajectory_vehicle
# Shared by every run of a trajectory sweep: the batch integrator's time axis.
SHARED_LAUNCH_FIELDS = ("pad_hold_s",)


def wants_trajectory(base: Scenario, varied: Sequence[str]) -> bool:
    """Whether a sweep of `base` varying `varied` flies each run's trajectory."""
    return bool(base.flight) or any(f in LAUNCH_FIELDS for f in varied)


def check_trajectory_sweep(base: Scenario, varied: Sequence[str], origins: Origins) -> None:
    """InputError for what a trajectory sweep cannot vary (one line naming the flag)."""
    for f in varied:
        if f in SHARED_LAUNCH_FIELDS:
            raise InputError(f"{origins.vary}: field '{f}' is shared by every run of a "
                             "trajectory sweep (the runs fly on one time axis): set it in "
                             "the scenario")


def launch_conditions(sc: Scenario) -> LaunchConditions:
    """The run's launch conditions (its scenario's launch fields, checked there)."""
    return conditions_from({n: float(getattr(sc, n)) for n in LAUNCH_FIELDS})


# ---------------------------------------------------------------------------------------
# Per-run coefficient tables


@dataclass(frozen=True)
class _RunNodes:
    """Every run's balanced augmented matrix on a set of nodes, assembled on request from
    its stiffness, damping and gyroscopic coefficients (R, n)."""

    stiffness: Array
    damping: Array
    gyro: Array
    inertia: tuple[float, float, float]
    ratio: Array

    def get(self, lo: int, hi: int, out: Array) -> None:
        _, iyy, izz = self.inertia
        r = self.ratio
        k, c, g = self.stiffness[:, lo:hi], self.damping[:, lo:hi], self.gyro[:, lo:hi]
        out[...] = 0.0
        # The rigid rows of sim.model.AttitudeModel (pitch, yaw, their rates; constant).
        out[..., 0, 2] = r[0, 2]
        out[..., 1, 3] = r[1, 3]
        out[..., 2, 0] = -k / iyy * r[2, 0]
        out[..., 2, 2] = -c / iyy * r[2, 2]
        out[..., 2, 3] = -g / iyy * r[2, 3]
        out[..., 3, 1] = -k / izz * r[3, 1]
        out[..., 3, 3] = -c / izz * r[3, 3]
        out[..., 3, 2] = g / izz * r[3, 2]


@dataclass(frozen=True)
class RunTables:
    """The rigid, unperturbed model's coefficients of R runs from their own trajectory
    tables on the attitude times `tau_s` (m,): `stiffness`, `aero_damping` and
    `jet_damping` (R, m) as `sim.flight_aero.vehicle_with_aero` tabulates them (f1 and the
    aerodynamic damping floored at 1e-12 of their largest value), interpolated the same
    way (`sim.profiles.Profile`: PCHIP in log space, extrapolated exponentially; the jet
    damping PCHIP, zero after the table); the scenario scales per run (R,); the roll rate
    `roll_rate(t)` of a unit roll_rate_scale, times `roll_scale` (R,)."""

    tau_s: Array
    stiffness: Array
    aero_damping: Array
    jet_damping: Array
    restoring_scale: Array
    damping_scale: Array
    roll_scale: Array
    roll_rate: Any  # sim.profiles.Profile: the vehicle's roll-rate table
    ixx_kg_m2: float
    iyy_kg_m2: float
    izz_kg_m2: float

    def _exponential(self, v: Array, t: Array) -> Array:
        tau = self.tau_s
        log_v = np.log(v)
        inside = Pchip(tau, log_v.T)(
            np.clip(t, tau[0], tau[-1])).T
        slope = (log_v[:, -1] - log_v[:, -2]) / (tau[-1] - tau[-2])
        past = np.maximum(t - tau[-1], 0.0)
        return np.asarray(np.exp(inside + slope[:, None] * past[None, :]))

    def coefficients(self, t_s: Array) -> tuple[Array, Array, Array]:
        """Stiffness (N m/rad), damping (N m s/rad) and roll rate (rad/s), (R, n) each,
        as `sim.model.AttitudeModel.coefficients` gives them at the times `t_s`."""
        t = np.asarray(t_s, dtype=float)
        tau = self.tau_s
        k = self._exponential(self.stiffness, t)
        aero = self._exponential(self.aero_damping, t)
        jet = Pchip(tau, self.jet_damping.T)(
            np.clip(t, tau[0], tau[-1])).T
        jet = np.where(t[None, :] > tau[-1], 0.0, jet)
        ds = self.damping_scale[:, None]
        roll = self.roll_scale[:, None] * np.asarray(self.roll_rate(t))[None, :]
        return self.restoring_scale[:, None] * k, ds * aero + ds * jet, roll

    def on(self, t_s: Array, rows: NDArray[np.int64] | None = None) -> _RunNodes:
        if rows is not None and not np.array_equal(rows, np.arange(5)):
            raise NotReducibleError  # only the rigid model's full state
        k, c, p = self.coefficients(t_s)
        gyro = self.ixx_kg_m2 * p
        iyy, izz = self.iyy_kg_m2, self.izz_kg_m2
        M = np.zeros((5, 5))
        M[0, 2] = M[1, 3] = 1.0
        M[2, 0], M[3, 1] = np.max(np.abs(k)) / iyy, np.max(np.abs(k)) / izz
        M[2, 2], M[3, 3] = np.max(np.abs(c)) / iyy, np.max(np.abs(c)) / izz
        M[2, 3], M[3, 2] = np.max(np.abs(gyro)) / iyy, np.max(np.abs(gyro)) / izz
        return _RunNodes(k, c, gyro, (self.ixx_kg_m2, iyy, izz), balance_ratio(M))

    def subset(self, runs: Sequence[int]) -> RunTables:
        """The same tables for the runs `runs` only."""
        return dataclasses.replace(self, **{f: getattr(self, f)[list(runs)] for f in (
            "stiffness", "aero_damping", "jet_damping", "restoring_scale", "damping_scale",
            "roll_scale")})

    def matrices(self, t_s: Array) -> Array:
        """Every run's augmented matrices at `t_s`, unbalanced: (R, n, 5, 5)."""
        nodes = self.on(t_s)
        out = np.empty((self.stiffness.shape[0], np.size(t_s), 5, 5))
        nodes.get(0, np.size(t_s), out)
        return out / nodes.ratio


# ---------------------------------------------------------------------------------------
# The runs' trajectories and their tables


@dataclass(frozen=True)
class FlownRuns:
    """A batch of runs flown: their scenarios, the batch flight, the attitude tables'
    times `tau_s` and each run's derived coefficients (`sim.flight_aero.TrajectoryAero`
    fields as (R, m) arrays)."""

    scenarios: tuple[Scenario, ...]
    flight: BatchFlight
    tau_s: Array
    aero: TrajectoryAero

    def run_aero(self, r: int) -> TrajectoryAero:
        """Run r's coefficients as `sim.flight_aero.derive` returns them."""
        a = self.aero
        return TrajectoryAero(self.tau_s, a.mach[r], a.dynamic_pressure_pa[r],
                              a.stiffness_n_m_rad[r], a.aero_damping_n_m_s_rad[r],
                              a.jet_damping_n_m_s_rad[r], a.thrust_n[r])


def fly_runs(vehicle: Vehicle, lv: LaunchVehicle, scenarios: Sequence[Scenario],
             window_s: float) -> FlownRuns:
    """Fly `scenarios` together and derive their coefficients over `window_s` from burnout
    (plus HORIZON_MARGIN_S, as `sim.flight_aero.trajectory_vehicle` does)."""
    conds = [launch_conditions(sc) for sc in scenarios]
    tau = table_times_s(window_s + HORIZON_MARGIN_S)
    pad = conds[0].pad_hold_s
    bf = fly_batch(lv, conds, sample_times_s=pad + lv.burnout_s + tau)
    ad = air_data(lv, bf, bf.samples)
    tf = lv.burnout_s + tau
    scale = np.array([c.thrust_scale for c in conds])[:, None]
    k, mq, jet = aero_coefficients(vehicle, lv, ad.mach, ad.dynamic_pressure_pa,
                                   ad.density_kg_m3, ad.airspeed_m_s,
                                   np.broadcast_to(lv.mass_flow_kg_s(tf)[None, :], ad.mach.shape))
    aero = TrajectoryAero(tau, ad.mach, ad.dynamic_pressure_pa, positive_floor(k),
                          positive_floor(mq), jet, lv.thrust_n(tf)[None, :] * scale)
    return FlownRuns(tuple(scenarios), bf, tau, aero)


def trajectory_metrics(flown: FlownRuns, window_t_s: Array, stiffness: Array,
                       damping: Array) -> dict[str, Array]:
    """TRAJECTORY_METRIC_NAMES of the runs (see the module docstring); the attitude
    window's coefficients (R, n) on its times `window_t_s` give vacuum_time_s."""
    bf = flown.flight
    ev, st = bf.events, bf.event_states
    R = len(flown.scenarios)
    _, _, apo_alt = geodetic(bf, st["apogee"])
    _, _, b_alt = geodetic(bf, bf.samples[:, :, 0])
    i_lat, i_lon, _ = geodetic(bf, st["impact"])
    landed = np.isfinite(ev["impact"])
    t_vac = np.array([vacuum_time_s(window_t_s, stiffness[r], damping[r]) for r in range(R)])
    nan = np.full(R, math.nan)
    return {
        "apogee_alt_m": np.where(np.isfinite(ev["apogee"]), apo_alt, nan),
        "apogee_time_s": ev["apogee"],
        "max_mach": bf.max_mach,
        "burnout_time_s": np.full(R, bf.burnout_s),
        "burnout_mach": flown.aero.mach[:, 0],
        "burnout_alt_m": b_alt,
        "atmosphere_exit_time_s": ev["atmosphere_exit"],
        "vacuum_time_s": bf.burnout_s + t_vac,
        "impact_time_s": ev["impact"],
        "impact_range_m": np.where(landed, ground_range_m(bf, st["impact"]), nan),
        "impact_lat_deg": np.where(landed, i_lat, nan),
        "impact_lon_deg": np.where(landed, i_lon, nan),
    }


def _rigid_tables(flown: FlownRuns, vehicle: Vehicle) -> RunTables:
    sc = flown.scenarios
    a = flown.aero
    return RunTables(
        flown.tau_s, a.stiffness_n_m_rad, a.aero_damping_n_m_s_rad, a.jet_damping_n_m_s_rad,
        np.array([s.restoring_scale for s in sc]), np.array([s.damping_scale for s in sc]),
        np.array([s.roll_rate_scale for s in sc]), vehicle.roll_rate_rad_s,
        vehicle.ixx_kg_m2, vehicle.iyy_kg_m2, vehicle.izz_kg_m2)


def run_models(vehicle: Vehicle, flown: FlownRuns, runs: Sequence[int]) -> list[AttitudeModel]:
    """`build_model` of the runs `runs` with their own derived coefficients, as
    `sim.model.build_model` of a trajectory scenario makes them (without its flight)."""
    out = []
    for r in runs:
        sc = flown.scenarios[r]
        veh = vehicle_with_aero(vehicle, flown.run_aero(r))
        if sc.aero_source != "trajectory":
            veh = vehicle  # the reconstructed tables: the trajectory only for its metrics
        out.append(build_model(veh, dataclasses.replace(sc, aero_source="paper-reconstruction")))
    return out


def _tables_match(tables: RunTables, models: Sequence[AttitudeModel], runs: Sequence[int],
                  nodes_s: Array, x0: Array) -> bool:
    """Whether `tables` give `build_model`'s matrices and initial states for `runs`."""
    check = nodes_s[::8]
    mine = tables.subset(list(runs)).matrices(check)
    for j, (m, r) in enumerate(zip(models, runs, strict=True)):
        if m.layout != Layout() or m.elastic is not None or m.terms:
            return False
        X = m.augmented_matrices(check)
        size = np.max(np.abs(X), axis=0)
        x_ref = m.initial_state()
        if (np.any(np.abs(mine[j] - X) > AFFINE_RTOL * size)
                or np.any(np.abs(x0[r] - x_ref) > AFFINE_RTOL * np.max(np.abs(x_ref)))):
            return False
    return True


def _initial_states(scenarios: Sequence[Scenario]) -> Array:
    lay = Layout()
    x = np.zeros((len(scenarios), lay.dim))
    for k, sc in enumerate(scenarios):
        x[k, lay.pitch], x[k, lay.yaw] = sc.pitch_rad, sc.yaw_rad
        x[k, lay.pitch_rate], x[k, lay.yaw_rate] = sc.pitch_rate_rad_s, sc.yaw_rate_rad_s
    return x


# ---------------------------------------------------------------------------------------
# The sweep's plan (once per sweep and process) and a chunk


@dataclass(frozen=True)
class _TrajectorySetup:
    """What a trajectory sweep shares between its chunks (kept in the ProbeCache)."""

    key: str
    vehicle: Vehicle
    launch_vehicle: LaunchVehicle
    plan: FastPlan


def _probe_scenarios(spec: SweepSpec) -> list[Scenario]:
    """The base and each float field at its 0.1 % and 99.9 % quantiles (when valid)."""
    out = [spec.base]
    for v in spec.varies:
        if v.kind != "float":
            continue
        for z in (-PROBE_QUANTILE_Z, PROBE_QUANTILE_Z):
            # Outside the field's range: skipped (the sweep's own draws are checked).
            with contextlib.suppress(InputError):
                out.append(spec.base.with_overrides({v.field: float(v.from_normal(z))}))
    return out


def _setup(spec: SweepSpec, vehicle: Vehicle, cache: ProbeCache) -> _TrajectorySetup:
    key = "trajectory:" + json.dumps(spec.definition(), sort_keys=True, default=str)
    found = cache.get(key, vehicle)
    if isinstance(found, _TrajectorySetup):
        return found
    lv = launch_vehicle_of(vehicle)
    duration, rate = spec.base.duration_s, spec.base.rate_hz
    n = round(duration * rate)
    nodes = gauss_times(np.arange(n) / rate, np.full(n, 1.0 / rate))
    probes = _probe_scenarios(spec)
    flown = fly_runs(vehicle, lv, probes, duration)
    models = run_models(vehicle, flown, range(len(probes)))
    models = [m for m in models if m.layout == models[0].layout]
    plan = make_fast_plan(models[0].layout, duration, rate,
                          [m.augmented_matrices(nodes) for m in models])
    setup = _TrajectorySetup(key, vehicle, lv, plan)
    # The cache holds the last sweep's setup, whichever path made it (its key says which).
    cache.put(cast(Any, setup))
    return setup


def _integrate(plan: FastPlan, x0: Array, coeffs: CoefficientTables,
               layout: Layout) -> tuple[Array, Array, Array, Array]:
    try:
        return integrate_angles(plan, x0, coeffs, layout)
    except NotReducibleError:  # a run's rigid rows read the modes on a coarse node
        full = dataclasses.replace(plan, split=plan.n_samples, coarse=1)
        return integrate_angles(full, x0, coeffs, layout)


def attitude_metrics(spec: SweepSpec, vehicle: Vehicle, flown: FlownRuns, plan: FastPlan,
                     ) -> tuple[list[RunMetrics], Array, Array, Array]:
    """The burnout-window metrics of the runs of `flown` on the fast path, and their
    stiffness and damping (R, n+1) on the output times (R,)."""
    duration, rate = spec.base.duration_s, spec.base.rate_hz
    n = round(duration * rate)
    t = cast(Array, np.arange(n + 1) * (1.0 / rate))
    nodes = gauss_times(t[:-1], np.full(n, 1.0 / rate))
    R = len(flown.scenarios)
    tables = _rigid_tables(flown, vehicle)
    x0 = _initial_states(flown.scenarios)
    probe = sorted({0, R // 2, R - 1})
    checked = run_models(vehicle, flown, probe)
    vectorised = _tables_match(tables, checked, probe, nodes, x0)
    metrics: list[RunMetrics] = []
    stiff = np.empty((R, n + 1))
    damp = np.empty((R, n + 1))
    for a in range(0, R, ATTITUDE_RUNS_PER_BATCH):
        part = list(range(a, min(R, a + ATTITUDE_RUNS_PER_BATCH)))
        if vectorised:
            sub = tables.subset(part)
            pitch, yaw, wp, wy = _integrate(plan, x0[part], sub, Layout())
            k, c, p = sub.coefficients(t)
        else:  # every run's own model: any scenario (elastic, perturbing moments)
            mods = run_models(vehicle, flown, part)
            if any(m.layout != mods[0].layout for m in mods):
                raise InputError(f"{spec.origins.vary}: a trajectory sweep's runs must "
                                 "share one state layout (rigid, n_modes)")
            pitch, yaw, wp, wy = _integrate(plan, np.stack([m.initial_state() for m in mods]),
                                            PerRunCoefficients(tuple(mods)), mods[0].layout)
            cs = [m.coefficients(t) for m in mods]
            k, c, p = (np.stack([getattr(x, f) for x in cs]) for f in (
                "stiffness_n_m_rad", "damping_n_m_s_rad", "roll_rate_rad_s"))
        cone = ConeInputs(p, k, c, vehicle.ixx_kg_m2, vehicle.iyy_kg_m2)
        metrics += metrics_from_angles(t, pitch, yaw, rates_rad_s=(wp, wy), cone=cone)
        stiff[part], damp[part] = k, c
    return metrics, t, stiff, damp


def trajectory_chunk(spec: SweepSpec, vehicle: Vehicle, indices: NDArray[np.int64],
                     cache: ProbeCache | None = None) -> SweepResults:
    """The runs `indices` of the trajectory sweep `spec`: their trajectories together,
    then their burnout windows; attitude and trajectory metrics (`sweep.chunk.run_chunk`
    calls this for a trajectory sweep)."""
    setup = _setup(spec, vehicle, ProbeCache() if cache is None else cache)
    scenarios = [run_scenario(spec, int(i)) for i in indices]
    try:
        flown = fly_runs(vehicle, setup.launch_vehicle, scenarios, spec.base.duration_s)
    except ValueError as exc:  # what the batch integrator cannot do per run
        raise InputError(f"{spec.origins.vary}: {exc}") from None
    metrics, t, stiff, damp = attitude_metrics(spec, vehicle, flown, setup.plan)
    extra = trajectory_metrics(flown, t, stiff, damp)
    params = {v.field: np.array([float(getattr(sc, v.field)) for sc in scenarios])
              for v in spec.varies}
    return SweepResults.from_runs(np.asarray(indices, dtype=np.int64), params, metrics, extra)


def summary_lines(results: SweepResults) -> list[str]:
    """Percentiles of the trajectory metrics, for the command line's summary."""
    lines = ["trajectory (p5, median, p95):"]
    units = {"apogee_alt_m": ("apogee", 1e-3, "km"), "apogee_time_s": ("apogee time", 1, "s"),
             "max_mach": ("max Mach", 1, ""), "burnout_mach": ("burnout Mach", 1, ""),
             "burnout_alt_m": ("burnout altitude", 1e-3, "km"),
             "atmosphere_exit_time_s": ("atmosphere exit", 1, "s"),
             "vacuum_time_s": ("vacuum", 1, "s"),
             "impact_range_m": ("impact range", 1e-3, "km")}
    for name, (label, f, unit) in units.items():
        v = results.extra.get(name)
        if v is None or not np.any(np.isfinite(v)):
            continue
        p = np.nanpercentile(v * f, [5, 50, 95])
        lines.append(f"  {label:<17} {p[0]:.4g}, {p[1]:.4g}, {p[2]:.4g} {unit}".rstrip())
    return lines

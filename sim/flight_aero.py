"""f1 and f2 from the point-mass trajectory: the paper's way, instead of reconstructed tables.

From the trajectory's dynamic pressure q, air density rho, speed V and Mach after
motor burnout (attitude time tau = 0 at the start of the tailoff):

- restoring stiffness (-57.3 f1): k = q S d |C_m_alpha(Mach)|, S and d the burnout
  vehicle's reference area and diameter. Eq. (5)'s thrust term T (u_T - u'_T l1)
  acts through the elastic deflection at the tail, so a rigid body has none: the
  elastic model (sim.elastic) adds it from the same thrust, as with the tables.
- aerodynamic damping, Eq. (7) as printed: M_q = 1/2 C_mq(Mach) rho S l^2 V, with l
  the vehicle file's damping reference length;
- jet damping: mdot l1^2 (the textbook form of Eq. 8, l1 the mass center to nozzle
  exit), with the trajectory's mass flow through the tailoff;
- thrust: the trajectory's.

Every coefficient comes from the vehicle file with its source; nothing here is scaled
to the paper's 2.5 Hz (docs/paper-comparison.md reports what comes out).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.launch import conditions_from
from sim.launch_vehicle import LaunchVehicle, parse_launch_vehicle
from sim.profiles import Profile
from sim.trajectory import Trajectory, fly
from sim.vehicle import Vehicle

Array = NDArray[np.float64]

TABLE_STEP_S = 0.05  # attitude-time spacing of the derived tables (PCHIP in between)
LAUNCH_FIELDS = ("launch_elevation_deg", "launch_azimuth_deg", "site_latitude_deg",
                 "site_longitude_deg", "site_altitude_m", "rail_length_m", "pad_hold_s",
                 "thrust_scale", "wind_east_m_s", "wind_north_m_s")


@dataclass(frozen=True)
class TrajectoryAero:
    """The derived coefficients on attitude times `tau_s` (s from burnout). SI units:
    stiffness N m/rad, damping N m s/rad, thrust N, dynamic pressure Pa."""

    tau_s: Array
    mach: Array
    dynamic_pressure_pa: Array
    stiffness_n_m_rad: Array
    aero_damping_n_m_s_rad: Array
    jet_damping_n_m_s_rad: Array
    thrust_n: Array

    def until(self, tau_s: float) -> TrajectoryAero:
        """The tables up to the first point at or after `tau_s` (at least two points)."""
        n = max(2, int(np.searchsorted(self.tau_s, tau_s - 1e-9)) + 1)
        return TrajectoryAero(*(np.asarray(getattr(self, f.name))[:n]
                                for f in dataclasses.fields(self)))


def launch_vehicle_of(vehicle: Vehicle) -> LaunchVehicle:
    """The ``[flight]`` section of the vehicle's file (InputError if it has none)."""
    return parse_launch_vehicle(vehicle.raw, vehicle.source_file, name=vehicle.name,
                                length_m=vehicle.length_m,
                                cg_from_nose_m=vehicle.cg_from_nose_m)


def fly_scenario(vehicle: Vehicle, scenario: object) -> Trajectory:
    """The trajectory of `vehicle` with the launch fields of `scenario` (a Scenario)."""
    values = {n: float(getattr(scenario, n)) for n in LAUNCH_FIELDS}
    return fly(launch_vehicle_of(vehicle), conditions_from(values))


def derive(vehicle: Vehicle, trajectory: Trajectory, horizon_s: float, *,
           step_s: float = TABLE_STEP_S) -> TrajectoryAero:
    """Coefficients from burnout to `horizon_s` after it (or the end of the flight), every
    `step_s` of attitude time."""
    lv = trajectory.vehicle
    t_b = trajectory.burnout_s
    span = min(horizon_s, trajectory.end_s - t_b - step_s)
    tau = table_times_s(span, step_s)
    tr = trajectory.sample(t_b + tau)
    tf = t_b + tau - trajectory.conditions.pad_hold_s
    k, mq, jet = aero_coefficients(vehicle, lv, tr.mach, tr.dynamic_pressure_pa,
                                   tr.density_kg_m3, tr.airspeed_m_s,
                                   lv.mass_flow_kg_s(tf))
    return TrajectoryAero(tau, tr.mach, tr.dynamic_pressure_pa, k, mq, jet, tr.thrust_n)


def table_times_s(span_s: float, step_s: float = TABLE_STEP_S) -> Array:
    """Attitude times (s from burnout) of the derived tables over `span_s`, every `step_s`."""
    return np.arange(0.0, max(span_s, 2 * step_s) + 0.5 * step_s, step_s)


def aero_coefficients(vehicle: Vehicle, lv: LaunchVehicle, mach: Array, q_pa: Array,
                      density_kg_m3: Array, airspeed_m_s: Array,
                      mass_flow_kg_s: Array) -> tuple[Array, Array, Array]:
    """Restoring stiffness (N m/rad), aerodynamic and jet damping (N m s/rad) from the
    air data along a trajectory (arrays of one shape; the module docstring's formulas)."""
    k = q_pa * vehicle.reference_area_m2 * vehicle.diameter_m * lv.cm_alpha_per_rad(mach)
    mq = 0.5 * lv.cmq_per_rad(mach) * density_kg_m3 * vehicle.reference_area_m2 \
        * lv.damping_reference_length_m**2 * airspeed_m_s
    return k, mq, mass_flow_kg_s * vehicle.nozzle_arm_m**2


def _positive(v: Array) -> tuple[float, ...]:
    return tuple(positive_floor(v))


def positive_floor(v: Array) -> Array:
    """`v` (..., n) floored at 1e-12 of its largest value along the last axis: exponential
    profiles need one sign, and after the vehicle lands q is zero."""
    top = np.maximum(np.max(v, axis=-1, keepdims=True), 1e-300)
    return np.maximum(v, 1e-12 * top)


def trajectory_vehicle(vehicle: Vehicle, scenario: object) -> Vehicle:
    """`vehicle` with f1, f2 and the thrust derived from the scenario's trajectory."""
    horizon = float(getattr(scenario, "duration_s", 6.0)) + 1.0
    if getattr(scenario, "flight", False):
        horizon = 1e9  # a whole flight: to the end of the trajectory
    return with_trajectory_aero(vehicle, fly_scenario(vehicle, scenario), horizon)


def with_trajectory_aero(vehicle: Vehicle, trajectory: Trajectory, horizon_s: float) -> Vehicle:
    """`vehicle` with f1, f2 and the thrust of `trajectory`, `horizon_s` past burnout."""
    return vehicle_with_aero(vehicle, derive(vehicle, trajectory, horizon_s))


def vehicle_with_aero(vehicle: Vehicle, a: TrajectoryAero) -> Vehicle:
    """`vehicle` with the tables of `a` as its f1, f2 and thrust (past the last point
    the restoring and damping curves continue their exponential decay, the jet damping
    and the thrust are zero). The sweep derives the tables of many trajectories at once
    (`sweep.trajectory`)."""
    tau = tuple(a.tau_s)
    return dataclasses.replace(
        vehicle,
        restoring_n_m_rad=Profile(tau, _positive(a.stiffness_n_m_rad), "exponential"),
        aero_damping_n_m_s_rad=Profile(tau, _positive(a.aero_damping_n_m_s_rad),
                                       "exponential"),
        jet_damping_n_m_s_rad=Profile(tau, tuple(a.jet_damping_n_m_s_rad), "zero"),
        thrust_n=Profile(tau, tuple(a.thrust_n), "zero"),
        sources={**vehicle.sources, "aero_source": "trajectory (sim.flight_aero)"},
    )

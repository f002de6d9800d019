"""A whole flight, pad to impact: the trajectory for the path, the paper's attitude model
from motor burnout on.

Run time t_s counts from the start of the pad hold. The samples lie on the grid of
the attitude model, which starts at burnout (t_b, its t = 0): t_k = t_b + k / rate,
so the first sample is within one sample period after the start of the pad hold.

Before burnout the body axis is the trajectory's (the rail, then the air-relative
velocity: the point-mass assumption), the aeroballistic angles and rates are zero, and
the vehicle spins as the vehicle file's ``flight.spin_rate_rad_s`` says; the
accelerometer sees the trajectory's specific force (1 g on the pad, the boost along the
axis, the drag deceleration of the coast and the staging step). From burnout on, the
attitude model (sim.model) gives the angles and rates; the axial specific force is
still the trajectory's (it knows the drag and thrust at every altitude), the lateral
one the model's. The model's angles are to the line of flight; it neglects the
turning of the flight path, which is small in the paper's window but not over the
whole flight (after apogee the model keeps the axis on the line of flight).

The aeroballistic frame here: x along the body axis, y = up x axis (horizontal, to the
left of the flight direction), z = x cross y (in the vertical plane, on the upper side).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.flight_aero import fly_scenario, with_trajectory_aero
from sim.integrate import integrate, substeps_for
from sim.model import ElasticCoupling, Observation, build_model
from sim.scenario import Scenario
from sim.trajectory import FlightTrack, Trajectory
from sim.vehicle import Vehicle

Array = NDArray[np.float64]

RIGID_MAX_STEP_S = 0.01  # rigid attitude: 40+ steps per period up to 2.5 Hz


@dataclass(frozen=True)
class FlightRun:
    """A whole flight: `observation` (attitude and the instruments' inputs) and `track`
    (the trajectory) on the same run times; `burnout_s` is where the attitude model
    starts (run time)."""

    scenario: Scenario
    trajectory: Trajectory
    observation: Observation
    track: FlightTrack
    burnout_s: float

    def columns(self) -> dict[str, Array]:
        """Attitude columns then trajectory columns, as `burnout simulate` writes them."""
        return {**self.observation.columns(), **self.track.columns()}


def lateral_axes(track: FlightTrack) -> tuple[Array, Array, Array]:
    """(x, y, z) unit vectors (n, 3) ENU of the aeroballistic frame along the track."""
    x = np.column_stack([track.axis_east, track.axis_north, track.axis_up])
    up = np.array([0.0, 0.0, 1.0])
    y = np.cross(up, x)
    norm = np.linalg.norm(y, axis=1)
    # Straight up the horizontal side axis is undefined: take north's left (west).
    y = np.where(norm[:, None] > 1e-9, y / np.where(norm > 1e-9, norm, 1.0)[:, None],
                 np.array([-1.0, 0.0, 0.0]))
    return x, y, np.cross(x, y)


def _boost_observation(track: FlightTrack, spin: Array, roll0: float,
                       dt_s: float) -> Observation:
    n = len(track)
    zero = np.zeros(n)
    roll = roll0 + np.concatenate([[0.0], np.cumsum(0.5 * (spin[1:] + spin[:-1]) * dt_s)])
    x, y, z = lateral_axes(track)
    f = np.column_stack([track.specific_force_east_m_s2, track.specific_force_north_m_s2,
                         track.specific_force_up_m_s2])
    values = dict.fromkeys(Observation.names(), zero)
    values.update(
        t_s=track.t_s, roll_rate_rad_s=spin, roll_accel_rad_s2=np.gradient(spin, dt_s)
        if n > 1 else zero, roll_angle_rad=roll, body_rate_x_rad_s=spin,
        specific_force_x_m_s2=np.sum(f * x, axis=1),
        specific_force_y_m_s2=np.sum(f * y, axis=1),
        specific_force_z_m_s2=np.sum(f * z, axis=1))
    return Observation(**values)


def simulate_flight(scenario: Scenario, vehicle: Vehicle,
                    elastic: ElasticCoupling | None = None) -> FlightRun:
    """Fly `scenario` (its launch fields) from the pad for `duration_s` or to impact."""
    traj = fly_scenario(vehicle, scenario)
    dt = 1.0 / scenario.rate_hz
    t_b = traj.burnout_s
    t_end = min(scenario.duration_s, traj.end_s)
    n_pre = math.floor(t_b / dt + 1e-9)
    n_post = max(0, round((t_end - t_b) / dt))
    track = traj.sample(t_b + dt * np.arange(-n_pre, n_post + 1))
    pre = track.part(slice(0, n_pre))
    spin = np.where(pre.t_s < (traj.event_time("liftoff") or 0.0), 0.0,
                    traj.vehicle.spin_rate_rad_s(pre.t_s - scenario.pad_hold_s))
    parts: list[Observation] = []
    roll_b = scenario.roll_angle_rad
    if n_pre:
        boost = _boost_observation(pre, spin, scenario.roll_angle_rad, dt)
        parts.append(boost)
        # The attitude model's roll angle continues the boost's spin.
        roll_b = float(boost.roll_angle_rad[-1]) + float(spin[-1]) * dt
    if n_post:
        sc = dataclasses.replace(scenario, duration_s=n_post * dt,
                                 roll_angle_rad=math.remainder(roll_b, 2.0 * math.pi))
        model_vehicle = vehicle
        if sc.aero_source == "trajectory":
            # f1, f2 from the trajectory already flown here; the model then takes them
            # from the vehicle as it takes the tables (no second flight).
            model_vehicle = with_trajectory_aero(vehicle, traj, 1e9)
            sc = dataclasses.replace(sc, aero_source="paper-reconstruction")
        model = build_model(model_vehicle, sc, elastic)
        sub = substeps_for(dt, RIGID_MAX_STEP_S) if model.elastic is None else None
        post = integrate(model, sc.duration_s, sc.rate_hz, substeps=sub).observation
        axial = track.part(slice(n_pre, None)).axial_specific_force_m_s2
        parts.append(dataclasses.replace(post, t_s=t_b + post.t_s,
                                         specific_force_x_m_s2=axial))
    obs = Observation(**{n: np.concatenate([np.asarray(getattr(o, n)) for o in parts])
                         for n in Observation.names()})
    if not n_post:  # the run ends before burnout: no sample at t_b
        track = pre
    return FlightRun(scenario, traj, obs, track, t_b)


def flight_summary(run: FlightRun) -> str:
    """Two lines for the command line: the events and the flight's extremes."""
    tr, tk = run.trajectory, run.track
    names = ("liftoff", "burnout", "atmosphere_exit", "apogee", "impact")
    end = float(tk.t_s[-1])
    times = ", ".join(f"{n} {t:.2f} s" for n in names
                      if (t := tr.event_time(n)) is not None and t <= end + 1e-9)
    i_b = int(np.searchsorted(tk.t_s, run.burnout_s))
    i_b = min(i_b, len(tk) - 1)
    t_ap = tr.event_time("apogee")
    top = (f"apogee {tr.sample([t_ap]).alt_msl_m[0] / 1e3:.2f} km MSL" if t_ap is not None
           else f"highest {np.max(tk.alt_msl_m) / 1e3:.2f} km MSL (no apogee yet)")
    return (f"flight events: {times}\n"
            f"burnout at {tk.alt_msl_m[i_b] / 1e3:.2f} km, Mach {tk.mach[i_b]:.2f}; "
            f"max Mach {np.max(tk.mach):.2f} (in the run); {top}")

"""A whole flight, pad to impact: the trajectory for the path, the paper's attitude model
from motor burnout on, the torque-free body out of the atmosphere.

Run time t_s counts from the start of the pad hold. The samples lie on the grid of
the attitude model, which starts at burnout (t_b, its t = 0): t_k = t_b + k / rate,
so the first sample is within one sample period after the start of the pad hold.

The attitude is the rotation R(t) of the body in the launch site's east-north-up frame
(inertial: the Earth of sim.trajectory does not rotate), in three stages:

1. Boost (before burnout): the body axis is the trajectory's (the rail, then the
   air-relative velocity: the point-mass assumption) and the vehicle spins as the
   vehicle file's ``flight.spin_rate_rad_s`` says. The gyro sees the spin plus the
   turning of the axis (the gravity turn), the accelerometer the trajectory's specific
   force (1 g on the pad, the boost along the axis, the staging step).
2. In the atmosphere (burnout to vacuum): the paper's linear model (sim.model) gives the
   angles of the body to the flight path, i.e. the angle of attack, in the flight-path
   frame F(t) that turns with the air-relative velocity; R = F(t) E(angles). Like the
   paper, the model neglects the flight path's turning in its equations (the yaw of
   repose Ixx p |w_path| / k it would add grows from 4e-5 deg at burnout to 0.45 deg at
   the hand-over for nitehawk9, docs/flight.md); the gyro still sees the body's
   inertial rate, the model's rates plus F's. The axial specific force is the
   trajectory's, the lateral one the model's.
3. Out of the atmosphere (from sim.coning's vacuum, restoring and damping below 1e-4 of
   their burnout values, on the ascent): no moment acts, and the rigid body moves in
   the closed form of sim.torque_free from the stage-2 state at the hand-over: the axis
   stays on its cone about the inertially fixed angular momentum while the flight path
   turns over, so the angle of attack grows to about the flight-path angle at apogee
   and to nearly 180 deg (tail first) on the way down. Re-entry aerodynamics are not
   modelled: the linear model does not hold at those angles, and the emulator applies
   no aerodynamic moment after the hand-over (the body does not weathercock, tumble or
   re-align); the accelerometer sees the trajectory's zero-angle-of-attack drag
   resolved in the body axes. Where the closed form does not apply (elastic modes,
   Iyy != Izz, a roll rate that still changes, or moments that persist in vacuum such
   as a bent payload) the linear model is integrated on, with the reference frame
   frozen at the hand-over.

The Observation's pitch, yaw and roll angles are the ZYX Euler angles of the body in
F(t) (the paper's r2, r3 and roll angle in stage 2), so the wire's attitude, built
from them (telemetry.attitude), is the body's attitude to the flight path; the body
rates are inertial rates in the rolling body frame.

The flight-path frame F: x along the air-relative velocity (the rail before rail exit),
y = up x x (horizontal, to the left of the flight direction), z = x cross y.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from sim.coning import predict_vacuum_s, vacuum_time_s
from sim.flight_aero import derive, fly_scenario, vehicle_with_aero, with_trajectory_aero
from sim.integrate import integrate, substeps_for
from sim.model import AttitudeModel, ElasticCoupling, Observation, build_model
from sim.scenario import Scenario
from sim.torque_free import TorqueFree, zyx_angles, zyx_matrix
from sim.trajectory import FlightTrack, Trajectory
from sim.vehicle import Vehicle

Array = NDArray[np.float64]

RIGID_MAX_STEP_S = 0.01  # rigid attitude: 40+ steps per period up to 2.5 Hz
TABLE_MARGIN_S = 1.0  # the derived f1, f2 tables run this far past the vacuum hand-over
CONSTANT_TOLERANCE = 1e-9  # "constant roll rate", "no moment": relative to the values
MAX_PATH_RATE_RAD_S = 1.0  # the gravity turn is far slower (0.03 rad/s off the rail)


@dataclass(frozen=True)
class FlightSolution:
    """A whole flight: `observation` (attitude and the instruments' inputs) and `track`
    (the trajectory) on the same run times; `burnout_s` is where the attitude model
    starts and `vacuum_s` where the torque-free stage takes over (run times, s; None
    when the run does not get there); `body_axes_enu` (n, 3, 3): rows the body x, y, z
    axes in the site's ENU frame; `closed_form` whether the vacuum stage is the closed
    form (else the linear model integrated on)."""

    scenario: Scenario
    trajectory: Trajectory
    observation: Observation
    track: FlightTrack
    burnout_s: float
    body_axes_enu: Array
    vacuum_s: float | None = None
    closed_form: bool = False

    def angle_of_attack_deg(self) -> Array:
        """Angle between the body axis and the air-relative velocity (the trajectory's
        axis after rail exit), deg, at every sample."""
        u = np.column_stack([self.track.axis_east, self.track.axis_north, self.track.axis_up])
        c = np.sum(self.body_axes_enu[:, 0, :] * u, axis=1)
        return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))

    def columns(self) -> dict[str, Array]:
        """Attitude columns, trajectory columns, then the body axis (ENU) and the angle
        of attack, as `burnout simulate` writes them."""
        x = self.body_axes_enu[:, 0, :]
        return {**self.observation.columns(), **self.track.columns(),
                "body_axis_east": x[:, 0], "body_axis_north": x[:, 1],
                "body_axis_up": x[:, 2], "angle_of_attack_deg": self.angle_of_attack_deg()}


def lateral_axes(track: FlightTrack) -> tuple[Array, Array, Array]:
    """(x, y, z) unit vectors (n, 3) ENU of the flight-path frame along the track."""
    x = np.column_stack([track.axis_east, track.axis_north, track.axis_up])
    up = np.array([0.0, 0.0, 1.0])
    y = np.cross(up, x)
    norm = np.linalg.norm(y, axis=1)
    # Straight up the horizontal side axis is undefined: take north's left (west).
    y = np.where(norm[:, None] > 1e-9, y / np.where(norm > 1e-9, norm, 1.0)[:, None],
                 np.array([-1.0, 0.0, 0.0]))
    return x, y, np.cross(x, y)


def path_frame(track: FlightTrack) -> Array:
    """The flight-path frame as rotations (n, 3, 3): columns x, y, z in ENU."""
    return np.stack(lateral_axes(track), axis=2)


def frame_rates(F: Array, t_s: Array) -> Array:
    """Angular velocity (n, 3) rad/s of the frames F (n, 3, 3) in their own axes, from
    finite differences in time. Where the axis jumps between two samples (faster than
    `MAX_PATH_RATE_RAD_S`: a wind turns the point mass's axis at rail exit at once, the
    trajectory's axis falls back to the rail at impact) the two samples get no rate."""
    out = np.zeros((t_s.size, 3))
    if t_s.size < 2:
        return out
    d = np.gradient(F, t_s, axis=0)
    x, y, z = F[:, :, 0], F[:, :, 1], F[:, :, 2]
    out[:, 0] = np.sum(d[:, :, 1] * z, axis=1)
    out[:, 1] = np.sum(d[:, :, 2] * x, axis=1)
    out[:, 2] = np.sum(d[:, :, 0] * y, axis=1)
    step = np.arccos(np.clip(np.sum(x[1:] * x[:-1], axis=1), -1.0, 1.0)) / np.diff(t_s)
    jump = np.nonzero(step > MAX_PATH_RATE_RAD_S)[0]
    out[jump] = 0.0
    out[jump + 1] = 0.0
    return out


def _to_nonrolling(roll: Array, y: Array, z: Array) -> tuple[Array, Array]:
    """Body-frame (y, z) components back to the non-rolling frame (the inverse of
    sim.instruments' rotation by the roll angle)."""
    c, s = np.cos(roll), np.sin(roll)
    return y * c - z * s, y * s + z * c


def _boost_observation(track: FlightTrack, spin: Array, roll0: float,
                       dt_s: float) -> tuple[Observation, Array]:
    n = len(track)
    zero = np.zeros(n)
    roll = roll0 + np.concatenate([[0.0], np.cumsum(0.5 * (spin[1:] + spin[:-1]) * dt_s)])
    F = path_frame(track)
    wf = frame_rates(F, track.t_s)  # zero on the rail: the axis does not turn there
    R = F @ zyx_matrix(roll, zero, zero)
    # The body's inertial rate: the spin plus the path frame's rate, in the body.
    wb = np.einsum("nji,nj->ni", zyx_matrix(roll, zero, zero), wf)
    wb[:, 0] += spin
    f = np.column_stack([track.specific_force_east_m_s2, track.specific_force_north_m_s2,
                         track.specific_force_up_m_s2])
    fb = np.einsum("nji,nj->ni", R, f)
    fy, fz = _to_nonrolling(roll, fb[:, 1], fb[:, 2])
    values = dict.fromkeys(Observation.names(), zero)
    values.update(
        t_s=track.t_s, roll_rate_rad_s=spin, roll_accel_rad_s2=np.gradient(spin, dt_s)
        if n > 1 else zero, roll_angle_rad=roll, body_rate_x_rad_s=wb[:, 0],
        body_rate_y_rad_s=wb[:, 1], body_rate_z_rad_s=wb[:, 2],
        specific_force_x_m_s2=fb[:, 0], specific_force_y_m_s2=fy, specific_force_z_m_s2=fz)
    return Observation(**values), R


def _free_observation(t: Array, F: Array, R: Array, wb: Array, ab: Array, fb: Array,
                      roll_before: float, yaw_before: float) -> Observation:
    """An Observation from the body's attitude R, body rates wb, their derivative ab and
    the body-frame specific force fb (all (n, ...)), angles relative to the path frames
    F; the roll and yaw angles continued from the previous sample's without 2 pi jumps
    (tail first the yaw angle is near +-pi)."""
    roll, pitch, yaw = zyx_angles(np.transpose(F, (0, 2, 1)) @ R)
    roll = np.unwrap(np.concatenate([[roll_before], roll]))[1:]
    yaw = np.unwrap(np.concatenate([[yaw_before], yaw]))[1:]
    p = wb[:, 0]
    w2, w3 = _to_nonrolling(roll, wb[:, 1], wb[:, 2])
    # sim.instruments.body_angular_accel adds p x w to these: take it out here.
    a2, a3 = _to_nonrolling(roll, ab[:, 1] - p * wb[:, 2], ab[:, 2] + p * wb[:, 1])
    fy, fz = _to_nonrolling(roll, fb[:, 1], fb[:, 2])
    zero = np.zeros(t.size)
    values = dict.fromkeys(Observation.names(), zero)
    aoa = np.degrees(np.arccos(np.clip(np.sum(R[:, :, 0] * F[:, :, 0], axis=1), -1.0, 1.0)))
    values.update(
        t_s=t, pitch_rad=pitch, yaw_rad=yaw, pitch_rate_rad_s=w2, yaw_rate_rad_s=w3,
        pitch_accel_rad_s2=a2, yaw_accel_rad_s2=a3, roll_rate_rad_s=p,
        roll_accel_rad_s2=ab[:, 0], roll_angle_rad=roll, total_angle_deg=aoa,
        body_rate_x_rad_s=wb[:, 0], body_rate_y_rad_s=wb[:, 1], body_rate_z_rad_s=wb[:, 2],
        specific_force_x_m_s2=fb[:, 0], specific_force_y_m_s2=fy, specific_force_z_m_s2=fz)
    return Observation(**values)


def _model_vehicle(vehicle: Vehicle, sc: Scenario, traj: Trajectory, ascent_s: float
                   ) -> tuple[Vehicle, Scenario]:
    """The vehicle the attitude model runs with. With f1, f2 from the trajectory their
    tables are derived here once (no second flight) and only as far as needed: to the
    vacuum hand-over plus a margin when the ascent gets there, else the whole flight."""
    if sc.aero_source != "trajectory":
        return vehicle, sc
    sc = dataclasses.replace(sc, aero_source="paper-reconstruction")
    a = derive(vehicle, traj, ascent_s)
    tau_v = vacuum_time_s(a.tau_s, a.stiffness_n_m_rad,
                          a.aero_damping_n_m_s_rad + a.jet_damping_n_m_s_rad)
    if math.isnan(tau_v):
        return with_trajectory_aero(vehicle, traj, 1e9), sc
    return vehicle_with_aero(vehicle, a.until(tau_v + TABLE_MARGIN_S)), sc


def _closed_form_applies(model: AttitudeModel, tau_v: float, tau_end: float) -> bool:
    """Whether nothing acts on the rigid body after `tau_v`: rigid, Iyy = Izz, constant
    roll rate, every perturbing moment (and its stiffness) zero there."""
    v = model.vehicle
    if model.elastic is not None or not math.isclose(v.iyy_kg_m2, v.izz_kg_m2, rel_tol=1e-12):
        return False
    t = np.linspace(tau_v, max(tau_end, tau_v), 257)
    c = model.coefficients(t)
    p = c.roll_rate_rad_s
    if np.max(np.abs(p - p[0])) > CONSTANT_TOLERANCE * max(1.0, abs(float(p[0]))):
        return False
    for term in model.terms:
        m2, m3 = term.moment(c)
        extra = term.stiffness(c)
        if np.max(np.abs(m2)) + np.max(np.abs(m3)) > CONSTANT_TOLERANCE:
            return False
        if extra is not None and np.max(np.abs(extra[0])) + np.max(np.abs(extra[1])) > 0:
            return False
    return True


def simulate_flight(scenario: Scenario, vehicle: Vehicle,
                    elastic: ElasticCoupling | None = None, *,
                    closed_form: bool = True) -> FlightSolution:
    """Fly `scenario` (its launch fields) from the pad for `duration_s` or to impact.
    `closed_form` False integrates the linear model through the vacuum coast even where
    the torque-free closed form applies (the slower path, for comparison)."""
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
    axes: list[Array] = []
    roll_b = scenario.roll_angle_rad
    if n_pre:
        boost, R_boost = _boost_observation(pre, spin, scenario.roll_angle_rad, dt)
        parts.append(boost)
        axes.append(R_boost)
        # The attitude model's roll angle continues the boost's spin.
        roll_b = float(boost.roll_angle_rad[-1]) + float(spin[-1]) * dt
    vacuum_s: float | None = None
    closed = False
    if n_post:
        t_apogee = traj.event_time("apogee")
        ascent_end = min(t_end, t_apogee if t_apogee is not None else t_end)
        sc = dataclasses.replace(scenario, duration_s=n_post * dt,
                                 roll_angle_rad=math.remainder(roll_b, 2.0 * math.pi))
        model_vehicle, sc = _model_vehicle(vehicle, sc, traj, ascent_end - t_b)
        model = build_model(model_vehicle, sc, elastic)
        post_track = track.part(slice(n_pre, None))
        tau_v = predict_vacuum_s(lambda t: model.coefficients(t).stiffness_n_m_rad,
                                 lambda t: model.coefficients(t).damping_n_m_s_rad,
                                 horizon_s=max(ascent_end - t_b, 0.1))
        n_a = n_post
        if not math.isnan(tau_v) and math.ceil(tau_v / dt - 1e-9) < n_post:
            n_a = max(1, math.ceil(tau_v / dt - 1e-9))
            vacuum_s = t_b + n_a * dt
            closed = closed_form and _closed_form_applies(model, n_a * dt, n_post * dt)
        obs, R = _attitude_after_burnout(model, sc, post_track, dt, n_a, closed)
        parts.append(dataclasses.replace(obs, t_s=t_b + obs.t_s))
        axes.append(R)
    obs = Observation(**{n: np.concatenate([np.asarray(getattr(o, n)) for o in parts])
                         for n in Observation.names()})
    if not n_post:  # the run ends before burnout: no sample at t_b
        track = pre
    body_axes = np.transpose(np.concatenate(axes), (0, 2, 1))
    return FlightSolution(scenario, traj, obs, track, t_b, body_axes, vacuum_s, closed)


def _attitude_after_burnout(model: AttitudeModel, sc: Scenario, track: FlightTrack,
                            dt: float, n_a: int, closed: bool) -> tuple[Observation, Array]:
    """Stages 2 and 3 on the samples of `track` (from burnout): the linear model on the
    first n_a + 1, then the torque-free body (`closed`) or the linear model on, in the
    frame frozen at sample n_a. Times from burnout; R (n, 3, 3) body to ENU."""
    n_post = len(track) - 1
    F = path_frame(track)
    tau: Array = np.arange(n_post + 1, dtype=float) * dt
    wf = frame_rates(F[: n_a + 2], tau[: n_a + 2])  # only stage 2 turns with the path
    f_enu = np.column_stack([track.specific_force_east_m_s2, track.specific_force_north_m_s2,
                             track.specific_force_up_m_s2])
    span = n_a if closed else n_post
    sub = substeps_for(dt, RIGID_MAX_STEP_S) if model.elastic is None else None
    lin = integrate(model, span * dt, sc.rate_hz, substeps=sub).observation
    E = zyx_matrix(lin.roll_angle_rad, lin.pitch_rad, lin.yaw_rad)
    frame = F[: span + 1].copy()
    frame[n_a + 1:] = F[n_a]  # the fallback's frozen frame after the hand-over
    R = frame @ E
    wb = np.column_stack([lin.body_rate_x_rad_s, lin.body_rate_y_rad_s, lin.body_rate_z_rad_s])
    wb[: n_a + 1] += np.einsum("nji,nj->ni", E[: n_a + 1], wf[: n_a + 1])
    cols = {n: np.asarray(getattr(lin, n))[: n_a + 1] for n in Observation.names()}
    cols.update(body_rate_x_rad_s=wb[: n_a + 1, 0], body_rate_y_rad_s=wb[: n_a + 1, 1],
                body_rate_z_rad_s=wb[: n_a + 1, 2],
                specific_force_x_m_s2=np.asarray(track.axial_specific_force_m_s2)[: n_a + 1])
    stage2 = Observation(**cols)
    if n_a == n_post:
        return stage2, R
    later = slice(n_a + 1, None)
    roll_v = float(lin.roll_angle_rad[n_a])
    if closed:
        v = model.vehicle
        free = TorqueFree(R[n_a], wb[n_a], v.ixx_kg_m2, v.iyy_kg_m2)
        R_free = free.attitude(tau[later] - tau[n_a])
        w_free = free.body_rates(R_free)
        a_free = free.body_angular_accel(w_free)
    else:
        R_free = R[later]
        w_free = wb[later]
        ab = np.column_stack([np.asarray(lin.roll_accel_rad_s2),
                              *_to_nonrolling(-np.asarray(lin.roll_angle_rad),
                                              np.asarray(lin.pitch_accel_rad_s2),
                                              np.asarray(lin.yaw_accel_rad_s2))])
        ab[:, 1] += wb[:, 0] * wb[:, 2]
        ab[:, 2] -= wb[:, 0] * wb[:, 1]
        a_free = ab[later]
    f_body = np.einsum("nji,nj->ni", R_free, f_enu[later])
    stage3 = _free_observation(tau[later], F[later], R_free, w_free, a_free, f_body, roll_v,
                               float(lin.yaw_rad[n_a]))
    obs = Observation(**{n: np.concatenate([np.asarray(getattr(stage2, n)),
                                            np.asarray(getattr(stage3, n))])
                         for n in Observation.names()})
    return obs, np.concatenate([R[: n_a + 1], R_free])


def flight_summary(run: FlightSolution) -> str:
    """Three lines for the command line: the events, the flight's extremes, the attitude
    stages."""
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
    lines = [f"flight events: {times}",
             f"burnout at {tk.alt_msl_m[i_b] / 1e3:.2f} km, Mach {tk.mach[i_b]:.2f}; "
             f"max Mach {np.max(tk.mach):.2f} (in the run); {top}"]
    if run.vacuum_s is not None:
        aoa = run.angle_of_attack_deg()
        i_v = int(np.searchsorted(tk.t_s, run.vacuum_s - 1e-9))
        after = slice(i_v, None)
        q_exit = tr.vehicle.atmosphere_exit_dynamic_pressure_pa
        back = np.nonzero((np.asarray(tk.dynamic_pressure_pa)[after] > q_exit)
                          & (np.asarray(tk.t_s)[after] > (t_ap or math.inf)))[0]
        reentry = ("" if back.size == 0 else
                   f"; back in the air (q > {q_exit:g} Pa) at {tk.t_s[i_v + back[0]]:.1f} s "
                   f"at {aoa[i_v + back[0]]:.0f} deg angle of attack: re-entry aerodynamics "
                   "not modelled")
        how = "closed form" if run.closed_form else "linear model, frame fixed"
        lines.append(f"attitude: torque-free from {run.vacuum_s:.2f} s ({how}), "
                     f"angle of attack up to {np.max(aoa[after]):.0f} deg{reentry}")
    return "\n".join(lines)


# The name before issue 16 (sim's public API exported it): the same class.
FlightRun = FlightSolution

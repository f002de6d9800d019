"""The whole flight's attitude (sim.flight): the paper's linear model in the atmosphere,
the torque-free body out of it, and what the wire's quaternion says about it.

Independent references: Euler's equations and the attitude kinematics integrated by
scipy (DOP853, rtol 1e-12) from the hand-over state; conservation of the angular
momentum and of the cone angle (Kane, Likins and Levinson, Spacecraft Dynamics, 3.1);
the paper's model run on its own with the same f1, f2 (the result before the whole
flight had stages); the flight-path rate from the trajectory's flight-path angle.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from sim.coning import exo_cone_of
from sim.flight import FlightSolution, simulate_flight
from sim.flight_aero import with_trajectory_aero
from sim.integrate import integrate
from sim.model import Observation, build_model
from sim.scenario import load_scenario
from sim.torque_free import zyx_matrix
from sim.vehicle import load_vehicle
from telemetry.attitude import attitude_of, euler_to_quaternion
from tests.helpers.rotations import quat_matrix

VEHICLE = load_vehicle("nitehawk9")


def _flight(**overrides) -> FlightSolution:
    return simulate_flight(load_scenario("flight").with_overrides(overrides), VEHICLE)


@pytest.fixture(scope="module")
def nominal() -> FlightSolution:
    return _flight()


@pytest.fixture(scope="module")
def quiet() -> FlightSolution:
    """No disturbance at burnout: the body follows the flight path in the air."""
    return _flight(pitch_rate_rad_s=0.0, yaw_rad=0.0)


def _path_frame(run: FlightSolution, i: int) -> np.ndarray:
    """The flight-path frame at sample i as docs/flight.md defines it: x along the
    trajectory's axis, y = up x x, z = x cross y (columns, ENU)."""
    tk = run.track
    x = np.array([tk.axis_east[i], tk.axis_north[i], tk.axis_up[i]])
    y = np.cross([0.0, 0.0, 1.0], x)
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def _wire_body_x(run: FlightSolution, i: int) -> np.ndarray:
    """The body x axis (ENU) the wire's quaternion gives at sample i."""
    q = attitude_of(run.observation.take(i)).q
    return _path_frame(run, i) @ quat_matrix(q)[:, 0]


def test_zyx_matrix_is_the_wire_quaternion():
    rng = np.random.default_rng(1)
    for r, p, y in rng.uniform(-3.0, 3.0, (20, 3)) * np.array([1.0, 0.5, 1.0]):
        assert np.allclose(zyx_matrix(r, p, y)[0], quat_matrix(euler_to_quaternion(r, p, y)),
                           atol=1e-14)


def test_vacuum_coast_is_the_torque_free_rigid_body(nominal):
    """From the hand-over on, the attitude and the body rates are those of Euler's
    equations with no moment, integrated by scipy from the same state (20 s of coast,
    about 90 turns): axis within 2e-6 rad, rates within 1e-8 rad/s. The tolerances are
    the reference's own error at rtol 1e-12 (it shrinks with rtol: 3e-5 rad at 1e-10)."""
    run = nominal
    assert run.closed_form and run.vacuum_s is not None
    o = run.observation
    i0 = int(np.searchsorted(o.t_s, run.vacuum_s - 1e-9))
    w0 = np.array([o.body_rate_x_rad_s[i0], o.body_rate_y_rad_s[i0], o.body_rate_z_rad_s[i0]])
    R0 = run.body_axes_enu[i0].T
    ixx, it = VEHICLE.ixx_kg_m2, VEHICLE.iyy_kg_m2

    def rhs(_t, y):
        w = y[:3]
        R = y[3:].reshape(3, 3)
        dw = np.array([0.0, (it - ixx) / it * w[2] * w[0], -(it - ixx) / it * w[1] * w[0]])
        W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
        return np.concatenate([dw, (R @ W).ravel()])

    n = 2000  # 20 s at 100 Hz
    t = o.t_s[i0:i0 + n] - o.t_s[i0]
    sol = solve_ivp(rhs, (0.0, t[-1]), np.concatenate([w0, R0.ravel()]), method="DOP853",
                    rtol=1e-12, atol=1e-13, t_eval=t)
    w_ref = sol.y[:3].T
    x_ref = sol.y[3:].T.reshape(-1, 3, 3)[:, :, 0]
    x = run.body_axes_enu[i0:i0 + n, 0, :]
    angle = np.arccos(np.clip(np.sum(x * x_ref, axis=1), -1, 1))
    assert np.max(angle) < 2e-6
    w = np.column_stack([o.body_rate_x_rad_s, o.body_rate_y_rad_s, o.body_rate_z_rad_s])
    assert np.max(np.abs(w[i0:i0 + n] - w_ref)) < 1e-8


def test_angular_momentum_and_cone_are_conserved_to_impact(nominal):
    """H = R (Ixx p, I w_y, I w_z) is fixed in inertial space over the whole coast and
    the axis keeps the cone angle atan(I |w_t| / (Ixx p)) to it (both to 1e-9)."""
    run, o = nominal, nominal.observation
    i0 = int(np.searchsorted(o.t_s, run.vacuum_s - 1e-9))
    inertia = np.array([VEHICLE.ixx_kg_m2, VEHICLE.iyy_kg_m2, VEHICLE.izz_kg_m2])
    w = np.column_stack([o.body_rate_x_rad_s, o.body_rate_y_rad_s, o.body_rate_z_rad_s])[i0:]
    B = run.body_axes_enu[i0:]
    H = np.einsum("nij,ni->nj", B, w * inertia)  # rows are the body axes: H = sum of rows
    assert np.max(np.linalg.norm(H - H[0], axis=1)) < 1e-9 * np.linalg.norm(H[0])
    cone = np.arccos(B[:, 0, :] @ H[0] / np.linalg.norm(H[0]))
    expect = math.atan2(inertia[1] * math.hypot(w[0, 1], w[0, 2]), inertia[0] * w[0, 0])
    assert np.max(np.abs(cone - expect)) < 1e-9
    # sim.coning's exo cone (its own estimate: the roll-period mean of the transverse
    # rate) on the same run gives the same cone, and a steady one.
    i_b = int(np.argmin(np.abs(o.t_s - run.burnout_s)))
    part = Observation(**{n: np.asarray(getattr(o, n))[i_b:] for n in Observation.names()})
    exo = exo_cone_of(dataclasses.replace(part, t_s=part.t_s - run.burnout_s),
                      inertia[0], inertia[1])
    assert exo.reached and abs(exo.cone_deg - math.degrees(expect)) < 0.05
    assert abs(exo.growth_per_s) < 1e-4


def test_the_body_stays_inertially_fixed_while_the_flight_path_turns(quiet):
    """With no disturbance the residual cone after exit is the flight path's turning rate
    at the hand-over: the wire's quaternion keeps the body x axis within twice that cone
    (0.2 deg here) of its hand-over direction to impact, while the flight path turns over:
    horizontal at apogee, where the angle of attack is then the axis's elevation."""
    run, o = quiet, quiet.observation
    i0 = int(np.searchsorted(o.t_s, run.vacuum_s - 1e-9))
    i_ap = int(np.searchsorted(o.t_s, run.trajectory.event_time("apogee")))
    w = np.array([o.body_rate_x_rad_s[i0], o.body_rate_y_rad_s[i0], o.body_rate_z_rad_s[i0]])
    cone = math.atan2(VEHICLE.iyy_kg_m2 * math.hypot(w[1], w[2]), VEHICLE.ixx_kg_m2 * w[0])
    assert math.degrees(cone) < 0.5
    x0 = _wire_body_x(run, i0)
    for i in np.linspace(i0, len(o.t_s) - 1, 60).astype(int):
        assert math.acos(min(1.0, float(_wire_body_x(run, i) @ x0))) < 2 * cone + 1e-6
    # At apogee the velocity is horizontal: the angle of attack is the hand-over axis's
    # elevation above the local horizontal there (the spherical Earth's up at the
    # apogee position: 0.3 deg off the pad's up this far downrange).
    tk, site = run.track, run.trajectory.conditions.site
    up = np.array([tk.east_m[i_ap], tk.north_m[i_ap],
                   tk.up_m[i_ap] + site.earth_radius_m + site.altitude_m])
    elevation = math.degrees(math.asin(float(x0 @ up) / float(np.linalg.norm(up))))
    assert abs(run.angle_of_attack_deg()[i_ap] - elevation) < 2 * math.degrees(cone) + 0.01
    assert elevation > 80.0
    assert run.angle_of_attack_deg()[-1] > 150.0  # tail first on the way down


def test_in_the_air_the_angles_are_the_paper_model_run_alone(nominal):
    """Burnout to the hand-over: the angles and their rates are the paper's model with
    the trajectory's f1, f2 over the whole flight (the pre-stage result), to 1e-8; the
    body rates add the flight path's turning: the rate of the velocity's direction in the
    site's (inertial) frame, which no wind makes the air-relative one."""
    run, o = nominal, nominal.observation
    sc = load_scenario("flight")
    i_b = int(np.argmin(np.abs(o.t_s - run.burnout_s)))
    i_v = int(np.searchsorted(o.t_s, run.vacuum_s - 1e-9))
    veh = with_trajectory_aero(VEHICLE, run.trajectory, 1e9)
    alone = sc.with_overrides({"aero_source": "paper-reconstruction",
                               "roll_angle_rad": math.remainder(float(o.roll_angle_rad[i_b]),
                                                                2 * math.pi)})
    ref = integrate(build_model(veh, alone), (i_v - i_b) * 0.01, 100.0, substeps=1).observation
    n = ref.t_s.size
    for name in ("pitch_rad", "yaw_rad", "pitch_rate_rad_s", "yaw_rate_rad_s"):
        assert np.max(np.abs(getattr(o, name)[i_b:i_b + n] - getattr(ref, name))) < 1e-8, name
    d = np.linalg.norm([getattr(o, f"body_rate_{a}_rad_s")[i_b:i_b + n]
                        - getattr(ref, f"body_rate_{a}_rad_s") for a in "xyz"], axis=0)
    tk = run.track
    part = slice(i_b, i_b + n)
    v = np.column_stack([tk.vel_east_m_s[part], tk.vel_north_m_s[part], tk.vel_up_m_s[part]])
    u = v / np.linalg.norm(v, axis=1)[:, None]
    rate = np.linalg.norm(np.gradient(u, o.t_s[part], axis=0), axis=1)
    assert np.max(np.abs(d[5:-5] - rate[5:-5])) < 2e-6
    assert 1e-4 < np.max(rate) < 1e-3  # the size of what the paper's model leaves out


def test_a_moment_that_persists_in_vacuum_keeps_the_linear_model_in_a_fixed_frame():
    """A bent payload acts in vacuum too: no closed form; the linear model goes on with
    its frame frozen at the hand-over, so the body still does not follow the path."""
    run = _flight(bent_payload=True, pitch_rate_rad_s=0.0, yaw_rad=0.0, duration_s=300.0)
    assert run.vacuum_s is not None and not run.closed_form
    i_ap = int(np.searchsorted(run.track.t_s, run.trajectory.event_time("apogee")))
    assert run.angle_of_attack_deg()[i_ap] > 60.0


@pytest.mark.slow
def test_a_ground_station_sees_the_body_stay_put_out_of_the_atmosphere():
    """End to end, as a pymavlink station gets it: ATTITUDE_QUATERNION (the body in the
    launch site's local NED, MAVLink's frame) gives the body axis; VFR_HUD's course,
    ground speed and climb give the path's direction. With no burnout disturbance the
    body axis stays within 0.5 deg of where it was at 60 s (the hand-over is at
    48.75 s) up to 220 s, while the path turns by more than 8 deg."""
    from tests.helpers.tcp_station import run_to_tcp_station
    from tests.test_mavlink_conformance import TIMEOUT_S

    sc = load_scenario("flight").with_overrides(
        {"pitch_rate_rad_s": 0.0, "yaw_rad": 0.0, "duration_s": 220.0, "rate_hz": 20.0})
    off = ("ATTITUDE", "SCALED_IMU", "HIGHRES_IMU", "SYSTEM_TIME", "SYS_STATUS",
           "EXTENDED_SYS_STATE", "GLOBAL_POSITION_INT", "GPS_RAW_INT", "ALTITUDE",
           "SCALED_PRESSURE")
    rates = (*((n, 0.0) for n in off), ("ATTITUDE_QUATERNION", 20.0), ("VFR_HUD", 4.0))
    _summary, msgs = run_to_tcp_station(sc, rates, TIMEOUT_S)
    pairs = []  # (t s, body x in ENU, path direction) at each VFR_HUD
    q = None
    for m in msgs:
        if m.get_type() == "ATTITUDE_QUATERNION":
            q = (m.time_boot_ms / 1e3, (m.q1, m.q2, m.q3, m.q4))
        elif m.get_type() == "VFR_HUD" and q is not None and m.groundspeed > 0:
            h = math.radians(m.heading)
            x = np.array([m.groundspeed * math.sin(h), m.groundspeed * math.cos(h), m.climb])
            x /= np.linalg.norm(x)
            n, e, d = quat_matrix(q[1])[:, 0]  # the body x axis in NED
            pairs.append((q[0], np.array([e, n, -d]), x))
    later = [(t, b, x) for t, b, x in pairs if t >= 60.0]
    assert len(later) > 300
    b0, x0 = later[0][1], later[0][2]
    assert max(math.degrees(math.acos(min(1.0, float(b @ b0)))) for _, b, _ in later) < 0.5
    assert math.degrees(math.acos(float(later[-1][2] @ x0))) > 8.0

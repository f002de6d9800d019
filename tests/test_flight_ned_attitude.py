"""A whole flight's attitude on the wire is the body's in local NED, as MAVLink defines
ATTITUDE and ATTITUDE_QUATERNION (telemetry.attitude.ned_attitudes).

Independent references: the launch rail's direction (the scenario's elevation and
azimuth: on the pad the rocket points along it, so ATTITUDE's pitch is the elevation and
its yaw the azimuth, both to 1e-9 rad); pymavlink's own `Quaternion` (ArduPilot's
rotation conventions: its DCM of our quaternion must be our body-to-NED matrix, and its
Euler angles ours, to 1e-12); the quaternion's textbook rotation of the body x axis,
compared with the run's body axis in ENU (1e-12); random rotations through the
gimbal-lock attitude (pitch +-90 deg) for the matrix-to-quaternion conversion.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.quaternion import Quaternion

from sim.flight import FlightSolution, simulate_flight
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle
from telemetry.attitude import ned_attitudes
from tests.helpers.rotations import quat_matrix

VEHICLE = load_vehicle("nitehawk9")


@pytest.fixture(scope="module")
def flight() -> FlightSolution:
    return simulate_flight(load_scenario("flight"), VEHICLE)


def _ned(v_enu: np.ndarray) -> np.ndarray:
    return np.array([v_enu[1], v_enu[0], -v_enu[2]])


def test_on_the_rail_pitch_is_the_elevation_and_yaw_the_azimuth(flight):
    sc = load_scenario("flight")
    table = ned_attitudes(flight.body_axes_enu)
    att = table.at(0)
    assert abs(att.pitch_rad - math.radians(sc.launch_elevation_deg)) < 1e-9
    assert abs(math.remainder(att.yaw_rad - math.radians(sc.launch_azimuth_deg),
                              2 * math.pi)) < 1e-9


def test_the_quaternion_is_the_body_to_ned_rotation_pymavlink_reads(flight):
    """Over the whole flight (every 50th sample): pymavlink's DCM of the quaternion has
    the body axes in NED as its columns, and its Euler angles are ATTITUDE's."""
    table = ned_attitudes(flight.body_axes_enu)
    for k in range(0, len(table.roll_rad), 50):
        att = table.at(k)
        pq = Quaternion(list(att.q))
        d = pq.dcm  # a pymavlink.rotmat.Matrix3: rows a, b, c
        dcm = np.array([[r.x, r.y, r.z] for r in (d.a, d.b, d.c)])
        axes = np.column_stack([_ned(flight.body_axes_enu[k, i]) for i in range(3)])
        assert np.max(np.abs(dcm - axes)) < 1e-12, k
        assert np.max(np.abs(quat_matrix(att.q) - axes)) < 1e-12, k
        if abs(math.cos(att.pitch_rad)) > 1e-6:  # away from gimbal lock
            r, p, y = pq.euler
            assert abs(r - att.roll_rad) < 1e-9 and abs(p - att.pitch_rad) < 1e-9
            assert abs(math.remainder(y - att.yaw_rad, 2 * math.pi)) < 1e-9


def test_the_horizon_tips_over_with_the_flight_path(flight):
    """The body x axis the wire's quaternion gives is the run's body axis; in the air the
    body follows the path (angle of attack small) so ATTITUDE's pitch goes from the
    rail's 85 deg down past the flight-path angle at apogee's far side."""
    table = ned_attitudes(flight.body_axes_enu)
    up = flight.body_axes_enu[:, 0, 2]
    assert np.max(np.abs(np.sin(table.pitch_rad) - up)) < 1e-12
    i_b = int(np.searchsorted(flight.track.t_s, flight.burnout_s))
    tk = flight.track
    gamma = math.atan2(tk.vel_up_m_s[i_b], math.hypot(tk.vel_east_m_s[i_b],
                                                     tk.vel_north_m_s[i_b]))
    assert abs(table.pitch_rad[i_b] - gamma) < math.radians(3.0)


def test_matrix_to_quaternion_through_gimbal_lock():
    """Random rotations, and rotations with the body x axis straight up or down (pitch
    +-90 deg, where ZYX Euler angles are singular): the quaternion rebuilds the matrix."""
    rng = np.random.default_rng(7)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    mats = [quat_matrix(v) for v in q]
    for spin in np.linspace(-math.pi, math.pi, 9):
        c, s = math.cos(spin), math.sin(spin)
        for sign in (1.0, -1.0):
            # body x along -down*sign, y horizontal at `spin`, z = x cross y
            x = np.array([0.0, 0.0, -sign])
            y = np.array([c, s, 0.0])
            mats.append(np.column_stack([x, y, np.cross(x, y)]))
    m_ned = np.array(mats)
    # As ENU body-axis rows: row j is body axis j (column j of m) as east, north, up.
    axes_enu = np.stack([np.stack([m[1], m[0], -m[2]], axis=1) for m in m_ned])
    table = ned_attitudes(axes_enu)
    for k, m in enumerate(m_ned):
        assert np.max(np.abs(quat_matrix(table.q[k]) - m)) < 1e-12, k
        assert table.q[k, 0] >= 0.0


def test_a_ground_station_sees_the_rail_angle_and_the_recording_says_ned(tmp_path):
    """End to end: a pymavlink station on TCP gets ATTITUDE with the rail's pitch and
    heading on the pad, ATTITUDE_QUATERNION the same rotation (pymavlink's own Euler
    angles of it), HIL_STATE_QUATERNION the same quaternion with the launch site's
    position on the pad (the scenario's site) and the trajectory's velocity, and the
    MCAP recording's /tf puts the body in the "ned" frame."""
    from telemetry.mcap_reader import read_messages
    from tests.helpers.tcp_station import run_to_tcp_station
    from tests.test_mavlink_conformance import TIMEOUT_S

    sc = load_scenario("flight").with_overrides({"duration_s": 3.0, "rate_hz": 50.0})
    rates = (("ATTITUDE", 50.0), ("ATTITUDE_QUATERNION", 50.0),
             ("HIL_STATE_QUATERNION", 50.0))
    _summary, msgs = run_to_tcp_station(sc, rates, TIMEOUT_S, mcap=str(tmp_path / "f.mcap"))
    att = [m for m in msgs if m.get_type() == "ATTITUDE"]
    quat = [m for m in msgs if m.get_type() == "ATTITUDE_QUATERNION"]
    assert att and quat
    assert abs(math.degrees(att[0].pitch) - sc.launch_elevation_deg) < 1e-3
    assert abs(math.degrees(att[0].yaw) - sc.launch_azimuth_deg) < 1e-3
    by_ms = {m.time_boot_ms: m for m in att}
    pairs = [(m, by_ms[m.time_boot_ms]) for m in quat if m.time_boot_ms in by_ms]
    assert len(pairs) > 50
    for m, a in pairs:
        _r, p, y = Quaternion([m.q1, m.q2, m.q3, m.q4]).euler
        assert abs(p - a.pitch) < 1e-5  # float32 on the wire
        assert abs(math.remainder(y - a.yaw, 2 * math.pi)) < 1e-4
    hil = [m for m in msgs if m.get_type() == "HIL_STATE_QUATERNION"]
    truth = simulate_flight(sc, VEHICLE)
    s0 = truth.trajectory.conditions.site
    assert abs(hil[0].lat - round(s0.latitude_deg * 1e7)) <= 1
    assert abs(hil[0].lon - round(s0.longitude_deg * 1e7)) <= 1
    assert abs(hil[0].alt - round(s0.altitude_m * 1e3)) <= 1
    q_by_ms = {m.time_usec // 1000: m for m in hil}
    for m, _a in pairs:
        h = q_by_ms.get(m.time_boot_ms)
        if h is not None:
            assert np.allclose(h.attitude_quaternion, [m.q1, m.q2, m.q3, m.q4], atol=1e-7)
    last = hil[-1]
    k = int(np.argmin(np.abs(truth.track.t_s - last.time_usec / 1e6)))
    assert abs(last.vz + round(truth.track.vel_up_m_s[k] * 100)) <= 1  # NED: down
    assert last.vz < -1000  # liftoff at 2.0 s: climbing at over 10 m/s at 3 s
    tf = [d for topic, _, d in read_messages(tmp_path / "f.mcap", ["/tf"])
          if topic == "/tf"]
    assert tf and {m["parent_frame_id"] for m in tf} == {"ned"}

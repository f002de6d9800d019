"""The point-mass trajectory against closed forms, geodesy round trips, phases, bad input.

References: the vacuum parabola x0 + v0 t, z0 + w0 t - g t^2 / 2 under constant gravity;
Tsiolkovsky's rocket equation v = ve ln(m0 / m) - g t for a vertical burn in vacuum with
constant gravity and mass flow proportional to thrust; pymap3d's own inverse for the
geodetic round trips.
"""

from __future__ import annotations

import math
import re
from importlib import resources

import numpy as np
import pytest
from helpers.cli import burnout

from sim.geodesy import LaunchSite, enu_to_geodetic, geodetic_to_enu
from sim.launch import LaunchConditions
from sim.launch_vehicle import load_launch_vehicle
from sim.trajectory import FlightPhase, _Forces, fly
from sim.units import G0_M_S2

VACUUM = dict(earth="flat", gravity="constant", drag=False)


def test_vacuum_coast_is_the_parabola():
    lv = load_launch_vehicle("single-stage-check")
    tr = fly(lv, LaunchConditions(elevation_deg=70.0, azimuth_deg=30.0, **VACUUM))
    t0 = lv.stages[0].burn_end_s  # thrust ends: from here only gravity acts
    y0, _ = tr.states([t0])
    t_imp = tr.event_time("impact")
    t = np.linspace(t0, t_imp, 400)
    y, _ = tr.states(t)
    dt = t - t0
    expect = y0[:3] + y0[3:] * dt
    expect[2] -= 0.5 * G0_M_S2 * dt**2
    scale = float(np.max(np.abs(y[:3])))
    assert np.max(np.abs(y[:3] - expect)) / scale < 1e-6
    # Apogee and impact times in closed form.
    w0, z0 = float(y0[5, 0]), float(y0[2, 0])
    assert tr.event_time("apogee") == pytest.approx(t0 + w0 / G0_M_S2, rel=1e-6)
    assert t_imp == pytest.approx(t0 + (w0 + math.sqrt(w0**2 + 2 * G0_M_S2 * z0)) / G0_M_S2,
                                  rel=1e-6)


def test_vertical_vacuum_burn_follows_the_rocket_equation():
    lv = load_launch_vehicle("single-stage-check")
    tr = fly(lv, LaunchConditions(elevation_deg=90.0, **VACUUM))
    t_lift = tr.event_time("liftoff")
    t = np.linspace(t_lift + 0.05, lv.stages[0].burn_end_s, 50)
    tk = tr.sample(t)
    st = lv.stages[0]
    m0 = st.inert_kg + st.propellant_kg
    # Before liftoff the vehicle sits on the pad while its mass already falls.
    m_lift = m0 - st.propellant_burnt_kg(t_lift)
    v = st.exhaust_speed_m_s * np.log(m_lift / tk.mass_kg) - G0_M_S2 * (t - t_lift)
    assert tk.vel_up_m_s == pytest.approx(v, rel=1e-6, abs=1e-6)


def test_float_and_array_force_paths_agree():
    lv = load_launch_vehicle("nitehawk9")
    cond = LaunchConditions()
    f = _Forces(lv, cond)
    rng = np.random.default_rng(3)
    for _ in range(50):
        tf = float(rng.uniform(0.0, 30.0))
        r = rng.normal(0.0, [3e3, 3e3, 2e4]) + np.array([0.0, 0.0, 2.5e4])
        v = rng.normal(0.0, 800.0, 3)
        m = float(lv.mass_kg(tf))
        for rail in (False, True):
            d, q = f.derivative(tf, np.concatenate([r, v, [m]]), rail)
            ev = f.evaluate(np.asarray(tf), r, v, np.asarray(rail))
            assert d[3:6] == pytest.approx(ev["acc"], rel=1e-12, abs=1e-12)
            assert q == pytest.approx(float(ev["q"]), rel=1e-12)


@pytest.mark.parametrize("site", [LaunchSite(37.84, -75.48, 3.0), LaunchSite(-77.8, 166.7, 200.0),
                                  LaunchSite(0.0, 179.9, 0.0), LaunchSite(89.5, 10.0, 50.0)])
def test_geodetic_round_trip(site):
    e = np.array([0.0, 1e3, -5e4, 1.5e5])
    n = np.array([0.0, -2e3, 8e4, 1e5])
    u = np.array([0.0, 1e4, 3e5, 1e3])
    lat, lon, alt = enu_to_geodetic(site, e, n, u)
    e2, n2, u2 = geodetic_to_enu(site, lat, lon, alt)
    # 1 mm over 300 km: pymap3d's iterative ECEF-to-geodetic step converges to ~1e-4 m.
    assert np.max(np.abs(np.array([e2 - e, n2 - n, u2 - u]))) < 1e-3
    # The site itself maps onto its own coordinates.
    assert (lat[0], lon[0], alt[0]) == pytest.approx((site.latitude_deg, site.longitude_deg,
                                                      site.altitude_m), abs=1e-9)


def test_spherical_altitude_agrees_with_the_ellipsoid():
    """The dynamics' sphere (Gaussian radius at the site) stays within metres of the
    WGS 84 ellipsoid over the flight: its altitude and pymap3d's agree."""
    lv = load_launch_vehicle("nitehawk9")
    tr = fly(lv, LaunchConditions())
    t = np.linspace(0.0, tr.end_s, 300)
    y, _ = tr.states(t)
    c = y[:3] + np.array([[0.0], [0.0], [tr.conditions.site.earth_radius_m + 3.0]])
    h_sphere = np.linalg.norm(c, axis=0) - tr.conditions.site.earth_radius_m
    assert np.max(np.abs(h_sphere - tr.sample(t).alt_msl_m)) < 30.0


def test_two_stage_flight_phases_and_events():
    lv = load_launch_vehicle("nitehawk9")
    tr = fly(lv, LaunchConditions(pad_hold_s=2.0))
    assert tr.event_time("ignition") == pytest.approx(14.0)  # paper: ignition at 12 s
    t = np.arange(0.0, tr.end_s + 5.0, 0.05)
    ph = tr.phase(t)
    order = [int(p) for i, p in enumerate(ph) if i == 0 or p != ph[i - 1]]
    assert order == [FlightPhase.PAD, FlightPhase.FIRST_STAGE_BOOST, FlightPhase.COAST,
                     FlightPhase.SECOND_STAGE_BOOST, FlightPhase.BURNOUT,
                     FlightPhase.EXO_COAST, FlightPhase.APOGEE, FlightPhase.DESCENT,
                     FlightPhase.IMPACT]
    tk = tr.sample(t)
    on_pad = ph == FlightPhase.PAD
    # On the pad the accelerometer reads the ground's push: 1 g up, nothing moves.
    assert tk.specific_force_up_m_s2[on_pad] == pytest.approx(G0_M_S2, rel=1e-3)
    assert np.all(tk.speed_m_s[on_pad] == 0.0)
    # Apogee is the highest point (altitude above the ellipsoid; 50 ms grid, so within
    # the altitude change of one step); altitude returns to the site at impact.
    h_ap = tr.sample([tr.event_time("apogee")]).alt_msl_m[0]
    assert h_ap == pytest.approx(np.max(tk.alt_msl_m), abs=0.5)
    # (The impact event is on the dynamics' sphere; the reported altitude is on the
    # ellipsoid: within the 30 m of test_spherical_altitude_agrees_with_the_ellipsoid.)
    assert tr.sample([tr.event_time("impact")]).alt_msl_m[0] == pytest.approx(3.0, abs=30.0)




def _vehicle_variant(tmp_path, pattern: str, replacement: str):
    good = resources.files("sim").joinpath("data/vehicles/nitehawk9.toml").read_text()
    bad, n = re.subn(pattern, replacement, good, count=1, flags=re.MULTILINE)
    assert n == 1
    path = tmp_path / "veh.toml"
    path.write_text(bad)
    structure = resources.files("sim").joinpath("data/vehicles/nitehawk9-structure.toml")
    (tmp_path / "nitehawk9-structure.toml").write_text(structure.read_text())
    return path


@pytest.mark.parametrize(("pattern", "replacement", "field"), [
    (r"time_s = \[0\.0, 0\.05, 0\.5, 3\.0", "time_s = [0.0, 0.5, 0.05, 3.0",
     "flight.stages[0].thrust_lb.time_s"),
    (r"propellant_weight_lb = \{ value = 760\.0", "propellant_weight_lb = { value = -760.0",
     "flight.stages[0].propellant_weight_lb.value"),
])
def test_bad_vehicle_file_is_one_line_naming_file_and_field(tmp_path, capsys, pattern,
                                                             replacement, field):
    veh = _vehicle_variant(tmp_path, pattern, replacement)
    res = burnout(capsys, "simulate", "flight", "--vehicle", str(veh), "--duration", "5")
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and str(veh) in lines[0] and f"field '{field}'" in lines[0]


@pytest.mark.parametrize(("line", "field"), [
    ("launch_elevation_deg = 95.0", "launch_elevation_deg"),
    ("launch_elevation_deg = 0.0", "launch_elevation_deg"),
    ("site_latitude_deg = 91.0", "site_latitude_deg"),
    ("site_latitude_deg = -90.5", "site_latitude_deg"),
])
def test_bad_launch_fields_are_one_line_naming_file_and_field(tmp_path, capsys, line, field):
    sc = tmp_path / "sc.toml"
    sc.write_text(f'format = "burnout-scenario/1"\nflight = true\n{line}\n')
    res = burnout(capsys, "simulate", str(sc))
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and str(sc) in lines[0] and f"field '{field}'" in lines[0]


def test_a_crosswind_turns_the_boosting_vehicle_into_the_wind():
    """Weathercocking (point mass: the axis follows the air-relative velocity): with the
    air moving north, the thrust tilts south during the boost, so the vehicle moves
    upwind; a layered profile equal to the constant wind at every layer flies the same."""
    from sim.launch import Wind

    lv = load_launch_vehicle("single-stage-check")
    calm = fly(lv, LaunchConditions(elevation_deg=88.0, azimuth_deg=90.0))
    windy = fly(lv, LaunchConditions(elevation_deg=88.0, azimuth_deg=90.0,
                                     wind=Wind.constant(0.0, 10.0)))
    layered = fly(lv, LaunchConditions(elevation_deg=88.0, azimuth_deg=90.0,
                                       wind=Wind((0.0, 5e3, 20e3), (0.0,) * 3, (10.0,) * 3)))
    t = lv.stages[0].burn_end_s
    assert abs(calm.sample([t]).vel_north_m_s[0]) < 1e-6
    assert windy.sample([t]).vel_north_m_s[0] < -1.0
    assert layered.sample([t]).vel_north_m_s[0] == pytest.approx(
        windy.sample([t]).vel_north_m_s[0], rel=1e-9)

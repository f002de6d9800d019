"""Flight instruments on the trajectory: barometer, GPS, magnetometer, and a flight-computer
double that detects liftoff, burnout and apogee from accelerometer and barometer readings.

Independent references: the barometer's altitude error bound is its preset noise turned
into altitude through the hydrostatic relation dh = dp / (rho g); the GPS limits are the
preset's stated COCOM numbers; the detection times are the events of the trajectory (the
thrust exceeding 2 g, the specific force changing sign, the highest point) on a fine
grid, and the tolerance is one sample period plus the instrument's stated lag.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim.launch import LaunchConditions
from sim.launch_vehicle import load_launch_vehicle
from sim.sensors import Accelerometer
from sim.sensors.barometer import Barometer, BarometerSpec
from sim.sensors.flight_presets import PresetError, load_flight_preset
from sim.sensors.gps import FIX_3D, FIX_NONE, Gps
from sim.sensors.magnetometer import Magnetometer, MagnetometerSpec, field_enu
from sim.trajectory import fly
from sim.units import G0_M_S2

PAD_S = 2.0


@pytest.fixture(scope="module")
def low_flight():
    """The single-stage check vehicle: apogee near 9 km, inside the barometer's range."""
    return fly(load_launch_vehicle("single-stage-check"), LaunchConditions(pad_hold_s=PAD_S))


@pytest.fixture(scope="module")
def high_flight():
    return fly(load_launch_vehicle("nitehawk9"), LaunchConditions(pad_hold_s=PAD_S))


def test_barometer_altitude_agrees_with_the_trajectory_within_its_noise(low_flight):
    spec = dataclasses.replace(BarometerSpec.from_preset("ms5611"), lag_s=0.0)
    baro = Barometer(spec, np.random.default_rng(1))
    t = np.arange(0.0, low_flight.end_s, 1.0 / spec.rate_hz)
    tk = low_flight.sample(t)
    r = baro.measure(t, tk.pressure_pa)
    sigma_h = spec.noise_pa / (tk.density_kg_m3 * G0_M_S2)
    step_h = spec.resolution_pa / (tk.density_kg_m3 * G0_M_S2)
    err = r.altitude_m - tk.alt_msl_m
    assert np.all(np.abs(err) <= 4.5 * sigma_h + step_h)
    # ... and the noise is there, at its stated level (not an ideal sensor).
    assert np.std(err / sigma_h) == pytest.approx(1.0, rel=0.15)
    assert not r.saturated.any()


def test_barometer_clips_to_its_range_above_31_km(high_flight):
    spec = BarometerSpec.from_preset("ms5611")
    baro = Barometer(spec, np.random.default_rng(2))
    t = np.arange(0.0, 120.0, 0.02)
    r = baro.measure(t, high_flight.sample(t).pressure_pa)
    high = high_flight.sample(t).alt_msl_m > 40e3
    assert np.all(r.saturated[high]) and np.all(r.pressure_pa[high] == pytest.approx(1000.0))


@pytest.mark.parametrize("flight", ["low_flight", "high_flight"])
def test_gps_noise_and_the_cocom_blackout(flight, request):
    """The low flight exceeds 515 m/s in its boost and slows below it; the high one also
    climbs above 18 km and comes down faster than 515 m/s (a ballistic body at zero angle
    of attack), so its fix does not return before impact."""
    trajectory = request.getfixturevalue(flight)
    spec_values = load_flight_preset("cocom-generic", "gps").values
    gps = Gps.from_preset("cocom-generic", trajectory.conditions.site, np.random.default_rng(3))
    fixes = gps.measure(trajectory.sample, 0.0, trajectory.end_s - 0.5)
    truth = trajectory.sample(fixes.t_s - spec_values["latency"])
    beyond = (truth.alt_msl_m > 18000.0) | (truth.speed_m_s > 515.0)  # the preset's limits
    assert beyond.any() and not np.any(fixes.valid & beyond)
    # The fix comes back no sooner than the reacquisition time after the limits clear.
    t_clear = fixes.t_s[np.nonzero(beyond)[0][-1]]
    back = fixes.t_s[fixes.valid & (fixes.t_s > t_clear)]
    if flight == "high_flight":
        assert back.size == 0
    else:
        assert back.size and back[0] - t_clear >= spec_values["reacquisition"] - 1e-9
        assert back[0] - t_clear <= (spec_values["reacquisition"]
                                     + 1.0 / spec_values["rate_hz"] + 1e-9)
    # Where there is a fix: vertical noise at the stated sigma.
    ok = fixes.valid
    err_up = fixes.alt_msl_m[ok] - truth.alt_msl_m[ok]
    assert err_up.size >= 30
    assert np.std(err_up) == pytest.approx(spec_values["vertical_noise"], rel=0.3)
    f = fixes.take(int(np.nonzero(ok)[0][0]))
    assert f.valid and f.fix_type == FIX_3D and f.satellites == 12
    g = fixes.take(int(np.nonzero(beyond)[0][0]))
    assert not g.valid and g.fix_type == FIX_NONE and np.isnan(g.lat_deg)


def test_magnetometer_reads_the_field_in_the_body_frame():
    spec = dataclasses.replace(MagnetometerSpec.from_preset("lis3mdl"), noise_t=0.0,
                               resolution_t=0.0, hard_iron_t=(0.0, 0.0, 0.0))
    mag = Magnetometer(spec, np.random.default_rng(4))
    b = field_enu([0.0, 350e3])
    # A body pointing up: x = up, y = north, z = x cross y = west.
    axes = np.array([[[0, 0, 1], [0, 1, 0], [-1, 0, 0]]] * 2, dtype=float)
    r = mag.measure(axes, b)
    assert r[0] == pytest.approx([b[0, 2], b[0, 1], -b[0, 0]])
    # Dipole falloff: (R / (R + h))^3 at 350 km.
    assert np.linalg.norm(r[1]) / np.linalg.norm(r[0]) == pytest.approx(
        (6371e3 / 6721e3) ** 3, rel=1e-12)


def test_flight_preset_errors_name_the_file_and_field(tmp_path):
    bad = tmp_path / "b.toml"
    bad.write_text('kind = "barometer"\n[rate_hz]\nvalue = 50\nunit = "kHz"\nsource = "x"\n')
    with pytest.raises(PresetError, match=r"b\.toml: field 'rate_hz'\.unit: expected one of Hz"):
        load_flight_preset(bad, "barometer")
    with pytest.raises(PresetError, match="unknown barometer preset 'nope'"):
        load_flight_preset("nope", "barometer")


def _first_crossing(t, y, level, after=-np.inf, above=True):
    sel = (t > after) & ((y > level) if above else (y < level))
    return float(t[np.nonzero(sel)[0][0]])


@pytest.mark.slow
def test_flight_computer_double_detects_liftoff_burnout_and_apogee(low_flight):
    """A flight computer fed only accelerometer (1 kHz) and barometer (50 Hz) readings
    finds liftoff (axial acceleration above 2 g), burnout (it turns negative) and apogee
    (pressure minimum) within one sample period plus the instrument's lag of the events."""
    end = low_flight.end_s
    # Truth on a 0.1 ms grid.
    tf = np.arange(0.0, 60.0, 1e-4)
    fine = low_flight.sample(tf)
    t_lift = _first_crossing(tf, fine.axial_specific_force_m_s2, 2 * G0_M_S2)
    t_burn = _first_crossing(tf, fine.axial_specific_force_m_s2, 0.0, after=t_lift,
                             above=False)
    t_apogee = low_flight.event_time("apogee")
    assert t_lift == pytest.approx(PAD_S, abs=0.05) and t_burn < PAD_S + 4.1

    acc = Accelerometer(1000.0, noise_density=1e-3 * G0_M_S2 / 10, rng=np.random.default_rng(5))
    ta = np.arange(0.0, 60.0, 1e-3)
    tka = low_flight.sample(ta)
    reading = acc.measure(ta, np.column_stack([tka.axial_specific_force_m_s2,
                                               np.zeros(ta.size), np.zeros(ta.size)]))[:, 0]
    det_lift = _first_crossing(ta, reading, 2 * G0_M_S2)
    det_burn = _first_crossing(ta, reading, 0.0, after=det_lift, above=False)
    assert 0.0 <= det_lift - t_lift <= 1e-3 + 1e-9
    assert 0.0 <= det_burn - t_burn <= 1e-3 + 1e-9

    # Barometer: the chain's lag and sampling only (no noise: the timing of the chain).
    spec = dataclasses.replace(BarometerSpec.from_preset("ms5611"), noise_pa=0.0,
                               resolution_pa=0.0)
    tb = np.arange(0.0, end, 1.0 / spec.rate_hz)
    r = Barometer(spec, np.random.default_rng(6)).measure(tb, low_flight.sample(tb).pressure_pa)
    det_apogee = float(tb[np.argmin(r.pressure_pa)])
    # A first-order lag delays the extremum of a parabola by exactly its time constant.
    assert abs(det_apogee - (t_apogee + spec.lag_s)) <= 1.0 / spec.rate_hz + 1e-9

    # With the preset's noise the top of the pressure curve is flat within the noise: the
    # detection is then good to the time the altitude stays within 4 sigma of apogee.
    spec_n = BarometerSpec.from_preset("ms5611")
    rn = Barometer(spec_n, np.random.default_rng(7)).measure(tb, low_flight.sample(tb).pressure_pa)
    rho_ap = float(low_flight.sample([t_apogee]).density_kg_m3[0])
    flat_s = np.sqrt(8 * 4 * spec_n.noise_pa / (rho_ap * G0_M_S2) / G0_M_S2)
    det_n = float(tb[np.argmin(rn.pressure_pa)])
    assert abs(det_n - (t_apogee + spec_n.lag_s)) <= flat_s + 1.0 / spec_n.rate_hz

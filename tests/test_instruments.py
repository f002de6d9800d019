"""Instrument inputs (body rates, lever-arm specific force), the yaw-gyro trace, the
instrumented real-time stepper, and the paper's point about its accelerometers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.signal import welch

from burnout.cli import main
from sim.instruments import (
    InstrumentedStepper,
    InstrumentSuite,
    body_angular_accel,
    body_rates,
    gyro_truth,
    specific_force_at,
)
from sim.integrate import Stepper
from sim.model import build_model
from sim.scenario import load_scenario
from sim.sensors import Accelerometer, Gyroscope, from_preset
from sim.sensors.presets import load_preset
from sim.simulation import simulate
from sim.vehicle import load_vehicle
from telemetry.csv_log import read_csv


def ideal_suite(rate_hz: float, **kw: object) -> InstrumentSuite:
    return InstrumentSuite(Gyroscope(rate_hz), Accelerometer(rate_hz), **kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def case5():
    """Case 5 as the paper ran it (the printed f4, f5), rigid: the geometry checks below
    are about the rigid axes; the elastic additions have their own test."""
    sc = load_scenario("case5").with_overrides({"vibratory_source": "printed", "rigid": True})
    return simulate(sc).observation


def test_body_rates_are_the_aeroballistic_rates_rotated_by_roll(case5):
    """Rotation about x keeps the transverse magnitude (invariant), and x is the roll rate."""
    w = body_rates(case5)
    assert np.allclose(np.hypot(w[:, 1], w[:, 2]),
                       np.hypot(case5.pitch_rate_rad_s, case5.yaw_rate_rad_s), rtol=1e-12)
    assert np.array_equal(w[:, 0], case5.roll_rate_rad_s)


def test_body_angular_accel_is_the_derivative_of_body_rates(case5):
    """Central differences of body_rates (error h^2 w^3 / 6 ~ 1e-4 rad/s^2 at 27.7 rad/s roll
    and 1 kHz) against the analytic derivative. Tolerance 1 % of its range."""
    w = body_rates(case5)
    num = np.gradient(w, case5.t_s, axis=0)[2:-2]
    ana = body_angular_accel(case5)[2:-2]
    scale = np.max(np.abs(ana[:, 1:]))
    assert np.max(np.abs(num[:, 1:] - ana[:, 1:])) < 0.01 * scale


def _lever_arm_oracle(o, r):
    """The closed form a = f_cm + alpha x r + w x (w x r) written out independently of
    sim.instruments: f_cm turned into the body frame by the roll angle by hand, alpha by
    central differences of the body rates (not the analytic derivative), the triple
    product by the identity w x (w x r) = w (w . r) - r |w|^2, cross products by
    components. Rigid samples only (no bending term); the ends are dropped."""
    c, s = np.cos(o.roll_angle_rad), np.sin(o.roll_angle_rad)
    fy, fz = o.specific_force_y_m_s2, o.specific_force_z_m_s2
    f = np.column_stack([o.specific_force_x_m_s2, fy * c + fz * s, -fy * s + fz * c])
    w = np.column_stack([o.body_rate_x_rad_s, o.body_rate_y_rad_s, o.body_rate_z_rad_s])
    h = o.t_s[1] - o.t_s[0]
    alpha = (w[2:] - w[:-2]) / (2 * h)
    f, w = f[1:-1], w[1:-1]
    rx, ry, rz = r
    ax, ay, az = alpha[:, 0], alpha[:, 1], alpha[:, 2]
    tangential = np.column_stack([ay * rz - az * ry, az * rx - ax * rz, ax * ry - ay * rx])
    w_dot_r = w @ np.asarray(r)
    centripetal = w * w_dot_r[:, None] - np.asarray(r)[None, :] * np.sum(w * w, axis=1)[:, None]
    return f + tangential + centripetal


def test_lever_arm_against_the_closed_form():
    """specific_force_at at a general point r (all three terms nonzero) against the closed
    form (`_lever_arm_oracle`). Tolerance 0.05 m/s^2, 0.1 % of the lever-arm part (over
    50 m/s^2 here, so a wrong sign or a missing term fails): the central difference of
    the body rates errs by h^2/6 |d3w/dt3| |r|, with transverse rates of about 1 rad/s
    turning at the 27.7 rad/s roll rate about 1e-2 m/s^2 (0.013 seen)."""
    sc = load_scenario("normal").with_overrides({"rigid": True, "duration_s": 0.5})
    o = simulate(sc).observation
    assert not np.any(o.elastic_accel_y_m_s2) and not np.any(o.elastic_accel_z_m_s2)
    r = (0.8, 0.05, -0.03)
    got = specific_force_at(o, r)[1:-1]
    want = _lever_arm_oracle(o, r)
    lever = got - specific_force_at(o)[1:-1]
    assert np.max(np.abs(lever)) > 50.0  # the lever-arm terms matter here
    assert np.max(np.abs(got - want)) < 0.05


@pytest.mark.slow
def test_lever_arm_centripetal_term():
    """omega x (omega x r) for pure roll: a point 0.1 m off the axis senses -p^2 r (toward
    the axis), the textbook centripetal acceleration; on the axis, nothing extra."""
    sc = load_scenario("normal").with_overrides({"pitch_rate_rad_s": 0.0, "yaw_rad": 0.0,
                                                 "duration_s": 0.2})
    o = simulate(sc).observation
    p = o.roll_rate_rad_s[0]
    f_axis = specific_force_at(o, (0.5, 0.0, 0.0))
    f_off = specific_force_at(o, (0.0, 0.1, 0.0))
    assert np.allclose(f_off[:, 1] - f_axis[:, 1], -p * p * 0.1, rtol=1e-9)
    assert np.allclose(f_axis, specific_force_at(o), atol=1e-12)


def test_ideal_yaw_gyro_trace_follows_the_yaw_angle(case5):
    """With ideal sensors, integrating the measured rates (roll for the frame, then yaw)
    reproduces r3: trapezoid error over 6 s at 1 kHz, tolerance 2e-4 rad (0.01 deg)."""
    r = ideal_suite(1000.0, initial_yaw_rad=case5.yaw_rad[0]).measure(case5)
    assert np.array_equal(r.gyro_rad_s, body_rates(case5))
    assert np.max(np.abs(r.yaw_gyro_rad - case5.yaw_rad)) < 2e-4


def test_yaw_gyro_drifts_with_a_gyro_bias(case5):
    """A constant bias b on the body-z gyro is, in the non-rolling frame, b cos(phi): it
    averages out over a roll cycle, so the trace error stays below b / p (independent:
    the integral of b cos(p t) is bounded by b / p)."""
    b = 0.01
    suite = InstrumentSuite(Gyroscope(1000.0, constant_bias=(0.0, 0.0, b)), Accelerometer(1000.0),
                            initial_yaw_rad=case5.yaw_rad[0])
    err = suite.measure(case5).yaw_gyro_rad - case5.yaw_rad
    p = case5.roll_rate_rad_s[0]
    assert np.max(np.abs(err)) < 1.2 * b / p + 2e-4
    assert np.max(np.abs(err)) > 0.3 * b / p  # and the bias is visible


def test_elastic_motion_reaches_the_instruments():
    """On the elastic vehicle the gyro turns with the local bending rate at its station and
    the accelerometer adds the bending acceleration there, rotated into the body frame
    (the rotation keeps magnitudes: checked against the aeroballistic components)."""
    o = simulate(load_scenario("case5").with_overrides({"duration_s": 1.0})).observation
    extra_w = gyro_truth(o) - body_rates(o)
    assert np.max(np.abs(o.elastic_yaw_rate_rad_s)) > 1e-3  # bending is there to see
    assert np.allclose(np.hypot(extra_w[:, 1], extra_w[:, 2]),
                       np.hypot(o.elastic_pitch_rate_rad_s, o.elastic_yaw_rate_rad_s))
    rigid_only = simulate(load_scenario("case5").with_overrides(
        {"duration_s": 1.0, "rigid": True})).observation
    assert np.max(np.abs(gyro_truth(rigid_only) - body_rates(rigid_only))) == 0.0
    zero = np.zeros_like(o.t_s)
    no_bending = dataclasses.replace(o, elastic_accel_y_m_s2=zero, elastic_accel_z_m_s2=zero)
    extra_a = specific_force_at(o) - specific_force_at(no_bending)
    assert np.max(np.abs(o.elastic_accel_y_m_s2)) > 1e-3
    assert np.allclose(np.hypot(extra_a[:, 1], extra_a[:, 2]),
                       np.hypot(o.elastic_accel_y_m_s2, o.elastic_accel_z_m_s2))
    assert np.max(np.abs(extra_a[:, 0])) == 0.0
    r = ideal_suite(1000.0, initial_yaw_rad=o.yaw_rad[0]).measure(o)
    assert np.array_equal(r.gyro_rad_s, gyro_truth(o))


@pytest.mark.slow
def test_instrumented_stepper_equals_batch_and_survives_retune():
    """The real-time path's readings equal the batch measurement bit for bit; a retune to the
    same parameters mid-chunk changes nothing; a real retune changes what follows."""
    sc = load_scenario("case5")
    model = build_model(load_vehicle(sc.vehicle), sc)  # simulate's model, without its 6 s run
    ref_obs = simulate(load_scenario("case5").with_overrides({"duration_s": 0.5})).observation
    ref = InstrumentSuite.from_preset("mems-typical", 1000.0, np.random.default_rng(9)).measure(
        ref_obs)
    for retune_at in ((), (100, 117, 131)):
        ist = InstrumentedStepper(
            Stepper(model, 1e-3),
            InstrumentSuite.from_preset("mems-typical", 1000.0, np.random.default_rng(9)))
        rows = [ist.first()[1].gyro_rad_s]
        for i in range(500):
            if i in retune_at:
                ist.retune(model)
            rows.append(ist.advance()[1].gyro_rad_s)
        assert np.array_equal(np.array(rows), ref.gyro_rad_s)
    ist = InstrumentedStepper(
        Stepper(model, 1e-3),
        InstrumentSuite.from_preset("mems-typical", 1000.0, np.random.default_rng(9)))
    ist.first()
    for _ in range(100):
        ist.advance()
    ist.retune(model.retuned(damping_scale=0.2))
    later = np.array([ist.advance()[1].gyro_rad_s for _ in range(400)])
    assert np.max(np.abs(later - ref.gyro_rad_s[101:])) > 1e-3


def test_paper_instrumentation_point(case5):
    """Paper (Case 7 discussion): 'The accelerometers flown in most small rockets do not
    measure data at frequencies below 50 Hz', so the loose-joint vibration could not be
    confirmed from flight data. In Case 5 the 4.3 Hz vibration is in the non-rolling yaw
    rate (PSD at 4.3 Hz at least 5x the normal flight's), while the paper preset's
    accelerometer (noise and quantisation off) passes under 1 % of the true lateral
    specific force, whose content is all below 50 Hz."""
    spec = load_preset("paper-1970s").accelerometer
    normal = simulate(load_scenario("normal").with_overrides({"rigid": True})).observation

    def psd_at(o, f0):
        f, p = welch(o.yaw_rate_rad_s[1000:], fs=1000.0, nperseg=4096)
        return p[np.abs(f - f0) < 0.3].max()

    assert psd_at(case5, 4.3) > 5.0 * psd_at(normal, 4.3)
    acc = Accelerometer(1000.0, band_hz=spec.band_hz, filter_order=spec.filter_order)
    truth = specific_force_at(case5)
    out = acc.measure(case5.t_s, truth)
    settle = case5.t_s > 0.5
    assert np.std(out[settle, 1]) < 0.01 * np.std(truth[settle, 1])
    f, p = welch(truth[settle, 1], fs=1000.0, nperseg=2048)
    assert p[f < 50.0].sum() > 0.99 * p.sum()


@pytest.mark.slow
def test_simulate_with_sensors_columns_and_determinism(tmp_path):
    """--sensors adds the instrument columns; the same seed gives the same telemetry and
    another seed does not."""
    paths = [tmp_path / f"{i}.csv" for i in range(3)]
    for path, seed in zip(paths, (5, 5, 6), strict=True):
        assert main(["simulate", "case1", "--duration", "1", "--sensors", "mems-typical",
                     "--seed", str(seed), "--out", str(path)]) == 0
    a, b, c = (read_csv(p) for p in paths)
    names = [f"gyro_{x}_rad_s" for x in "xyz"] + [f"accel_{x}_m_s2" for x in "xyz"]
    for n in [*names, "yaw_gyro_rad"]:
        assert np.array_equal(a.channels[n], b.channels[n])
    assert not np.array_equal(a.channels["gyro_y_rad_s"], c.channels["gyro_y_rad_s"])
    # The noise through the whole command-line path: minus the same preset with noise and
    # random walk off (independently built), what is left is white noise of the datasheet
    # density, sigma = N sqrt(rate) (0.014 deg/s/rtHz at 1 kHz: 7.7 mrad/s). Tolerance 15 %.
    quiet = from_preset("mems-typical", 1000.0, noise=False)
    obs = simulate(load_scenario("case1").with_overrides({"duration_s": 1.0})).observation
    clean = InstrumentSuite(quiet.gyroscope, quiet.accelerometer,
                            initial_yaw_rad=obs.yaw_rad[0]).measure(obs)
    residual = a.channels["gyro_y_rad_s"] - clean.gyro_rad_s[:, 1]
    sigma = np.radians(0.014) * np.sqrt(1000.0)
    assert np.std(residual) == pytest.approx(sigma, rel=0.15)
    assert a.units["gyro_y_rad_s"] == "rad/s" and a.units["accel_x_m_s2"] == "m/s^2"

"""The run loop's readings (sim.instruments.InstrumentedStepper, as telemetry.runner builds
it): ideal at the instrument stations, presets seeded, live retune with and without
sensors; and the attitude the wire reports (telemetry.attitude)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.instruments import (
    InstrumentedStepper,
    accel_position_m,
    build_instruments,
    gyro_truth,
    specific_force_at,
    stack,
)
from sim.integrate import Stepper
from sim.model import build_model
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle
from telemetry.attitude import attitude_of, euler_to_quaternion, wrap_pi


def _run(preset, seed=0, n=200, retune_at=None, damping_scale=4.0):
    sc = load_scenario("normal").with_overrides({"seed": seed})
    veh = load_vehicle(sc.vehicle)
    st = Stepper(build_model(veh, sc), 1.0 / sc.rate_hz)
    inst = InstrumentedStepper(st, build_instruments(veh, sc, preset))
    out = [inst.first()]
    for k in range(1, n):
        if k == retune_at:
            inst.retune(st.model.retuned(damping_scale=damping_scale))
        out.append(inst.advance())
    return out


def _gyro(out) -> np.ndarray:
    return np.array([r.gyro_rad_s for _, r in out])


def test_ideal_readings_are_the_truth_at_the_stations():
    """Ideal sensors: the gyro reads the truth at its station, the accelerometer the
    specific force at its lever arm (the closed-form check of that formula is in
    tests/test_instruments.py), the yaw gyro the yaw angle; one sample at a time as the
    run hands them out equals the batch formulas on the same samples."""
    out = _run(None)
    veh = load_vehicle("nitehawk9")
    o = stack([obs for obs, _ in out])
    np.testing.assert_array_equal(_gyro(out), gyro_truth(o))
    accel = np.array([r.accel_m_s2 for _, r in out])
    np.testing.assert_array_equal(accel, specific_force_at(o, accel_position_m(veh)))
    assert [r.yaw_gyro_rad for _, r in out] == o.yaw_rad.tolist()
    # the accelerometer is off the mass center: the lever arm shows
    assert accel_position_m(veh)[0] != 0.0
    assert np.max(np.abs(accel - specific_force_at(o))) > 1e-3
    assert len(out) == 200 and all(r.all_valid for _, r in out)


@pytest.mark.slow
def test_preset_readings_are_seeded_and_noisy():
    a = _run("mems-typical", seed=1)
    b = _run("mems-typical", seed=1)
    c = _run("mems-typical", seed=2)
    ga, gb, gc = _gyro(a), _gyro(b), _gyro(c)
    truth = np.array([float(o.body_rate_x_rad_s) for o, _ in a])
    assert np.array_equal(ga, gb)  # same seed, same readings
    assert not np.array_equal(ga, gc)
    assert not np.allclose(ga[:, 0], truth, atol=1e-9)  # not ideal


@pytest.mark.parametrize("preset", [None, "mems-typical"])
@pytest.mark.slow
def test_retune_takes_effect_at_the_next_sample(preset):
    """A live retune mid-chunk (sample 100 of 32-sample chunks): the readings before it
    are untouched, the motion changes after it, and the readings of the whole retuned
    stream are exactly what fresh instruments (same seed) measure on its samples in one
    batch: the sensors' state (filters, random walk, noise draws, yaw integration) went
    on as if there had been no lookahead to undo."""
    base = _run(preset, n=300)
    tuned = _run(preset, n=300, retune_at=100)
    assert [r for _, r in base[:100]] == [r for _, r in tuned[:100]]
    assert base[299][0].pitch_rate_rad_s != tuned[299][0].pitch_rate_rad_s
    assert not np.array_equal(_gyro(base)[150:], _gyro(tuned)[150:])
    sc = load_scenario("normal")
    batch = build_instruments(load_vehicle(sc.vehicle), sc, preset).measure(
        stack([o for o, _ in tuned]))
    np.testing.assert_array_equal(_gyro(tuned), batch.gyro_rad_s)
    np.testing.assert_array_equal(np.array([r.accel_m_s2 for _, r in tuned]), batch.accel_m_s2)
    assert [r.yaw_gyro_rad for _, r in tuned] == batch.yaw_gyro_rad.tolist()


def test_attitude_convention():
    obs, _ = _run(None, n=2)[1]
    att = attitude_of(obs)
    assert -math.pi <= att.roll_rad < math.pi
    assert att.roll_rad == pytest.approx(wrap_pi(float(obs.roll_angle_rad)))
    assert (att.pitch_rad, att.yaw_rad) == (float(obs.pitch_rad), float(obs.yaw_rad))
    w, x, y, z = euler_to_quaternion(0.3, -0.2, 0.1)
    # back to Euler (ZYX) to check the convention
    assert math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)) == pytest.approx(0.3)
    assert math.asin(2 * (w * y - z * x)) == pytest.approx(-0.2)
    assert math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)) == pytest.approx(0.1)
    assert wrap_pi(3 * math.pi) == pytest.approx(-math.pi)

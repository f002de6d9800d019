"""Sensor readings in the run: ideal at the instrument stations, presets seeded, live retune."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.integrate import Stepper
from sim.model import build_model
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle
from telemetry.sensors import (
    attitude_of,
    euler_to_quaternion,
    ideal_readings,
    make_instruments,
    wrap_pi,
)


def _run(preset, seed=0, n=200, retune_at=None):
    sc = load_scenario("normal").with_overrides({"seed": seed})
    veh = load_vehicle(sc.vehicle)
    st = Stepper(build_model(veh, sc), 1.0 / sc.rate_hz)
    inst = make_instruments(st, veh, sc, preset)
    out = [inst.first()]
    for k in range(1, n):
        if k == retune_at:
            inst.retune(st.model.retuned(damping_scale=4.0))
        out.append(inst.advance())
    return out


def test_ideal_readings_are_the_truth_at_the_stations():
    out = _run(None)
    for obs, rd in out[::37]:
        ref = ideal_readings(obs)
        assert rd.gyro_rad_s[0] == float(obs.body_rate_x_rad_s)
        assert rd.yaw_gyro_rad == float(obs.yaw_rad)  # ideal yaw gyro: the yaw angle
        # the accelerometer sits off the mass center: close to, not equal to, the CG force
        assert rd.accel_m_s2[0] == pytest.approx(ref.accel_m_s2[0], abs=5.0)
    assert len(out) == 200


def test_preset_readings_are_seeded_and_noisy():
    a = _run("mems-typical", seed=1)
    b = _run("mems-typical", seed=1)
    c = _run("mems-typical", seed=2)
    ga = np.array([r.gyro_rad_s for _, r in a])
    gb = np.array([r.gyro_rad_s for _, r in b])
    gc = np.array([r.gyro_rad_s for _, r in c])
    truth = np.array([float(o.body_rate_x_rad_s) for o, _ in a])
    assert np.array_equal(ga, gb)  # same seed, same readings
    assert not np.array_equal(ga, gc)
    assert not np.allclose(ga[:, 0], truth, atol=1e-9)  # not ideal


def test_retune_takes_effect_at_the_next_sample_with_sensors():
    base = _run(None, n=120)
    tuned = _run(None, n=120, retune_at=100)
    assert [r for _, r in base[:100]] == [r for _, r in tuned[:100]]
    assert base[119][0].pitch_rate_rad_s != tuned[119][0].pitch_rate_rad_s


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

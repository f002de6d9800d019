"""Alignment recovers known offsets; metrics equal hand-computed values."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from replay.align import (
    align_auto,
    align_event,
    common_time_base,
    detect_burnout,
    interp_finite,
    resample,
)
from replay.metrics import compare, coning_envelope, dominant_frequency, first_exceed, rms
from sim.errors import InputError
from telemetry.trace import Trace


def _chirp(t: np.ndarray) -> np.ndarray:
    return np.sin(2 * np.pi * (2.0 + 0.4 * t) * t) * np.exp(-0.15 * t)


@pytest.mark.parametrize("offset, rate_hz, seed", [(12.3456, 250.0, 1), (-3.21, 100.0, 2),
                                                    (0.0371, 1000.0, 3)])
def test_auto_alignment_within_one_sample(offset, rate_hz, seed):
    rng = np.random.default_rng(seed)
    ts = np.arange(0.0, 6.0, 0.001)
    sim = Trace(ts, {"gyro_y_rad_s": _chirp(ts), "gyro_z_rad_s": _chirp(ts + 0.1)})
    # recorded clock: t_rec = t_sim - offset, over 0.5..5.5 s of simulated time, noisy,
    # sampled at its own rate with a phase that is not on the simulation grid
    tr = np.arange(0.5, 5.5, 1.0 / rate_hz) + 0.37 / rate_hz - offset
    noise = 0.1 * rng.standard_normal((2, tr.size))
    rec = Trace(tr, {"gyro_y_rad_s": _chirp(tr + offset) + noise[0],
                     "gyro_z_rad_s": _chirp(tr + offset + 0.1) + noise[1]})
    a = align_auto(rec, sim)
    assert abs(a.offset_s - offset) < 1.0 / rate_hz
    assert 0.9 < a.confidence <= 1.0


def test_auto_alignment_low_confidence_on_unrelated():
    rng = np.random.default_rng(0)
    t = np.arange(0, 5, 0.01)
    a = align_auto(Trace(t, {"gyro_x_rad_s": rng.standard_normal(t.size)}),
                   Trace(t, {"gyro_x_rad_s": rng.standard_normal(t.size)}))
    assert a.confidence < 0.5


def test_burnout_event_from_accel_drop():
    t = np.arange(-1.0, 20.0, 0.005)
    # pad (+g), boost at 60 m/s^2 ramping to 40, tail-off crossing zero at 7.5 s,
    # coast drag -15 m/s^2, then a parachute shock of -120 at 18 s; axis points aft
    a = np.where(t < 0, 9.8, 60 - 2.5 * t)
    a = np.where(t > 7.0, 42.5 - 85 * (t - 7.0), a)
    a = np.maximum(a, -15.0)
    a = np.where((t > 18) & (t < 18.2), -120.0, a)
    rng = np.random.default_rng(4)
    got = detect_burnout(t, -a + 0.5 * rng.standard_normal(t.size))
    # exact crossing of the noiseless curve: 42.5 = 85 (t - 7) -> t = 7.5
    assert got == pytest.approx(7.5, abs=0.005)
    with pytest.raises(InputError, match="no boost"):
        detect_burnout(t, np.full(t.size, 9.8))


def test_event_alignment_phase_column():
    ts = np.arange(0, 6, 0.001)
    sim = Trace(ts, {"gyro_x_rad_s": ts * 0, "accel_x_m_s2": 40 - 60 * ts})  # zero at 2/3 s
    tr = np.arange(10, 16, 0.01)
    rec = Trace(tr, {"gyro_x_rad_s": tr * 0},
                metadata={"phases": json.dumps([[10.0, "boost"], [11.5, "coast"]])})
    a = align_event(rec, sim)
    assert a.offset_s == pytest.approx(2 / 3 - 11.5, abs=1e-3)
    assert "phase boost->coast" in a.detail


def test_resample_keeps_dropouts_as_gaps():
    t = np.concatenate([np.arange(0, 1, 0.01), np.arange(1.5, 2, 0.01)])
    tr = Trace(t, {"v_rad_s": t.copy()})
    out = resample(tr, np.array([0.5, 1.2, 1.75]))
    assert out.channels["v_rad_s"][0] == pytest.approx(0.5)
    assert math.isnan(out.channels["v_rad_s"][1])
    assert out.channels["v_rad_s"][2] == pytest.approx(1.75)
    assert math.isnan(interp_finite(np.array([5.0]), t, t)[0])  # outside: NaN


def test_common_time_base_and_no_overlap():
    a = Trace(np.arange(0, 2, 0.01), {})
    b = Trace(np.arange(0.5, 3, 0.001), {})
    tb = common_time_base(a, b)
    assert tb[0] == pytest.approx(0.5) and tb[-1] == pytest.approx(1.99)
    assert np.diff(tb) == pytest.approx(0.01)  # the lower rate
    with pytest.raises(InputError, match="do not overlap"):
        common_time_base(a, b, offset_s=10.0)


def test_metrics_hand_computed():
    t = np.arange(0, 4, 0.001)
    # recorded - simulated = 0.3 sin(...): rms 0.3/sqrt(2) over whole periods
    sim = Trace(t, {"gyro_x_rad_s": np.zeros_like(t), "gyro_y_rad_s": np.sin(2 * np.pi * 5 * t),
                    "gyro_z_rad_s": np.cos(2 * np.pi * 5 * t)})
    rec = Trace(t, {"gyro_x_rad_s": np.zeros_like(t),
                    "gyro_y_rad_s": 1.3 * np.sin(2 * np.pi * 5 * t),
                    "gyro_z_rad_s": np.where(t < 2, 0.05, 0.2) * np.cos(2 * np.pi * 5 * t)})
    m = compare(rec, sim)
    assert m.axes["y"].rms_residual_rad_s == pytest.approx(0.3 / math.sqrt(2), rel=1e-3)
    assert m.axes["y"].peak_recorded_rad_s == pytest.approx(1.3, rel=1e-6)
    assert m.axes["y"].dominant_recorded_hz == pytest.approx(5.0, abs=0.3)
    assert m.axes["y"].zero_crossing_simulated_hz == pytest.approx(5.0, rel=1e-3)
    # transverse magnitude: sim is exactly 1 everywhere
    env_s, unit = coning_envelope(sim)
    assert unit == "rad/s" and env_s == pytest.approx(1.0)
    # recorded transverse envelope crosses 0.0873 rad/s (5 deg/s) when z grows at 2 s:
    # |(1.3 sin, 0.2 cos)| >= 0.2 and the window (0.25 s half) reaches 2 s from 1.75 s
    assert m.first_exceed_recorded_s == pytest.approx(0.0, abs=0.01)  # y alone is 1.3
    assert rms(np.array([3.0, 4.0, np.nan])) == pytest.approx(math.sqrt(12.5))
    assert first_exceed(t, np.where(t > 1.234, 6.0, 0.0), 5.0) == pytest.approx(1.235)
    assert first_exceed(t, np.zeros_like(t), 5.0) is None
    j = json.loads(m.to_json())
    assert j["axes"]["x"]["dominant_recorded_hz"] is None  # no oscillation: null, not NaN


def test_angle_envelope_and_spec_threshold():
    t = np.arange(0, 3, 0.001)
    ang = np.where(t < 1.5, 2.0, 6.0) + 0 * t
    tr = Trace(t, {"gyro_y_rad_s": 0 * t, "gyro_z_rad_s": 0 * t, "total_angle_deg": ang})
    m = compare(tr, tr)
    assert m.envelope_unit == "deg" and m.envelope_threshold == 5.0
    # running max over a 0.5 s window sees the step 0.25 s early
    assert m.first_exceed_recorded_s == pytest.approx(1.25, abs=0.002)


def test_dominant_frequency_tracks_a_step():
    t = np.arange(0, 4, 0.002)
    y = np.where(t < 2, np.sin(2 * np.pi * 3 * t), np.sin(2 * np.pi * 11 * t))
    tt, f = dominant_frequency(t, y, 0.5)
    assert np.all(np.abs(f[tt < 1.7] - 3) < 0.5) and np.all(np.abs(f[tt > 2.3] - 11) < 0.5)

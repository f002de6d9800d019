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


def test_auto_confidence_is_pearson_r_over_the_overlap():
    """The documented confidence: Pearson's r over the overlap, each overlap's own mean
    subtracted. The recorded trace is a window of the simulated one plus a constant, on a
    trend: at the true lag r is 1 (np.corrcoef on the overlapping samples, the reference),
    whatever the whole series' means."""
    t_sim = np.arange(0.0, 10.0, 0.01)
    y_sim = np.sin(2 * np.pi * 1.3 * t_sim) + 0.5 * t_sim
    offset = 3.0  # t_sim = t_rec + offset
    t_rec = np.arange(0.0, 3.0, 0.01)
    y_rec = np.interp(t_rec + offset, t_sim, y_sim) + 2.0
    sim = Trace(t_sim, {"gyro_x_rad_s": y_sim})
    rec = Trace(t_rec, {"gyro_x_rad_s": y_rec})
    a = align_auto(rec, sim, channels=("gyro_x_rad_s",))
    assert a.offset_s == pytest.approx(offset, abs=0.01)
    overlap = np.interp(t_rec + a.offset_s, t_sim, y_sim)
    assert a.confidence == pytest.approx(np.corrcoef(y_rec, overlap)[0, 1], abs=2e-3)
    assert a.confidence > 0.999


def _cats_times() -> np.ndarray | None:
    from helpers.replay_files import CATS_LOG

    if not CATS_LOG.is_file():
        return None
    return np.loadtxt(CATS_LOG, delimiter=",", skiprows=1, usecols=(0,))


def _patterns() -> dict[str, np.ndarray]:
    """Irregular timestamp patterns: random jitter, dropouts, a mixed rate; and the real
    flight log's own timestamps, jittered and with gaps cut out."""
    rng = np.random.default_rng(15)
    out = {
        "jittered": np.cumsum(rng.uniform(0.001, 0.007, 3000)),
        "gaps": np.delete(np.arange(0, 12, 0.004), np.r_[500:900, 1500:1520, 2200:2600]),
        "two rates": np.concatenate([np.arange(0, 4, 0.008), 4 + np.arange(0, 4, 0.003)]),
        # a bursty logger: two samples 2 ms apart, then 8 ms (median 2 ms, mean 4 ms)
        "bursty": np.cumsum(np.tile([0.002, 0.002, 0.008], 1000)),
    }
    cats = _cats_times()
    if cats is not None:
        c = cats[:3000]
        c = c + rng.uniform(-0.003, 0.003, c.size)  # the 100 Hz log's pattern, jittered
        out["cats jittered"] = np.sort(np.delete(c, np.r_[800:950, 2000:2010]))
    return out


@pytest.mark.parametrize("name", ["jittered", "gaps", "two rates", "bursty", "cats jittered"])
def test_dominant_frequency_on_irregular_timestamps(name):
    """A pure 20 Hz sine sampled at irregular real-world times reads 20 Hz (reference:
    the sine's own frequency; tolerance 0.3 Hz, a sixth of the 2 Hz resolution of the
    0.5 s segments). On the bursty pattern the naive FFT of the samples as if uniform
    at the median rate (what replay did) reads about 2x off: the pattern tells."""
    pats = _patterns()
    if name not in pats:
        from helpers.replay_files import CATS_ABSENT

        pytest.skip(CATS_ABSENT)
    t = pats[name]
    y = np.sin(2 * np.pi * 20.0 * t)
    tr = Trace(t, {"gyro_x_rad_s": y})
    m = compare(tr, None)
    assert m.axes["x"].dominant_recorded_hz == pytest.approx(20.0, abs=0.3)
    fs = 1.0 / np.median(np.diff(t))
    spec = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(y.size)))
    naive = np.fft.rfftfreq(y.size, 1.0 / fs)[np.argmax(spec[1:]) + 1]
    if name == "bursty":
        assert abs(naive - 20.0) > 2.0


def test_dominant_frequency_ignores_flat_and_gap_segments():
    """One flat stretch and one gap no longer turn the whole axis into '-': the median
    is over the segments with a signal (11 Hz sine, reference its frequency)."""
    t = np.delete(np.arange(0, 10, 0.002), np.r_[2000:2600])
    y = np.sin(2 * np.pi * 11.0 * t)
    y[(t > 6) & (t < 7.5)] = 0.0
    c, f = dominant_frequency(t, y, 0.5)
    assert np.isnan(f[(c > 6.3) & (c < 7.2)]).all()  # flat: no signal
    assert np.isnan(f[(c > 4.1) & (c < 5.1)]).all()  # inside the gap
    m = compare(Trace(t, {"gyro_x_rad_s": y}), None)
    assert m.axes["x"].dominant_recorded_hz == pytest.approx(11.0, abs=0.3)


def test_spectrogram_shows_both_tones_as_lines():
    """Two tones (6.4 Hz coning and 20 Hz, the second stronger) over 30 s at 1 kHz with
    jittered stamps: in every frame the strongest row is at 20 Hz and the strongest below
    15 Hz at 6.4 Hz, within one 2 Hz bin (reference: the tones' own frequencies); the
    image keeps its fixed size whatever the length."""
    from replay.metrics import spectrogram

    rng = np.random.default_rng(4)
    t = np.cumsum(rng.uniform(0.0008, 0.0012, 30_000))
    y = 0.4 * np.sin(2 * np.pi * 6.4 * t) + np.sin(2 * np.pi * 20.0 * t)
    ts, f, power = spectrogram(t, y, 0.5, max_frames=100)
    assert power.shape == (f.size, 100) and ts.size == 100
    assert np.all(np.abs(f[np.argmax(power, axis=0)] - 20.0) <= 2.0)
    low = f < 15
    assert np.all(np.abs(f[low][np.argmax(power[low], axis=0)] - 6.4) <= 2.0)

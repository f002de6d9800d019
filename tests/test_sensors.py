"""Tests of the instrument models in `sim.sensors` (gyroscope, accelerometer, noise, band).

References: the paper (Nitehawk 9, "Dynamics of Sounding Rockets at Burnout") for the
50 Hz accelerometer limit; IEEE Std 952 for the Allan-deviation forms of white noise
(N / sqrt(tau)) and rate random walk (K * sqrt(tau / 3)). Every random run is seeded,
so each figure below is deterministic; tolerances are set several standard errors of
the estimate wide and are stated in each docstring.
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import signal

from sim.sensors import (
    Accelerometer,
    BandFilter,
    Gyroscope,
    SensorSpec,
    allan_deviation,
    from_preset,
    load_preset,
)
from sim.units import G0_M_S2


def tone_amplitudes(y: np.ndarray, rate_hz: float, freqs_hz: list[float]) -> np.ndarray:
    """Amplitude of each tone from a rectangular-window FFT with the tones on exact bins."""
    n = y.shape[0]
    spectrum = np.fft.rfft(y, axis=0)
    bins = [round(f * n / rate_hz) for f in freqs_hz]
    assert all(abs(b * rate_hz / n - f) < 1e-9 for b, f in zip(bins, freqs_hz, strict=True))
    scale = np.where(np.array(bins) == 0, 1.0, 2.0) / n
    return np.abs(spectrum[bins]) * (scale[:, None] if y.ndim == 2 else scale)


def db(ratio: np.ndarray | float) -> np.ndarray:
    return 20.0 * np.log10(np.abs(ratio))


def noise_free(spec: SensorSpec) -> SensorSpec:
    """The spec with its random errors and quantisation off (filter tests measure the band)."""
    return dataclasses.replace(spec, noise_density=0.0, random_walk=0.0, resolution=0.0)


# --- Pass band --------------------------------------------------------------------------


@pytest.mark.parametrize("rate_hz", [1000.0, 2000.0])
def test_paper_accelerometer_nothing_below_50_hz(rate_hz: float) -> None:
    """Paper preset accelerometer: 27 Hz >= 40 dB down, 120 Hz within 1 dB, DC removed.

    Reference: the paper, "The accelerometers flown in most small rockets do not measure
    data at frequencies below 50 Hz". Input: 5 g DC + 10 g at 27 Hz + 10 g at 120 Hz on
    x, noise and quantisation off, first 1 s (filter transient) discarded, 2 s analysed
    by FFT with both tones on exact bins. Tolerances: -40 dB at 27 Hz and DC; +-1 dB at
    120 Hz (the preset's +2 % scale-factor error on x is +0.17 dB of it). Measured:
    27 Hz -53.5 dB (2 kHz) / -53.9 dB (1 kHz), 120 Hz +0.17 dB, DC below -300 dB.
    """
    spec = noise_free(load_preset("paper-1970s").accelerometer)
    acc = Accelerometer.from_spec(spec, rate_hz)
    n = int(3 * rate_hz)
    t = np.arange(n) / rate_hz
    x = np.zeros((n, 3))
    a = 10.0 * G0_M_S2
    x[:, 0] = 5.0 * G0_M_S2 + a * np.sin(2 * np.pi * 27.0 * t) + a * np.sin(2 * np.pi * 120.0 * t)
    y = acc.measure(t, x)[int(rate_hz):, 0]
    dc, a27, a120 = tone_amplitudes(y, rate_hz, [0.0, 27.0, 120.0])
    assert db(a27 / a) <= -40.0, db(a27 / a)
    assert abs(db(a120 / a)) <= 1.0, db(a120 / a)
    assert db(dc / (5.0 * G0_M_S2)) <= -40.0
    # The FFT estimate agrees with the designed response (0.1 dB), so the band is the
    # filter's and not an artefact of the measurement.
    h = acc.filter.response([27.0, 120.0])
    gain = 1.0 + spec.vector("scale_factor_error")[0]
    np.testing.assert_allclose(db(np.array([a27, a120]) / (a * gain)), db(h), atol=0.1)


@pytest.mark.parametrize("section", ["gyroscope", "accelerometer"])
def test_mems_preset_low_pass(section: str) -> None:
    """MEMS preset low-pass: 20 Hz within 0.1 dB, 400 Hz at least 40 dB down.

    Reference: the preset's band_high (gyro 116 Hz, accel 145 Hz, 4th-order Butterworth)
    at the 1 kHz ODR; design response -72.5 dB (gyro) / -63.8 dB (accel) at 400 Hz.
    Tones of amplitude 1 (rad/s or m/s^2) on z, noise and quantisation off, 1 s transient
    discarded, 2 s FFT. Tolerance: 0.1 dB pass band (the preset's z scale-factor error is
    +0.3 % / +0.4 %, i.e. 0.03 dB), 40 dB stop band.
    """
    preset = load_preset("mems-typical")
    spec = noise_free(getattr(preset, section))
    cls = Gyroscope if section == "gyroscope" else Accelerometer
    sensor = cls.from_spec(spec, preset.rate_hz)
    fs = preset.rate_hz
    t = np.arange(int(3 * fs)) / fs
    x = np.zeros((t.size, 3))
    x[:, 2] = np.sin(2 * np.pi * 20.0 * t) + np.sin(2 * np.pi * 400.0 * t)
    kwargs = {"specific_force": np.zeros_like(x)} if section == "gyroscope" else {}
    y = sensor.measure(t, x, **kwargs)[int(fs):, 2]
    a20, a400 = tone_amplitudes(y, fs, [20.0, 400.0])
    assert abs(db(a20)) <= 0.1, db(a20)
    assert db(a400) <= -40.0, db(a400)


def test_band_pass_and_no_filter() -> None:
    """band_hz=(a, b) is a band-pass; (None, None) is no filter at all (exact identity).

    Reference: Butterworth design, -3.01 dB at each edge (tolerance 0.01 dB) and the
    centre within 0.01 dB of unity.
    """
    bp = BandFilter((20.0, 200.0), 1000.0, 4)
    edges = db(bp.response([20.0, 200.0]))
    np.testing.assert_allclose(edges, -3.0103, atol=0.01)
    assert abs(db(bp.response(63.0))[0]) < 0.01
    gyro = Gyroscope(500.0, band_hz=(None, None))
    x = np.random.default_rng(0).normal(size=(50, 3))
    np.testing.assert_array_equal(gyro.measure(np.arange(50) / 500.0, x), x)


def test_band_edges_validated() -> None:
    """An edge at/above Nyquist, or low >= high, is a ValueError naming band_hz."""
    with pytest.raises(ValueError, match="Nyquist"):
        Accelerometer(200.0, band_hz=(None, 100.0))
    with pytest.raises(ValueError, match="band_hz"):
        Accelerometer(1000.0, band_hz=(100.0, 50.0))
    with pytest.raises(ValueError, match="band_hz"):
        Gyroscope(1000.0, band_hz=(-1.0, None))


# --- Noise ------------------------------------------------------------------------------


@pytest.mark.parametrize("cls", [Gyroscope, Accelerometer])
def test_white_noise_matches_density(cls: type) -> None:
    """Allan deviation and PSD of a noise-only run match noise_density within 10 %.

    Reference: IEEE Std 952, white noise of density N has ADEV(tau) = N / sqrt(tau);
    with per-sample sigma N*sqrt(fs) the one-sided PSD is 2 N^2. 200 s at 1 kHz, 3 axes,
    seed 1. Tolerance 10 % on ADEV*sqrt(tau)/N at tau = 0.01 s and 0.1 s (standard
    error about 1 % and 3 %) and on the Welch PSD level. Measured: within 1.5 %.
    """
    density, fs, n = 0.01, 1000.0, 200_000
    sensor = cls(fs, noise_density=density, rng=np.random.default_rng(1))
    y = sensor.measure(np.arange(n) / fs, np.zeros((n, 3)))
    taus, adev = allan_deviation(y, fs, m=np.array([10, 100]))
    ratio = adev * np.sqrt(taus)[:, None] / density
    np.testing.assert_allclose(ratio, 1.0, rtol=0.10)
    f, psd = signal.welch(y, fs=fs, nperseg=4096, axis=0)
    level = psd[(f > 5.0) & (f < 0.45 * fs)].mean(axis=0)
    np.testing.assert_allclose(level / (2.0 * density**2), 1.0, rtol=0.10)
    # Per-sample sigma convention, stated in the docstrings.
    np.testing.assert_allclose(y.std(axis=0), density * np.sqrt(fs), rtol=0.02)


def test_bias_random_walk_slope_and_growth() -> None:
    """Random-walk bias: ADEV slope +1/2 at long tau, variance growing as K^2 t.

    Reference: IEEE Std 952, rate random walk K has ADEV(tau) = K sqrt(tau / 3). 2000 s
    at 100 Hz, noise off, 3 axes, seed 2. Tolerances: log-log slope over tau = 1..30 s
    within 0.5 +- 0.1; level at tau = 1, 3, 10 s within 15 %; variance of the bias
    increments over 1 s and 4 s within 10 % of K^2 * lag (standard errors 2 % and 4 %).
    """
    k, fs, n = 1e-3, 100.0, 200_000
    gyro = Gyroscope(fs, random_walk=k, rng=np.random.default_rng(2))
    y = gyro.measure(np.arange(n) / fs, np.zeros((n, 3)))
    taus, adev = allan_deviation(y, fs, m=np.array([100, 300, 1000, 3000]))
    slope = np.polyfit(np.log(taus), np.log(adev.mean(axis=1)), 1)[0]
    assert abs(slope - 0.5) < 0.1, slope
    np.testing.assert_allclose(adev[:3] / (k * np.sqrt(taus[:3] / 3))[:, None], 1.0, rtol=0.15)
    for lag_s in (1.0, 4.0):
        lag = int(lag_s * fs)
        inc = y[lag::lag] - y[:-lag:lag]
        np.testing.assert_allclose(inc.var(axis=0) / (k**2 * lag_s), 1.0, rtol=0.10)


def test_white_and_walk_give_the_allan_bathtub() -> None:
    """White noise + random walk: ADEV slope -1/2 at short tau, +1/2 at long tau.

    Reference: IEEE Std 952 (the two asymptotes cross at tau = sqrt(3) N / K = 1.7 s
    here). 2000 s at 100 Hz, seed 3. Tolerance 0.1 on each slope.
    """
    fs, n = 100.0, 200_000
    acc = Accelerometer(fs, noise_density=0.01, random_walk=0.01, rng=np.random.default_rng(3))
    y = acc.measure(np.arange(n) / fs, np.zeros((n, 3)))
    short_t, short = allan_deviation(y, fs, m=np.array([1, 3, 10]))
    long_t, long = allan_deviation(y, fs, m=np.array([3000, 10000]))
    s_short = np.polyfit(np.log(short_t), np.log(short.mean(axis=1)), 1)[0]
    s_long = np.polyfit(np.log(long_t), np.log(long.mean(axis=1)), 1)[0]
    assert abs(s_short + 0.5) < 0.1, s_short
    assert abs(s_long - 0.5) < 0.1, s_long


def test_allan_deviation_helper() -> None:
    """The helper: zero for a constant, sqrt(1/2)*step for a +-1 square wave at m = 1.

    Reference: definition, AVAR = <(ybar_{k+1} - ybar_k)^2> / 2; for an alternating
    +-1 record every difference is 2, so ADEV(tau0) = sqrt(4 / 2) = sqrt(2). Exact.
    """
    _, a = allan_deviation(np.full(100, 3.0), 10.0, m=np.array([1, 5]))
    np.testing.assert_allclose(a, 0.0, atol=1e-12)
    alt = np.where(np.arange(101) % 2 == 0, 1.0, -1.0)
    _, a = allan_deviation(alt, 1.0, m=np.array([1]))
    np.testing.assert_allclose(a, np.sqrt(2.0), rtol=1e-12)
    with pytest.raises(ValueError):
        allan_deviation(alt, 1.0, m=np.array([60]))


# --- Streaming and determinism ----------------------------------------------------------


def _flight_inputs(n: int, fs: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(99)
    t = np.arange(n) / fs
    omega = np.column_stack([0.3 * np.sin(6 * t), 0.2 * np.cos(9 * t), 20.0 + 0.1 * t])
    omega += 0.05 * rng.normal(size=omega.shape)
    force = np.column_stack([np.zeros(n), np.zeros(n), 30.0 + 5.0 * np.sin(40 * t)])
    return t, omega, force


@pytest.mark.parametrize("preset", ["mems-typical", "paper-1970s"])
def test_step_equals_measure(preset: str) -> None:
    """measure() over a run equals step() sample by sample from a fresh sensor, same seed.

    Every imperfection of the preset is on (noise, walk, filter, g-sensitivity,
    saturation, quantisation). Tolerance: exact (bit for bit).
    """
    n, fs = 400, load_preset(preset).rate_hz
    t, omega, force = _flight_inputs(n, fs)
    batch = from_preset(preset, rng=np.random.default_rng(5))
    g_batch, a_batch = batch.measure(t, omega, force)
    live = from_preset(preset, rng=np.random.default_rng(5))
    steps = [live.step(omega[i], force[i]) for i in range(n)]
    np.testing.assert_array_equal(np.array([s[0] for s in steps]), g_batch)
    np.testing.assert_array_equal(np.array([s[1] for s in steps]), a_batch)


@settings(max_examples=25, deadline=None)
@given(cuts=st.lists(st.integers(min_value=0, max_value=300), max_size=6))
def test_chunked_measure_equals_one_call(cuts: list[int]) -> None:
    """measure() over consecutive chunks equals one call over the whole record (exact).

    Unquantised, so that any rounding difference between the two paths would show.
    """
    fs = 1000.0
    t, omega, force = _flight_inputs(300, fs)

    def make() -> Gyroscope:
        return Gyroscope(fs, noise_density=1e-3, random_walk=1e-2, band_hz=(None, 100.0),
                         filter_order=4, g_sensitivity=1e-3, rng=np.random.default_rng(8))

    whole = make().measure(t, omega, specific_force=force)
    gyro = make()
    edges = [0, *sorted(cuts), 300]
    parts = [gyro.measure(t[a:b], omega[a:b], specific_force=force[a:b])
             for a, b in itertools.pairwise(edges)]
    np.testing.assert_array_equal(np.vstack(parts), whole)


def test_seed_reproduces_and_differs() -> None:
    """Same seed -> identical output; another seed -> different; reset() replays (exact)."""
    fs, n = 1000.0, 200
    t, _, force = _flight_inputs(n, fs)

    def run(seed: int) -> np.ndarray:
        acc = from_preset("mems-typical", fs, np.random.default_rng(seed)).accelerometer
        return acc.measure(t, force)

    np.testing.assert_array_equal(run(11), run(11))
    assert not np.array_equal(run(11), run(12))
    acc = from_preset("mems-typical", fs, np.random.default_rng(11)).accelerometer
    first = acc.measure(t, force)
    acc.reset()
    np.testing.assert_array_equal(acc.measure(t, force), first)


def test_imu_sensors_have_independent_streams() -> None:
    """The preset IMU's gyro output does not depend on whether the accelerometer ran first."""
    fs = 1000.0
    t, omega, force = _flight_inputs(100, fs)
    a = from_preset("mems-typical", fs, np.random.default_rng(4))
    g_first = a.gyroscope.measure(t, omega, specific_force=force)
    b = from_preset("mems-typical", fs, np.random.default_rng(4))
    b.accelerometer.measure(t, force)
    np.testing.assert_array_equal(b.gyroscope.measure(t, omega, specific_force=force), g_first)


def test_missing_rng_is_an_error() -> None:
    """Nonzero noise or random walk without rng raises ValueError (no silent seeding)."""
    with pytest.raises(ValueError, match="rng"):
        Gyroscope(100.0, noise_density=1e-3)
    with pytest.raises(ValueError, match="rng"):
        Accelerometer(100.0, random_walk=1e-3)
    with pytest.raises(ValueError, match="rng"):
        Gyroscope(100.0, bias_instability=1e-4)
    with pytest.raises(ValueError, match="rng"):
        from_preset("mems-typical")
    with pytest.raises(TypeError):
        Gyroscope(100.0, noise_density=1e-3, rng=42)  # type: ignore[arg-type]
    Gyroscope(100.0)  # noise-free needs no rng


# --- Deterministic errors, hand-computed ------------------------------------------------


def test_default_sensor_is_identity() -> None:
    """All errors default to zero: the output equals the input exactly."""
    x = np.random.default_rng(1).normal(scale=50.0, size=(64, 3))
    t = np.arange(64) / 250.0
    np.testing.assert_array_equal(Gyroscope(250.0).measure(t, x), x)
    np.testing.assert_array_equal(Accelerometer(250.0).measure(t, x), x)
    np.testing.assert_array_equal(Accelerometer(250.0).step(x[0]), x[0])


def test_saturation_and_quantisation_exact() -> None:
    """Clip to +-range, round to the nearest step, never past full scale (exact values).

    Hand values: range 2 -> (5, -5, 1.5) reads (2, -2, 1.5). Step 0.25 -> (0.3, -0.13,
    0.376) reads (0.25, -0.25, 0.5). Range 1 with step 0.3: 5 reads 3 * 0.3 (3 steps;
    4 steps = 1.2 would pass full scale). Exact: the output is code * step in floats.
    """
    gyro = Gyroscope(100.0, measurement_range=2.0)
    np.testing.assert_array_equal(gyro.step(np.array([5.0, -5.0, 1.5])), [2.0, -2.0, 1.5])
    acc = Accelerometer(100.0, resolution=0.25)
    np.testing.assert_array_equal(acc.step(np.array([0.3, -0.13, 0.376])), [0.25, -0.25, 0.5])
    both = Accelerometer(100.0, measurement_range=1.0, resolution=0.3)
    np.testing.assert_array_equal(both.step(np.array([5.0, -5.0, 0.0])), [3 * 0.3, -3 * 0.3, 0.0])
    mems = from_preset("mems-typical", rng=np.random.default_rng(0)).gyroscope
    x = np.random.default_rng(2).normal(scale=5.0, size=(300, 3))
    y = mems.measure(np.arange(300) / mems.rate_hz, x, specific_force=np.zeros_like(x))
    res = mems.spec.resolution
    np.testing.assert_array_equal(np.round(y / res) * res, y)  # every output is a whole step


def test_scale_bias_misalignment_hand_computed() -> None:
    """Scale factor, constant bias, misalignment and g-sensitivity as specified.

    Hand values (tolerance 1e-15 relative):
    * scale (0.01, -0.02, 0), bias (0.1, 0.2, -0.3), input (1, 2, 3) ->
      (1.01 + 0.1, 1.96 + 0.2, 3 - 0.3) = (1.11, 2.16, 2.7).
    * angles (0, 0, th) (sensor frame yawed by th), input (1, 0, 0) -> (1, -th, 0).
    * matrix M, input v -> (I + M) v.
    * scale after misalignment: scale (0.1, 0, 0), angles (0, 0, th), input (0, 1, 0)
      -> (1.1 th, 1, 0).
    * g-sensitivity 1e-3 rad/s per m/s^2, force (0, 0, 9.81) -> (0, 0, 9.81e-3).
    """
    s = Gyroscope(100.0, scale_factor_error=(0.01, -0.02, 0.0), constant_bias=(0.1, 0.2, -0.3))
    np.testing.assert_allclose(s.step(np.array([1.0, 2.0, 3.0])), [1.11, 2.16, 2.7], rtol=1e-15)
    th = 0.01
    m = Accelerometer(100.0, misalignment=(0.0, 0.0, th))
    np.testing.assert_allclose(m.step(np.array([1.0, 0.0, 0.0])), [1.0, -th, 0.0], rtol=1e-15)
    cross = np.array([[0.0, 0.01, -0.02], [0.03, 0.0, 0.0], [0.0, -0.01, 0.0]])
    v = np.array([1.0, 2.0, 3.0])
    mm = Accelerometer(100.0, misalignment=cross)
    np.testing.assert_allclose(mm.step(v), (np.eye(3) + cross) @ v, rtol=1e-15)
    order = Gyroscope(100.0, scale_factor_error=(0.1, 0.0, 0.0), misalignment=(0.0, 0.0, th))
    np.testing.assert_allclose(order.step(np.array([0.0, 1.0, 0.0])), [1.1 * th, 1.0, 0.0],
                               rtol=1e-15)
    gs = Gyroscope(100.0, g_sensitivity=1e-3)
    np.testing.assert_allclose(gs.step(np.zeros(3), specific_force=np.array([0.0, 0.0, 9.81])),
                               [0.0, 0.0, 9.81e-3], rtol=1e-15)
    with pytest.raises(ValueError, match="specific_force"):
        gs.step(np.zeros(3))
    with pytest.raises(ValueError, match="diagonal"):
        Accelerometer(100.0, misalignment=np.eye(3))


def test_high_pass_removes_constant_bias() -> None:
    """A bias ahead of a high-pass band does not reach the output (AC coupling).

    Reference: chain order (bias before band). A 2 m/s^2 bias plus 9.81 m/s^2 gravity:
    output below 1e-12 m/s^2 on every sample (steady-state start).
    """
    acc = Accelerometer(1000.0, band_hz=(50.0, None), constant_bias=2.0)
    y = acc.measure(np.arange(500) / 1000.0, np.tile([0.0, 0.0, 9.81], (500, 1)))
    assert np.max(np.abs(y)) < 1e-12


def test_input_validation() -> None:
    """Wrong shapes and non-uniform times are ValueErrors."""
    gyro = Gyroscope(100.0)
    with pytest.raises(ValueError, match="shape"):
        gyro.measure(np.arange(4) / 100.0, np.zeros((4, 2)))
    with pytest.raises(ValueError, match="t_s"):
        gyro.measure(np.arange(3) / 100.0, np.zeros((4, 3)))
    with pytest.raises(ValueError, match="uniformly"):
        gyro.measure(np.array([0.0, 0.01, 0.03]), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="shape"):
        gyro.step(np.zeros(4))
    with pytest.raises(ValueError, match="rate_hz"):
        Gyroscope(0.0)
    with pytest.raises(ValueError, match="not both"):
        Gyroscope(100.0, band_hz=(None, 20.0), bandwidth=20.0)
    assert Gyroscope(100.0, bandwidth=20.0).spec.band_hz == (None, 20.0)

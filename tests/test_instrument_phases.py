"""The instruments' stage in phases (issue 17, 4 kHz with a sensor preset): the readings of
every preset, with sensor faults and through retunes, are those of the instruments measured
without phases, bit for bit; the snapshot (`InstrumentSuite.state` / `restore`) puts every
random stream back where it was; the yaw trace's cumulative sums are the sample-by-sample
loop's numbers.

References: the sample-by-sample trapezoid loop (the trace's definition, module doc of
sim.instruments) written out here; a deepcopy of the generators (their next draws); the
unphased stream (`prefetch=False`: each chunk measured whole when it is needed) and one
`measure` of the whole run, themselves checked against sample-by-sample stepping in
tests/test_instruments.py and tests/test_sensors.py.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest

from sim.instruments import InstrumentedStepper, InstrumentSuite, build_instruments, stack
from sim.integrate import Stepper
from sim.model import build_model
from sim.scenario import load_scenario
from sim.sensors import available_presets
from sim.vehicle import load_vehicle

RATE_HZ = 4000.0
# Every fault kind, a `stuck` without a value (it holds the reading before its window),
# windows across the chunks of 128 samples (32 ms at 4 kHz) of a 600-sample run.
FAULTS = ("gyro.z:stuck=0.1@0.02-0.05; accel:stuck@0.03-0.09; gyro.x:dropout@0.06-0.07; "
          "yaw_gyro:bias=0.1@0.08-; accel.y:saturate=1@0.1-0.12; gyro.y:nan@0.11-0.115")
PRESETS = available_presets()


def _setup():
    sc = load_scenario("normal").with_overrides({"rate_hz": RATE_HZ})
    veh = load_vehicle(sc.vehicle)
    return sc, veh, build_model(veh, sc)


def _yaw_loop(gyro: np.ndarray, dt: float, roll0: float, yaw0: float, last=None):
    """The trace's definition, one sample at a time (the code before the cumulative sums):
    the trapezoid on the measured roll rate, the yaw rate turned back into the non-rolling
    frame by that roll angle, the trapezoid on it; the first sample is the start."""
    roll, yaw, out = roll0, yaw0, []
    for g in gyro:
        p_now = float(g[0])
        if last is not None:
            roll += 0.5 * dt * (last[0] + p_now)
        c, s = np.cos(roll), np.sin(roll)
        yaw_rate = float(g[1] * s + g[2] * c)
        if last is not None:
            yaw += 0.5 * dt * (last[1] + yaw_rate)
        last = (p_now, yaw_rate)
        out.append(yaw)
    return np.array(out)


def test_yaw_trace_is_the_sample_by_sample_loop_in_any_chunks():
    """Rates of a spinning, coning vehicle with noise, in one call and in chunks (a first
    one long or short, then 1, 2, 7, 128 and the rest): the trace equals the loop's bit
    for bit."""
    rng = np.random.default_rng(3)
    n = 1000
    t = np.arange(n) / RATE_HZ
    gyro = np.column_stack([25.0 + 0.1 * rng.standard_normal(n), 0.3 * np.sin(7.0 * t),
                            0.3 * np.cos(7.0 * t) + 1e-3 * rng.standard_normal(n)])
    # and zero-mean rates from zero, where the sums stay near the size of their terms
    # (a term off by a rounding then shows in the sum instead of being absorbed)
    jitter = 5.0 * rng.standard_normal((n, 3))
    for rates, roll0, yaw0 in ((gyro, 0.4, -0.2), (jitter, 0.0, 0.0)):
        ref = _yaw_loop(rates, 1.0 / RATE_HZ, roll0, yaw0)
        for sizes in ((n,), (300, 1, 128, 7, 2), (1, 7, 128)):  # and the rest
            suite = InstrumentSuite.from_preset("mems-typical", RATE_HZ,
                                                np.random.default_rng(1),
                                                initial_roll_rad=roll0, initial_yaw_rad=yaw0)
            got, lo = [], 0
            for size in sizes:  # the first call has no sample before it
                got.append(suite._yaw_trace(rates[lo:lo + size]))
                lo += size
            got.append(suite._yaw_trace(rates[lo:]))
            assert np.array_equal(np.concatenate(got), ref), sizes
    # and it is the integral: no roll, a constant yaw rate w reads yaw0 + w t exactly
    # (the trapezoid is exact on a constant), to rounding over 1000 sums
    still = InstrumentSuite.from_preset("mems-typical", RATE_HZ, np.random.default_rng(1),
                                        initial_yaw_rad=-0.2)
    w = 0.05
    trace = still._yaw_trace(np.column_stack([np.zeros(n), np.zeros(n), np.full(n, w)]))
    np.testing.assert_allclose(trace, -0.2 + w * t, rtol=0, atol=1e-14)


@pytest.mark.parametrize("preset", PRESETS)
def test_state_restore_gives_the_same_draws_as_before(preset):
    """`restore(state())` puts back every random stream, the filters, the walks, the yaw
    integration and the faults: the same chunk measured again reads the same, the four
    generators' next numbers are those a deepcopy taken at the snapshot draws, and one
    state serves twice (the retune path keeps it). Without the restore it differs."""
    sc, veh, model = _setup()
    st = Stepper(model, 1.0 / RATE_HZ, lookahead=128)
    obs = [st.observe()] + [st.advance() for _ in range(400)]
    a, b = stack(obs[:200]), stack(obs[200:328])
    suite = build_instruments(veh, sc, preset, seed=11, extra_faults=FAULTS)
    suite.measure(a)  # filters, walks, held values under way
    gens = [s.noise._noise_rng for s in (suite.gyroscope, suite.accelerometer)] + [
        s.noise._walk_rng for s in (suite.gyroscope, suite.accelerometer)]
    assert all(g is not None for g in gens)
    copies = copy.deepcopy(gens)
    state = suite.state()
    first = suite.measure(b).matrix()
    again = suite.measure(b).matrix()  # no restore: the streams went on
    assert not np.array_equal(first, again, equal_nan=True)
    for _ in range(2):
        suite.restore(state)
        assert np.array_equal(suite.measure(b).matrix(), first, equal_nan=True)
    suite.restore(state)
    for g, c in zip(gens, copies, strict=True):
        assert np.array_equal(g.standard_normal(8), c.standard_normal(8))


def _stream(preset, faults, *, phased: bool, n: int, retune_at=None, retunes=()):
    """Readings (n + 1, 7) and validity of a 4 kHz run: `phased`, the high-rate policy
    (a chunk of lead, one phase after each sample); else each chunk measured whole when
    needed. `retune_at(st)` says whether to retune before the next sample; `retunes`:
    samples to retune at. Returns (matrix, valid, samples retuned at)."""
    sc, veh, model = _setup()
    st = Stepper(model, 1.0 / RATE_HZ, lookahead=128, prefetch=phased)
    if phased:
        st.pace_phases(128, 128)
    ist = InstrumentedStepper(st, build_instruments(veh, sc, preset, extra_faults=faults))
    _, rd = ist.first()
    ist.prime()
    reads, done = [rd], []
    for k in range(1, n + 1):
        if k in retunes or (retune_at is not None and retune_at(k, st)):
            ist.retune(st.model.retuned(damping_scale=0.5 + 0.1 * len(done)))
            done.append(k)
        _, rd = ist.advance()
        reads.append(rd)
        if phased:
            ist.work(lambda: 1e-9)
    st.close()
    m = np.array([r.gyro_rad_s + r.accel_m_s2 + (r.yaw_gyro_rad,) for r in reads])
    v = np.array([r.gyro_valid + r.accel_valid + (r.yaw_gyro_valid,) for r in reads])
    return m, v, tuple(done)


@pytest.mark.parametrize("faults", ["", FAULTS])
@pytest.mark.parametrize("preset", [*PRESETS, None])
def test_phased_readings_equal_one_measure_of_the_run(preset, faults):
    """Every preset (and ideal sensors), without and with faults of every kind, over five
    chunks at 4 kHz: the readings computed in the stage's phases equal one `measure` of
    the whole run by a fresh suite, bit for bit."""
    n = 600
    got, valid, _ = _stream(preset, faults, phased=True, n=n)
    sc, veh, model = _setup()
    st = Stepper(model, 1.0 / RATE_HZ, lookahead=128)
    whole = stack([st.observe()] + [st.advance() for _ in range(n)])
    ref = build_instruments(veh, sc, preset, extra_faults=faults).measure(whole)
    assert np.array_equal(got, ref.matrix(), equal_nan=True)
    assert np.array_equal(valid, ref.valid)
    if faults:
        assert not valid.all() and np.isnan(got).any()


@pytest.mark.parametrize("preset", PRESETS)
def test_retune_in_the_middle_of_the_stage_restores_the_snapshot(preset):
    """Retunes while the next chunk's instrument phases are part-way (the gyroscope's
    band run or its noise drawn, the accelerometer's not yet: the suite's state half
    advanced) and at a chunk's first samples: the readings are the unphased stream's
    with the same retunes, bit for bit, and the retunes changed the stream."""
    n = 700
    mid: list[int] = []

    def mid_stage(k, st):
        # The chunk job under way is between the measure's second and last phases: of a
        # chunk's P phases the last nine are the stage's (the snapshot, the measure's
        # six, two hand-outs of 64 samples), so phases P-6 .. P-3 are next.
        if (k > 130 and st._next is not None and st._phases
                and st._phases - 6 <= st._phase <= st._phases - 3 and len(mid) < 4):
            mid.append(k)
            return True
        return False

    got, gv, done = _stream(preset, FAULTS, phased=True, n=n, retunes=(257, 258, 385),
                            retune_at=mid_stage)
    assert len(mid) >= 3  # several chunks' stages interrupted
    ref, rv, _ = _stream(preset, FAULTS, phased=False, n=n, retunes=done)
    assert np.array_equal(got, ref, equal_nan=True)
    assert np.array_equal(gv, rv)
    plain, _, _ = _stream(preset, FAULTS, phased=False, n=n)
    assert not np.array_equal(plain, ref, equal_nan=True)


def test_a_preset_stage_has_its_measure_in_six_phases():
    """With sensors the chunk's stage runs `measure` in six phases (the truth at the
    stations, then the sensors' pieces), where ideal sensors take one: five more phases
    a chunk, none of them the whole call."""
    sc, veh, model = _setup()

    def count(preset):
        st = Stepper(model, 1.0 / RATE_HZ, lookahead=128, prefetch=True)
        InstrumentedStepper(st, build_instruments(veh, sc, preset))
        gen, phases = st._job(st._z, 0, 128), 0
        while True:
            phases += 1
            try:
                next(gen)
            except StopIteration:
                return phases

    assert count("mems-typical") == count(None) + 5
    suite = build_instruments(veh, sc, "mems-typical")
    st = Stepper(model, 1.0 / RATE_HZ, lookahead=128)
    o = stack([st.advance() for _ in range(128)])
    gen, yields = suite.measure_phases(o), 0
    while True:
        try:
            next(gen)
            yields += 1
        except StopIteration as stop:
            readings = stop.value
            break
    assert yields == 5 and len(readings) == 128

"""The real-time chunks computed in phases in the loop's slack (sim.lookahead `work`) give
the numbers of the chunks computed at once, bit for bit, wherever the phases fall and
through retunes; the policy runs a phase only in slack that fits it, and never lets the
samples ahead run out when there is no slack at all.

Reference: the same Stepper and instruments stepped without phases (`prefetch=False`:
each chunk computed whole when it is needed), itself checked against the batch path in
tests/test_dynamics.py and tests/test_instruments.py."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from sim.instruments import STAGE_PIECE, InstrumentedStepper, build_instruments
from sim.integrate import (
    CHAIN_GROUP,
    COEFF_PIECE,
    OBSERVE_PIECE,
    STEP_PIECE,
    Stepper,
    _propagate,
    chain,
    chain_phases,
)
from sim.lookahead import TAKE_PIECE, run_phases
from sim.magnus import EXPM_PIECE, _balanced_scaling, expm_batch, expm_phases
from sim.model import Observation, build_model
from sim.scenario import load_scenario
from sim.twobody_stepper import KERNEL_PIECE, TwoBodyStepper, two_body_flight
from sim.vehicle import load_vehicle

FAULTS = "gyro.x:dropout@0.21-0.26; accel:stuck@0.4-0.5"
EARLY_FAULTS = "gyro.x:dropout@0.02-0.03; accel:stuck@0.05-0.08"  # within 600 samples at 4 kHz


def _stream(prefetch: bool, n: int, *, slack_s=None, retunes=(), lookahead=128,
            spread: bool = False):
    """(observations, readings, min samples ahead before an advance) of n samples after
    the first; `slack_s(k)` is the slack `work` is given after sample k."""
    sc = load_scenario("case5")
    veh = load_vehicle(sc.vehicle)
    model = build_model(veh, sc)
    st = Stepper(model, 1.0 / sc.rate_hz, lookahead=lookahead, prefetch=prefetch)
    if spread:
        st.pace_phases(lookahead, lookahead)
    ist = InstrumentedStepper(st, build_instruments(veh, sc, "mems-typical",
                                                    extra_faults=FAULTS))
    obs, rd = ist.first()
    ist.prime()
    rows, reads, least = [obs], [rd], lookahead
    for k in range(1, n + 1):
        if k in retunes:
            ist.retune(st.model.retuned(damping_scale=0.5 + 0.1 * retunes.index(k)))
        elif k > 1:
            least = min(least, st.ahead)
        obs, rd = ist.advance()
        rows.append(obs)
        reads.append(rd)
        if slack_s is not None:
            slack = slack_s(k)
            ist.work(lambda s=slack: s)
    st.close()
    return rows, reads, least


def _same(a, b) -> None:
    for f in Observation.names():
        assert np.array_equal([getattr(o, f) for o in a[0]], [getattr(o, f) for o in b[0]],
                              equal_nan=True), f
    for field in ("gyro_rad_s", "accel_m_s2", "yaw_gyro_rad", "gyro_valid", "accel_valid"):
        assert np.array_equal([getattr(r, field) for r in a[1]],
                              [getattr(r, field) for r in b[1]], equal_nan=True), field


def test_phases_anywhere_give_the_same_numbers_through_retunes():
    """Slack drawn at random (none, a little, plenty) after each sample, and retunes at
    samples inside a chunk and while the next one is under way: every Observation field
    and every reading equals the unphased stream's."""
    rng = np.random.default_rng(17)
    slack = rng.choice([0.0, 2e-4, 1.0], size=1000, p=[0.5, 0.3, 0.2])
    retunes = (100, 230, 231, 700)
    ref = _stream(False, 900, retunes=retunes)
    got = _stream(True, 900, slack_s=lambda k: float(slack[k]), retunes=retunes)
    _same(ref, got)
    # the retunes took effect (a different stream from no retune)
    plain = _stream(False, 900)
    assert not np.array_equal([o.yaw_rad for o in plain[0]], [o.yaw_rad for o in ref[0]])


def test_no_slack_still_keeps_samples_ahead():
    """With no slack at all (`time_left` 0 after every sample, as at 4 kHz), a quarter of a
    chunk ahead the loop runs one phase per sample regardless, and the next chunk is done
    before the samples ahead run out: an advance never computes a chunk at its deadline."""
    ref = _stream(False, 600)
    got = _stream(True, 600, slack_s=lambda k: 0.0)
    _same(ref, got)
    assert got[2] > 0


def test_spread_phases_one_each_time_the_loop_is_on_time():
    """The high-rate policy (`pace_phases(chunk, chunk)`: a chunk of lead, every phase
    urgent): with slack too short for any phase, one phase runs after each sample on time
    (here every third sample is late: none then), the next chunk is done before the
    samples ahead run out, and the numbers are the unphased ones."""
    ref = _stream(False, 600)
    got = _stream(True, 600, slack_s=lambda k: -1e-4 if k % 3 == 0 else 1e-6, spread=True)
    _same(ref, got)
    assert got[2] > 128 // 2  # phases spread over the lead: never near running out


def test_a_phase_waits_for_slack_that_fits_it():
    """After a chunk's phases have been timed, a slack far shorter than a phase runs none
    while more than a quarter of a chunk is ahead; plenty of slack runs the whole chunk."""
    sc = load_scenario("normal")
    model = build_model(load_vehicle(sc.vehicle), sc)
    st = Stepper(model, 1e-3, lookahead=128, prefetch=True)
    for _ in range(70):  # the first chunk at once; past half of it
        st.advance()
    assert st.work(lambda: 1.0)  # plenty: every phase now (and timed)
    assert st.ahead == 128 - 70 + 128
    for _ in range(128):
        st.advance()
    assert st.ahead == 58 and st.ahead > 128 // 4
    assert not st.work(lambda: 1e-9)  # too little for any phase
    assert st.ahead == 58
    assert st.work(lambda: 1.0) and st.ahead == 58 + 128


# ----------------------------------------------------------------------------- the pieces
# The real-time chunk in phases of bounded size (issue 17, 4 kHz): each phase works on a
# slice of the chunk. The reference for the numbers is the one-call computation, not
# the same generator run at once: `_propagate` (the exact batch route's chunk: the steps'
# exponents exponentiated as one batch, chained in one call) of each chunk, one
# `model.observe` of the whole run, one `InstrumentSuite.measure` of the whole run, and
# `two_body_flight` (the whole run integrated and observed in one call each).

RATE_HZ = 4000.0
N_SAMPLES = 600


def _phased_run(st, instruments, n):
    """(states, Observations, readings) of samples 0..n stepped at the 4 kHz policy: a
    chunk of lead, one phase after each sample (no slack fits one)."""
    st.pace_phases(128, 128)
    ist = InstrumentedStepper(st, instruments)
    obs, rd = ist.first()
    ist.prime()
    states, rows, reads = [st.state], [obs], [rd]
    for _ in range(n):
        obs, rd = ist.advance()
        states.append(st.state)
        rows.append(obs)
        reads.append(rd)
        ist.work(lambda: 1e-9)
    st.close()
    return np.array(states), rows, reads


def _same_as_whole(rows, reads, whole: Observation, readings) -> None:
    for f in Observation.names():
        assert np.array_equal([getattr(o, f) for o in rows], getattr(whole, f),
                              equal_nan=True), f
    for field, column in (("gyro_rad_s", readings.gyro_rad_s),
                          ("accel_m_s2", readings.accel_m_s2),
                          ("yaw_gyro_rad", readings.yaw_gyro_rad)):
        assert np.array_equal([getattr(r, field) for r in reads], column, equal_nan=True), field
    assert np.array_equal([r.gyro_valid + r.accel_valid + (r.yaw_gyro_valid,) for r in reads],
                          readings.valid)


@pytest.mark.parametrize("name, rate_hz", [("normal", RATE_HZ), ("rigid-normal", RATE_HZ),
                                           ("case5", RATE_HZ), ("normal", 300.0)])
def test_stepper_phases_equal_the_one_call_route(name, rate_hz):
    """Elastic and rigid models (and 300 Hz: four integration steps a sample, folded),
    sensors with noise and faults: every state, Observation field and reading of the
    chunks computed in phases equals the one-call route's, bit for bit."""
    sc = load_scenario(name).with_overrides({"rate_hz": rate_hz})
    veh = load_vehicle(sc.vehicle)
    model = build_model(veh, sc)
    dt = 1.0 / rate_hz
    st = Stepper(model, dt, lookahead=128, prefetch=True)
    sub = st.substeps
    states, rows, reads = _phased_run(
        st, build_instruments(veh, sc, "mems-typical", extra_faults=EARLY_FAULTS), N_SAMPLES)
    z = np.append(model.initial_state(), 1.0)
    ref = [z]
    for first in range(0, N_SAMPLES, 128):  # the Stepper's chunks: 128 samples each
        zs = _propagate(model, z, first, min(128, N_SAMPLES - first), dt, sub)
        ref.extend(zs)
        z = zs[-1]
    ref_states = np.array(ref)[:, :-1]
    assert np.array_equal(states, ref_states)
    t = np.arange(N_SAMPLES + 1) * dt
    whole = model.observe(t, ref_states)
    readings = build_instruments(veh, sc, "mems-typical", extra_faults=EARLY_FAULTS).measure(whole)
    _same_as_whole(rows, reads, whole, readings)
    assert sub == (1 if rate_hz > 1000 else 4)
    assert not np.all(readings.valid)  # the faults are in the stream


def test_two_body_phases_equal_the_whole_run():
    """The two-body joint at 4 kHz: the chunks' states and the instrument body's
    Observation, computed in phases, equal `two_body_flight`'s whole run bit for bit."""
    sc = load_scenario("normal").with_overrides(
        {"rate_hz": RATE_HZ, "two_body": True, "duration_s": N_SAMPLES / RATE_HZ})
    veh = load_vehicle(sc.vehicle)
    st = TwoBodyStepper(veh, sc, 1.0 / RATE_HZ, prefetch=True)
    states, rows, reads = _phased_run(st, build_instruments(veh, sc, "mems-typical"),
                                      N_SAMPLES)
    run, whole = two_body_flight(veh, sc)
    assert np.array_equal(states, run.states)
    _same_as_whole(rows, reads, whole, build_instruments(veh, sc, "mems-typical").measure(whole))


def _random_exponents(rng, n: int, m: int) -> np.ndarray:
    """Augmented-system-like exponents: entries of mixed units (rows and columns scaled
    by up to 1e+-3, what the balancing evens out), a batch scale of 1e-6..1e2 (the
    batch's largest norm sets the squarings) and norms spread over three decades
    within the batch, a zero last row."""
    D = 10.0 ** rng.uniform(-3, 3, size=m)
    X = rng.standard_normal((n, m, m)) * (D[:, None] / D[None, :])
    X *= 10.0 ** (rng.uniform(-6, 2) + rng.uniform(-3, 0, size=(n, 1, 1)))
    X[:, -1, :] = 0.0
    return X


def test_sliced_exponentials_equal_the_batch_bit_for_bit():
    """`expm_phases` over slices of the batch (the real-time piece, and odd pieces) gives
    `expm_batch`'s numbers exactly: one scaling for the batch, then each matrix's series
    and squarings from its own entries (numpy's stacked matmul and the series' linear
    combinations compute matrices independently). Batches of 5x5 and 13x13 (the rigid
    and elastic models') of many lengths, scalings from none to several squarings."""
    rng = np.random.default_rng(1717)
    squarings = set()
    for _ in range(60):
        m = int(rng.choice([5, 13]))
        n = int(rng.integers(1, 300))
        X = _random_exponents(rng, n, m)
        squarings.add(_balanced_scaling(X)[1])
        whole = expm_batch(X)
        for piece in (EXPM_PIECE, 1, 7, 64):
            assert np.array_equal(run_phases(expm_phases(X, piece)), whole), (m, n, piece)
    assert min(squarings) == 0 and max(squarings) >= 5  # the scalings the test covers
    # and it is the exponential (scipy's, to rounding): the slices are not all wrong alike
    X = _random_exponents(rng, 40, 13)
    np.testing.assert_allclose(run_phases(expm_phases(X, 7)), scipy.linalg.expm(X),
                               rtol=1e-9, atol=1e-12 * np.abs(scipy.linalg.expm(X)).max())


def test_chain_in_block_groups_equals_one_call():
    """`chain_phases` a group of blocks at a time gives `chain`'s states exactly, for one
    run and for a model axis, whatever the group and a length that is no multiple of the
    block."""
    rng = np.random.default_rng(5)
    for lead in ((), (3,)):
        maps = np.eye(13) + 1e-2 * rng.standard_normal((*lead, 157, 13, 13))
        z0 = rng.standard_normal((*lead, 13))
        whole = chain(maps, z0)
        for group in (1, 2, 3, 5):
            assert np.array_equal(run_phases(chain_phases(maps, z0, group=group)), whole)
        # the hand-over really chains: the last state is the product of every map
        ref = z0
        for k in range(157):
            ref = np.einsum("...ij,...j->...i", maps[..., k, :, :], ref)
        np.testing.assert_allclose(whole[..., -1, :], ref, rtol=1e-10)


def _phases(gen) -> int:
    """The phases of a chunk job: the `next` calls until it returns."""
    count = 0
    while True:
        count += 1
        try:
            next(gen)
        except StopIteration:
            return count


def _ceil(a: int, b: int) -> int:
    return -(-a // b)


@pytest.mark.parametrize("rate_hz", [RATE_HZ, 300.0])
@pytest.mark.parametrize("name", ["normal", "rigid-normal"])
def test_phase_count_grows_with_the_chunk_as_designed(name, rate_hz):
    """A chunk of c samples (n = c * substeps steps) has, by design, a phase per piece of
    every stage (so no phase grows with the chunk): two per coefficient table of 2n + c
    times, three per STEP_PIECE steps (both nodes' matrices, the exponents), the scaling
    and one per EXPM_PIECE exponentials, the substeps' fold (if any), one per
    CHAIN_GROUP blocks of 32, two per OBSERVE_PIECE samples, one per TAKE_PIECE
    hand-outs; then the instruments' snapshot, their measure and one per STAGE_PIECE
    samples. Counted for chunks of 32 to 512 samples."""
    sc = load_scenario(name).with_overrides({"rate_hz": rate_hz})
    veh = load_vehicle(sc.vehicle)
    st = Stepper(build_model(veh, sc), 1.0 / rate_hz, lookahead=128, prefetch=True)
    InstrumentedStepper(st, build_instruments(veh, sc, None))
    sub = st.substeps
    counted = {}
    for c in (32, 100, 128, 512):
        n = c * sub
        designed = (2 * _ceil(2 * n + c, COEFF_PIECE) + 3 * _ceil(n, STEP_PIECE)
                    + 1 + _ceil(n, EXPM_PIECE) + (sub > 1)
                    + _ceil(_ceil(c, 32), CHAIN_GROUP) + 2 * _ceil(c, OBSERVE_PIECE)
                    + _ceil(c, TAKE_PIECE) + 2 + _ceil(c, STAGE_PIECE))
        counted[c] = _phases(st._job(st._z, 0, c))
        assert counted[c] == designed, c
    assert counted[512] > 3 * counted[128]  # four times the samples: phases, not longer ones


def test_two_body_phase_count_as_designed():
    """The two-body chunk: one phase per KERNEL_PIECE samples integrated, four of the
    observation (the body's motion, the rigid model's two coefficient phases, its
    observation), one per TAKE_PIECE hand-outs, then the instruments' stage."""
    sc = load_scenario("normal").with_overrides({"rate_hz": RATE_HZ, "two_body": True})
    veh = load_vehicle(sc.vehicle)
    st = TwoBodyStepper(veh, sc, 1.0 / RATE_HZ, prefetch=True)
    InstrumentedStepper(st, build_instruments(veh, sc, None))
    for c in (32, 64, 200):
        designed = (_ceil(c, KERNEL_PIECE) + 4 + _ceil(c, TAKE_PIECE) + 2
                    + _ceil(c, STAGE_PIECE))
        assert _phases(st._job(st._z, 0, c)) == designed, c

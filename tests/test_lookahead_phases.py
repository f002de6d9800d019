"""The real-time chunks computed in phases in the loop's slack (sim.lookahead `work`) give
the numbers of the chunks computed at once, bit for bit, wherever the phases fall and
through retunes; the policy runs a phase only in slack that fits it, and never lets the
samples ahead run out when there is no slack at all.

Reference: the same Stepper and instruments stepped without phases (`prefetch=False`:
each chunk computed whole when it is needed), itself checked against the batch path in
tests/test_dynamics.py and tests/test_instruments.py."""

from __future__ import annotations

import numpy as np

from sim.instruments import InstrumentedStepper, build_instruments
from sim.integrate import Stepper
from sim.model import Observation, build_model
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle

FAULTS = "gyro.x:dropout@0.21-0.26; accel:stuck@0.4-0.5"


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

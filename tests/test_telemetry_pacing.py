"""The pacer: absolute deadlines from k, late samples counted not dropped, speed, max.

A fake clock drives the structural tests (exact, no timing on a noisy machine); one
real-clock test checks only generous bounds.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from telemetry.pacing import Pacer, parse_speed


class FakeClock:
    """A monotonic clock that advances by sleeping, by `stall`, and 0.1 us per reading."""

    def __init__(self) -> None:
        self.now = 100.0
        self.sleeps: list[float] = []

    def clock(self) -> float:
        self.now += 1e-7  # reading the clock takes a little time (ends the busy wait)
        return self.now

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.now += max(s, 1e-6)  # a zero sleep still lets a little time pass

    def stall(self, s: float) -> None:
        self.now += s


def test_deadlines_are_computed_from_k_not_accumulated():
    fc = FakeClock()
    p = Pacer(1000.0, 1.0, clock=fc.clock, sleep=fc.sleep)
    p.start(5.0)
    assert p.deadline(0) == 5.0
    # exactly t0 + k/rate, even for large k where summing 1e-3 would drift
    assert p.deadline(123456) == 5.0 + 123456 / 1000.0
    assert p.deadline(10**7) == pytest.approx(5.0 + 1e4, abs=1e-9)


def test_speed_factor_scales_the_schedule():
    fc = FakeClock()
    half = Pacer(1000.0, 0.5, clock=fc.clock, sleep=fc.sleep)
    four = Pacer(1000.0, 4.0, clock=fc.clock, sleep=fc.sleep)
    half.start(0.0)
    four.start(0.0)
    assert half.deadline(1000) == pytest.approx(2.0)  # 1 s of simulation in 2 s
    assert four.deadline(1000) == pytest.approx(0.25)


def test_wait_releases_at_the_deadline_and_sleeps_most_of_the_gap():
    fc = FakeClock()
    p = Pacer(100.0, 1.0, clock=fc.clock, sleep=fc.sleep, spin_s=1e-3)
    p.start()
    t0 = fc.now
    for k in range(5):
        late = p.wait(k)
        assert fc.now >= p.deadline(k)
        assert late == pytest.approx(fc.now - p.deadline(k))
        assert late < 1e-4
    assert fc.now - t0 == pytest.approx(0.04, abs=1e-4)
    # one long sleep per period ending spin_s before the deadline, then short ones
    long = [s for s in fc.sleeps if s > 1e-3]
    assert len(long) == 4 and all(s == pytest.approx(0.01 - 1e-3, abs=1e-4) for s in long)
    assert p.late == 0


def test_late_samples_are_counted_not_dropped_and_schedule_catches_up():
    fc = FakeClock()
    p = Pacer(1000.0, 1.0, clock=fc.clock, sleep=fc.sleep)
    p.start()
    released = []
    for k in range(20):
        if k == 5:
            fc.stall(0.0105)  # 10.5 ms after sample 4: sample 5 is 9.5 ms late
        p.wait(k)
        released.append(k)
    assert released == list(range(20))  # every sample produced
    assert p.samples == 20
    assert p.late == 10  # 5..14 late; by 15 the absolute schedule has caught up
    assert p.max_lateness_s == pytest.approx(0.0095, abs=1e-4)
    # after the stall no sleep accumulated the delay: sample 19 is released on time
    assert fc.now - p.deadline(19) < 1e-4


def test_speed_max_never_sleeps():
    calls = []
    p = Pacer(1000.0, None, clock=time.monotonic, sleep=calls.append)
    p.start()
    for k in range(1000):
        assert p.wait(k) == 0.0
    assert calls == []
    assert p.samples == 1000 and p.late == 0


def test_real_clock_generous_bounds():
    p = Pacer(200.0, 2.0)  # 40 samples at 400 per wall second: 0.1 s
    t = time.monotonic()
    p.start()
    for k in range(41):
        p.wait(k)
    elapsed = time.monotonic() - t
    assert 0.095 <= elapsed < 1.0
    assert p.samples == 41


def test_parse_speed():
    assert parse_speed("max") is None
    assert parse_speed("MAX") is None
    assert parse_speed("0.5") == 0.5
    for bad in ("0", "-1", "nan", "fast"):
        with pytest.raises(ValueError):
            parse_speed(bad)


def test_bad_arguments():
    with pytest.raises(ValueError):
        Pacer(0.0)
    with pytest.raises(ValueError):
        Pacer(1000.0, -2.0)


class LateSleeper(FakeClock):
    """A fake clock whose sleeps wake up late: `late_s[i % len]` after the target."""

    def __init__(self, late_s: list[float]) -> None:
        super().__init__()
        self.late_s = late_s
        self.n = 0

    def sleep(self, s: float) -> None:
        self.sleeps.append(s)
        self.now += s + self.late_s[self.n % len(self.late_s)]
        self.n += 1


def test_the_margin_tracks_the_overshoot_quantile_and_spins_only_that():
    # Wake-ups late by 20 us, one in ten by 60 us: the 75th percentile of the overshoot
    # is 20 us, where the margin settles (within a 4 us step), so nine samples in ten are
    # released on time, the tenth 40 us late at most, and the spin costs a few us per
    # sample, not a fixed 0.3 ms.
    fc = LateSleeper([20e-6] * 9 + [60e-6])
    p = Pacer(1000.0, 1.0, clock=fc.clock, sleep=fc.sleep)
    p.start()
    lateness = [p.wait(k) for k in range(4000)]
    assert 15e-6 < p.margin_s < 26e-6
    tail = sorted(lateness[2000:])
    assert tail[int(0.85 * len(tail))] < 1e-6  # most samples released on time
    assert max(tail) < 46e-6  # the slow wake-ups: late by their excess over the margin
    assert p.spun_s / 4000 < 10e-6  # spinning: the margin's excess, well under 0.3 ms


def test_the_margin_tracks_the_median_overshoot_not_a_higher_quantile():
    # Six wake-ups in ten late by 10 us, two by 30 us, two by 60 us: the median of the
    # overshoot is 10 us (a 75th-percentile margin would settle at 30 us and spin 20 us
    # more at most samples). A stochastic-approximation quantile on a 4 us step: the
    # margin walks just above the quantile (up w.p. 0.4, down w.p. 0.6 above 10 us: a
    # mean 2 steps above it, 18 us), in a seeded random order of the wake-ups.
    rng = np.random.default_rng(7)
    fc = LateSleeper(list(rng.permutation([10e-6] * 600 + [30e-6] * 200 + [60e-6] * 200)))
    p = Pacer(1000.0, 1.0, clock=fc.clock, sleep=fc.sleep)
    p.start()
    margins = []
    for k in range(4000):
        p.wait(k)
        if k >= 2000:
            margins.append(p.margin_s)
    assert 10e-6 < sum(margins) / len(margins) < 24e-6  # a 75th percentile: 30-37 us


def test_the_margin_stays_bounded_when_wakeups_are_very_late():
    # A loaded host (every wake-up 5 ms late): the margin stops at its cap instead of
    # spinning whole periods away.
    fc = LateSleeper([5e-3])
    p = Pacer(1000.0, 1.0, clock=fc.clock, sleep=fc.sleep)
    p.start()
    for k in range(500):
        p.wait(k)
    assert p.margin_s == p.margin_cap_s <= 0.5e-3
    assert p.samples == 500  # late, never skipped


def test_watched_descriptors_flag_input_during_the_sleep():
    import socket

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        p = Pacer(1000.0, 1.0)
        p.start()
        for k in range(3):
            p.wait(k, [rx.fileno()])
        assert not p.input_ready  # nothing arrived: nothing to read
        tx.sendto(b"x", rx.getsockname())
        p.wait(3, [rx.fileno()])
        assert p.input_ready
        unpaced = Pacer(1000.0, None)
        unpaced.start()
        unpaced.wait(0, [rx.fileno()])  # no sleep at all: a zero-timeout check
        assert unpaced.input_ready
        p.stop()
    finally:
        rx.close()
        tx.close()


def test_paced_collector_runs_the_collector_on_its_schedule_and_puts_it_back(monkeypatch):
    # Reference: the policy as stated (automatic collection off while paced; the young
    # generations every GC_YOUNG_EVERY_S, all every GC_FULL_EVERY_S; the collector as
    # it was afterwards), on a fake clock and a recording gc.collect.
    import gc

    from telemetry import pacing

    calls: list[int] = []
    monkeypatch.setattr(pacing.gc, "collect", lambda gen=2: calls.append(gen) or 0)
    now = [100.0]
    was_on = gc.isenabled()
    c = pacing.PacedCollector(True, clock=lambda: now[0])
    try:
        c.start()
        assert not gc.isenabled()
        assert c.next_s == 100.0 + pacing.GC_YOUNG_EVERY_S
        t = 100.0
        while t < 100.0 + pacing.GC_FULL_EVERY_S + 0.5:
            t += 0.25
            if t >= c.next_s:
                c.collect(t)
    finally:
        c.stop()
    assert gc.isenabled() == was_on
    young = pacing.GC_FULL_EVERY_S / pacing.GC_YOUNG_EVERY_S
    assert calls.count(2) == 1 and calls[-1] == 2  # the full pass once, a minute in
    assert abs(calls.count(1) - (young - 1)) <= 1


def test_unpaced_collector_stays_automatic():
    import gc

    from telemetry.pacing import PacedCollector

    was_on = gc.isenabled()
    c = PacedCollector(False)
    c.start()
    try:
        assert gc.isenabled() == was_on and c.next_s == float("inf")
    finally:
        c.stop()
    assert gc.isenabled() == was_on

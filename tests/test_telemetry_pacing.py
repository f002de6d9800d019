"""The pacer: absolute deadlines from k, late samples counted not dropped, speed, max.

A fake clock drives the structural tests (exact, no timing on a noisy machine); one
real-clock test checks only generous bounds.
"""

from __future__ import annotations

import time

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

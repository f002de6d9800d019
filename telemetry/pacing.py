"""Real-time pacing: sample k is due at t0 + k / (rate * speed) on the monotonic clock.

Deadlines are absolute, computed from k (never an accumulation of sleeps), so a late
sample does not push the schedule back: the next ones are simply due sooner and the
loop catches up. `wait(k)` sleeps most of the gap with `time.sleep` (whose wake-up is
late by 0.05-1 ms on a loaded machine) and finishes the last `spin_s` (0.3 ms) in a
short busy wait, then returns how late the sample is. Late samples are counted, never skipped:
every sample is produced, some of them after their deadline.

`speed=None` is "as fast as possible" (`--speed max`): no sleeping at all, lateness 0.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

# The sample rate per wall-clock second at which the real-time loop was measured to
# saturate a core (docs/benchmarks.md, "Pacing": p99 lateness 0.47-0.9 ms at 1 kHz,
# 3.0 ms at 1.5 kHz with 91 % of a core, 14 ms at 2 kHz with the core saturated). Above
# it the loop cannot keep up at all: refused.
PACED_CEILING_HZ = 2000.0


def check_paced_rate(rate_hz: float, speed: float | None) -> None:
    """Raise ValueError (one line) when rate x speed samples per wall second is more than
    the loop was measured to hold; `speed` None (as fast as possible) is not paced."""
    if speed is None:
        return
    per_wall_s = rate_hz * speed
    if per_wall_s > PACED_CEILING_HZ:
        raise ValueError(
            f"{rate_hz:g} Hz at speed {speed:g} is {per_wall_s:g} samples per wall second; "
            f"the real-time loop holds at most {PACED_CEILING_HZ:g} (docs/benchmarks.md: p99 "
            "lateness under 1 ms at 1 kHz, 3 ms at 1.5 kHz, the core saturated at 2 kHz); "
            "lower the rate or the speed, or run unpaced (`speed=max`)")


@dataclass(frozen=True)
class PacerStats:
    """Summary of a paced run. Times in s."""

    samples: int
    late: int
    max_lateness_s: float
    elapsed_s: float


class Pacer:
    """Schedule samples at a fixed rate, scaled by a speed factor.

    rate_hz: simulated samples per simulated second. speed: simulated seconds per
    wall-clock second (0.5 = half speed, 4 = four times real time, None = no pacing).
    late_threshold_s: a sample is late when it is released more than this after its
    deadline (default: a quarter of a sample period, at least 0.2 ms).
    clock/sleep are injectable so tests can drive a fake clock.
    """

    def __init__(
        self,
        rate_hz: float,
        speed: float | None = 1.0,
        *,
        spin_s: float = 3e-4,
        late_threshold_s: float | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        if speed is not None and not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed must be positive or None (max), got {speed}")
        self.rate_hz = float(rate_hz)
        self.speed = speed
        self.spin_s = spin_s
        self.period_s = math.inf if speed is None else 1.0 / (rate_hz * speed)
        if late_threshold_s is None:
            late_threshold_s = 0.0 if speed is None else max(2e-4, 0.25 * self.period_s)
        self.late_threshold_s = late_threshold_s
        self._clock = clock
        self._sleep = sleep
        self.t0: float | None = None
        self.samples = 0
        self.late = 0
        self.max_lateness_s = 0.0
        self.sleep_calls = 0

    def start(self, t0: float | None = None) -> float:
        """Fix the schedule origin (default: now). Sample 0 is due at t0."""
        self.t0 = self._clock() if t0 is None else t0
        return self.t0

    def deadline(self, k: int) -> float:
        """Monotonic-clock time (s) at which sample k is due: t0 + k / (rate * speed)."""
        if self.t0 is None:
            raise RuntimeError("Pacer.start() first")
        if self.speed is None:
            return self.t0
        return self.t0 + k / (self.rate_hz * self.speed)

    def wait(self, k: int) -> float:
        """Block until sample k is due; return its lateness (s, >= 0) and count it."""
        if self.t0 is None:
            self.start()
        self.samples += 1
        if self.speed is None:
            return 0.0
        due = self.deadline(k)
        now = self._clock()
        gap = due - now
        if gap > self.spin_s:
            # Coarse sleep up to spin_s before the deadline: the OS may wake us late.
            self._sleep(gap - self.spin_s)
            self.sleep_calls += 1
            now = self._clock()
        while now < due:
            # Fine finish: a short busy wait. It keeps the GIL (a sleep(0) would hand it
            # to the recorder thread, which may keep it for a whole switch interval).
            now = self._clock()
        lateness = now - due
        if lateness > self.late_threshold_s:
            self.late += 1
        self.max_lateness_s = max(self.max_lateness_s, lateness)
        return lateness

    def sleep_until(self, when: float) -> None:
        """Sleep (coarsely) until monotonic time `when`; used for idle service loops."""
        gap = when - self._clock()
        if gap > 0:
            self._sleep(gap)

    def stats(self) -> PacerStats:
        """Counts so far; elapsed is wall time since start."""
        elapsed = 0.0 if self.t0 is None else self._clock() - self.t0
        return PacerStats(self.samples, self.late, self.max_lateness_s, elapsed)


def parse_speed(text: str) -> float | None:
    """'max' -> None; a positive number -> itself. Raises ValueError otherwise."""
    if text.strip().lower() == "max":
        return None
    v = float(text)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"speed must be > 0, got {text!r}")
    return v

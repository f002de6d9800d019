"""Real-time pacing: sample k is due at t0 + k / (rate * speed) on the monotonic clock.

Deadlines are absolute, computed from k (never an accumulation of sleeps), so a late
sample does not push the schedule back: the next ones are simply due sooner and the
loop catches up. Late samples are counted, never skipped: every sample is produced,
some of them after their deadline.

`wait(k)` sleeps until a short margin before the deadline and finishes the margin in a
busy wait. The margin is measured, not guessed: `time.sleep` wakes late by the kernel's
timer slack (50 us by default for a thread; the pacer sets its own thread's to 1 ns on
Linux, `prctl(PR_SET_TIMERSLACK)`) plus the scheduler's wake-up latency (a few us on a
quiet machine, up to milliseconds on a loaded one). The pacer starts from a short
calibration (a few trial sleeps) and then tracks the median of the overshoot of its own
sleeps (a stochastic-approximation quantile estimate, one comparison per sample), so the
spin costs what this machine's typical wake-up needs right now: the old fixed 0.3 ms of
spinning was a third of a core at 1 kHz (docs/benchmarks.md, "Pacing"). Why the median
and not a higher quantile: the tail of the overshoot is the load's (on the shared 2-core
host: median 26-31 us, 95th percentile 0.16-2 ms); covering it costs a spin at every
sample and still misses the stalls that make the p99, while a wake-up past a median
margin is late by only its excess over the median, tens of us, far under the quarter
period that counts as late. The 75th percentile, used before, spun twice as long for the
same p99 (1 kHz: 1.3-1.9 % of a core against 0.4-0.7 %; 4 kHz: 3.1-3.6 % against
1.6-2.3 %; bench_pacing.py in turns, docs/benchmarks.md, "seventh round").

The loop's thread also asks the scheduler for a short slice (0.3 ms, Linux 6.12+:
telemetry.scheduler): without it, a wake-up on a CPU where another task runs (the MCAP
writer compressing a chunk, anything else on the bench) waited for the rest of that
task's slice (1.4 ms on the project's 2-core VM, up to 3 ms on more cores).

`speed=None` is "as fast as possible" (`--speed max`): no sleeping at all, lateness 0.
"""

from __future__ import annotations

import gc
import math
import select
import time
from collections.abc import Callable
from dataclasses import dataclass

from telemetry.scheduler import (
    WAKEUP_SLICE_NS,
    request_slice_ns,
    restore_policy,
    set_realtime,
    set_timer_slack_ns,
)

MARGIN_QUANTILE = 0.5  # of the sleep overshoot the margin tracks: the median
MARGIN_STEP_S = 4e-6  # up by this on an overshoot past the margin, down by 1/3 of it else
MARGIN_FLOOR_S = 5e-6
MARGIN_CAP_S = 1.5e-4  # and at most half a period: a stall must not turn into spinning
CALIBRATION_SLEEPS = 16
CALIBRATION_SLEEP_S = 1e-4

# The sample rate per wall-clock second up to which the real-time loop is offered
# (docs/benchmarks.md, "The emitter loop", issue 17): at 4 kHz (HIGHRES_IMU every sample,
# MCAP on, elastic model) nothing skipped, the end on time, 67-91 % of a core in all with
# the writer (20-34 %; the same code on a quiet and on a slower day) and a p99 lateness
# of 0.4-0.9 ms. `bench_pacing.py --find-max` found the loop keeping up to 5-6 kHz (95-97
# % of a core, p99 3 ms and more): not offered, as a shared or busier machine would leave
# it no headroom. Above the ceiling: refused.
PACED_CEILING_HZ = 4000.0


def check_paced_rate(rate_hz: float, speed: float | None) -> None:
    """Raise ValueError (one line) when rate x speed samples per wall second is more than
    the loop was measured to hold; `speed` None (as fast as possible) is not paced."""
    if speed is None:
        return
    per_wall_s = rate_hz * speed
    if per_wall_s > PACED_CEILING_HZ:
        raise ValueError(
            f"{rate_hz:g} Hz at speed {speed:g} is {per_wall_s:g} samples per wall second; "
            f"the real-time loop holds at most {PACED_CEILING_HZ:g} (docs/benchmarks.md, "
            "Pacing: measured to keep up at 4 kHz with MCAP on); "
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
    spin_s: a fixed busy-wait margin (s) before each deadline; None (default): the
    margin is measured and tracked (see the module docstring).
    realtime_priority: run the waiting thread at SCHED_FIFO at this priority from
    `start()` to `stop()` (telemetry.scheduler.set_realtime: raises OSError if refused).
    clock/sleep are injectable so tests can drive a fake clock.
    """

    def __init__(
        self,
        rate_hz: float,
        speed: float | None = 1.0,
        *,
        spin_s: float | None = None,
        late_threshold_s: float | None = None,
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        realtime_priority: int | None = None,
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        if speed is not None and not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed must be positive or None (max), got {speed}")
        self.rate_hz = float(rate_hz)
        self.speed = speed
        self.adaptive = spin_s is None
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
        cap = MARGIN_CAP_S if math.isinf(self.period_s) else min(MARGIN_CAP_S,
                                                                 0.5 * self.period_s)
        self.margin_cap_s = cap
        self.margin_s = min(cap, 1e-4) if spin_s is None else spin_s
        self.spun_s = 0.0  # total busy-wait time (s): what the margin costs
        self.overshoots = 0  # sleeps that woke past the deadline itself
        self._slack_before: int | None = None
        self._slice_before: int | None = None  # the thread's slice (ns) before start()
        self.realtime_priority = realtime_priority
        self._policy_before: tuple[int, int] | None = None  # before SCHED_FIFO
        self.input_ready = False  # a watched descriptor was readable (see wait)

    def start(self, t0: float | None = None) -> float:
        """Fix the schedule origin (default: now). Sample 0 is due at t0.

        A paced pacer on the real clock first sets this thread's timer slack to 1 ns
        and asks for a short EEVDF slice, so that its wake-ups preempt whatever runs on
        their CPU (Linux: telemetry.scheduler; `stop()` puts both back), then calibrates
        its margin with a few sleeps."""
        if self.speed is not None and self._clock is time.monotonic:
            self._slack_before = set_timer_slack_ns(1)
            if self.realtime_priority is not None and self._policy_before is None:
                self._policy_before = set_realtime(self.realtime_priority)
            elif self._slice_before is None:  # (a SCHED_FIFO thread has no slice)
                self._slice_before = request_slice_ns(WAKEUP_SLICE_NS)
            if self.adaptive:
                self.margin_s = self.calibrate()
        self.t0 = self._clock() if t0 is None else t0
        return self.t0

    def calibrate(self) -> float:
        """A starting margin (s): the second-largest overshoot of a few short sleeps."""
        over = []
        for _ in range(CALIBRATION_SLEEPS):
            t = self._clock()
            self._sleep(CALIBRATION_SLEEP_S)
            over.append(self._clock() - t - CALIBRATION_SLEEP_S)
        over.sort()
        return min(self.margin_cap_s, max(MARGIN_FLOOR_S, over[-2]))

    def stop(self) -> None:
        """Put the thread's timer slack, slice and policy back (after the run)."""
        if self._slack_before is not None:
            set_timer_slack_ns(self._slack_before)
            self._slack_before = None
        if self._slice_before is not None:
            request_slice_ns(self._slice_before)
            self._slice_before = None
        if self._policy_before is not None:
            restore_policy(self._policy_before)
            self._policy_before = None

    def deadline(self, k: int) -> float:
        """Monotonic-clock time (s) at which sample k is due: t0 + k / (rate * speed)."""
        if self.t0 is None:
            raise RuntimeError("Pacer.start() first")
        if self.speed is None:
            return self.t0
        return self.t0 + k / (self.rate_hz * self.speed)

    def wait(self, k: int, fds: list[int] | None = None) -> float:
        """Block until sample k is due; return its lateness (s, >= 0) and count it.

        `fds`: file descriptors to watch meanwhile (the links' sockets): the sleep is a
        `select` on them, and `input_ready` is set when one is readable (checked with a
        zero timeout when there is no time to sleep), so that the caller reads its
        links only when something arrived, at no cost per sample otherwise."""
        if self.t0 is None:
            self.start()
        self.samples += 1
        if self.speed is None:
            if fds:
                self._poll_fds(fds, 0.0)
            return 0.0
        due = self.deadline(k)
        now = self._clock()
        margin = self.margin_s
        if due - now > margin:
            # Sleep up to the margin before the deadline: the OS wakes us late by about it.
            target = due - margin
            if fds and self._poll_fds(fds, target - now):
                now = self._clock()  # something arrived early: sleep the rest
                if target > now:
                    self._sleep(target - now)
            elif not fds:
                self._sleep(target - now)
            self.sleep_calls += 1
            now = self._clock()
            if self.adaptive:
                # Track the overshoot's MARGIN_QUANTILE: up a step when it went past the
                # margin, down by step (1 - q) / q otherwise (equilibrium at quantile q).
                if now - target > margin:
                    margin = min(self.margin_cap_s, margin + MARGIN_STEP_S)
                else:
                    margin = max(MARGIN_FLOOR_S, margin - MARGIN_STEP_S
                                 * (1.0 - MARGIN_QUANTILE) / MARGIN_QUANTILE)
                self.margin_s = margin
            if now > due:
                self.overshoots += 1
        elif fds:
            self._poll_fds(fds, 0.0)
        if now < due:
            spin_from = now
            while now < due:
                # Fine finish: a short busy wait. It keeps the GIL (a sleep(0) would hand
                # it to another thread, which may keep it for a whole switch interval).
                now = self._clock()
            self.spun_s += now - spin_from
        lateness = now - due
        if lateness > self.late_threshold_s:
            self.late += 1
        self.max_lateness_s = max(self.max_lateness_s, lateness)
        return lateness

    def _poll_fds(self, fds: list[int], timeout_s: float) -> bool:
        """Wait up to `timeout_s` for one of `fds` to be readable; True (and
        `input_ready` set) if one is. A descriptor closed meanwhile counts as input."""
        try:
            ready = select.select(fds, (), (), max(0.0, timeout_s))[0]
        except (OSError, ValueError):
            ready = fds
        if ready:
            self.input_ready = True
        return bool(ready)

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


# The collector while paced: its automatic passes fell on any sample (a young one took
# 1-5 ms, a full one 12 ms at 1 kHz: each a late sample, and the worst of the p99). The
# loop runs them itself instead, in the slack after a sample: the young generations once
# a second (cycles made meanwhile wait at most that long), everything once a minute.
GC_YOUNG_EVERY_S = 1.0
GC_FULL_EVERY_S = 60.0


class PacedCollector:
    """Python's garbage collector during a run loop (`telemetry.runner`).

    `start()` freezes what is alive (model, tables, modules: never garbage, so the full
    passes stay short) and, paced, turns the automatic collection off; the loop then
    calls `collect(now)` in its slack once `now` (monotonic s) reaches `next_s`: the
    young generations every GC_YOUNG_EVERY_S, all of them every GC_FULL_EVERY_S.
    Unpaced nothing changes but the freeze (`next_s` is infinite). `stop()` puts the
    collector back as it was."""

    def __init__(self, paced: bool, clock: Callable[[], float] = time.monotonic) -> None:
        self.paced = paced
        self._clock = clock
        self.next_s = math.inf
        self._next_full_s = math.inf
        self._was_on = True

    def start(self) -> None:
        gc.freeze()
        self._was_on = gc.isenabled()
        if self.paced:
            gc.disable()
            now = self._clock()
            self.next_s = now + GC_YOUNG_EVERY_S
            self._next_full_s = now + GC_FULL_EVERY_S

    def collect(self, now: float) -> None:
        full = now >= self._next_full_s
        gc.collect(2 if full else 1)
        self.next_s = now + GC_YOUNG_EVERY_S
        if full:
            self._next_full_s = now + GC_FULL_EVERY_S

    def stop(self) -> None:
        if self._was_on:
            gc.enable()
        gc.unfreeze()

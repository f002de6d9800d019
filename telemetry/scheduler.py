"""What the real-time loop and its helper processes ask of the OS scheduler (Linux; a
no-op elsewhere): a short timer slack and a short EEVDF slice for the loop's thread, a
background policy for the MCAP writer.

Why the slice. Since Linux 6.6 the fair scheduler is EEVDF, and with its RUN_TO_PARITY
feature a running task is not preempted by a waking one before the end of its slice
(0.7 ms times 1 + log2(CPUs): 1.4 ms on the project's 2-core VM, more on more cores).
So the loop, waking for a deadline on a CPU where anything else is running (the writer
process compressing a chunk, or a ground station, a flight-computer double, a compiler
on the same bench), waited for the rest of that task's slice. Linux 6.12 lets a thread
ask for a shorter slice (`sched_setattr` with `sched_runtime` on SCHED_OTHER, 0.1-100
ms, no privilege needed); a waking task with a shorter slice than the running one
preempts it (PREEMPT_SHORT). Measured on the 2-core VM (kernel 6.18), a bare 1 kHz
sleep-and-send loop: beside a process busy 2 ms in every 30 ms, p99 lateness 0.8-1.5 ms
with the default slice, 0.22-0.26 ms with a 0.1 ms one; beside two processes spinning
on both cores, 2.9-4.3 ms against 0.13-0.21 ms (docs/benchmarks.md, "Wake-ups behind
other tasks"). Older kernels take the call and ignore the runtime of a SCHED_OTHER
thread (and report none: `request_slice_ns` then does nothing).

Why 0.3 ms and not the shortest. A task that runs past its slice while others wait is
looked at again, and may be preempted for the rest of theirs: the real loop works 0.1-0.3
ms after a wake-up (a sample, then a chunk's phase), so a 0.1 ms slice cut into it on a
busy host. The emulator's loop beside the other sessions on this host (their load 0-135 %
of a core), in turns, p99 lateness at 1 kHz: 0.55-1.15 ms with 0.1 ms, 0.47-0.66 ms with
0.3 ms, 0.59-0.95 ms with the default; at 4 kHz 0.72-2.9, 0.39-1.5 and 0.62-4.2 ms.

The loop's share of the CPU is unchanged (the slice is how long a task runs before the
scheduler looks again, not its weight).
"""

from __future__ import annotations

import contextlib
import os
import platform
import struct
import sys
import time
from collections.abc import Callable

__all__ = [
    "WAKEUP_SLICE_NS",
    "Yielder",
    "realtime_refusal",
    "request_slice_ns",
    "restore_policy",
    "run_in_background",
    "sched_slice_ns",
    "set_realtime",
    "set_timer_slack_ns",
]

PR_SET_TIMERSLACK, PR_GET_TIMERSLACK = 29, 30  # linux/prctl.h
# The loop thread's EEVDF slice (ns): longer than its work after a wake-up, shorter than
# the default (see above; kernel/sched/syscalls.c clamps sched_runtime to 0.1-100 ms).
WAKEUP_SLICE_NS = 300_000
# sched_setattr / sched_getattr syscall numbers (asm/unistd.h), by machine.
_SCHED_ATTR_SYSCALLS = {"x86_64": (314, 315), "aarch64": (274, 275)}
# struct sched_attr, SCHED_ATTR_SIZE_VER0 (linux/sched/types.h): size, policy, flags,
# nice, priority, runtime, deadline, period.
_SCHED_ATTR = struct.Struct("<IIQiIQQQ")
_SCHED_OTHER = 0


def set_timer_slack_ns(ns: int) -> int | None:
    """Set the calling thread's timer slack (Linux prctl); return the previous value, or
    None where it cannot be set (another OS, no libc)."""
    if not sys.platform.startswith("linux"):
        return None
    import ctypes  # here: `burnout --help` need not load it

    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        before = libc.prctl(PR_GET_TIMERSLACK, 0, 0, 0, 0)
        if before < 0 or libc.prctl(PR_SET_TIMERSLACK, ctypes.c_ulong(max(1, ns)), 0, 0, 0):
            return None
        return int(before)
    except (OSError, AttributeError):
        return None


def _sched_attr_calls():
    """(libc.syscall, sched_setattr number, sched_getattr number), or None off Linux or
    on a machine whose numbers are not listed."""
    numbers = _SCHED_ATTR_SYSCALLS.get(platform.machine())
    if not sys.platform.startswith("linux") or numbers is None:
        return None
    import ctypes

    try:
        return ctypes.CDLL(None, use_errno=True).syscall, *numbers
    except (OSError, AttributeError):
        return None


def _get_attr(calls) -> tuple | None:
    import ctypes

    syscall, _set, get = calls
    buf = ctypes.create_string_buffer(_SCHED_ATTR.size)
    if syscall(get, 0, buf, _SCHED_ATTR.size, 0) != 0:
        return None
    return _SCHED_ATTR.unpack(buf.raw)


def sched_slice_ns() -> int | None:
    """The calling thread's EEVDF slice (ns) as the kernel reports it (Linux 6.12+, a
    SCHED_OTHER thread), or None where it does not."""
    calls = _sched_attr_calls()
    attr = None if calls is None else _get_attr(calls)
    if attr is None or attr[1] != _SCHED_OTHER or not attr[5]:
        return None
    return int(attr[5])


def request_slice_ns(ns: int) -> int | None:
    """Ask for an EEVDF slice of `ns` for the calling thread (a SCHED_OTHER one: another
    policy, set by the user with chrt say, is left alone). Return the slice it had, to
    put back with another call, or None if the kernel did not take it (not Linux, a
    kernel before 6.12, a real-time policy)."""
    calls = _sched_attr_calls()
    if calls is None:
        return None
    import ctypes

    before = _get_attr(calls)
    if before is None or before[1] != _SCHED_OTHER or not before[5]:
        return None  # not a fair thread, or a kernel that reports no slice (before 6.12)
    syscall, set_, _get = calls
    attr = _SCHED_ATTR.pack(_SCHED_ATTR.size, _SCHED_OTHER, 0, before[3], 0, int(ns), 0, 0)
    buf = ctypes.create_string_buffer(attr, _SCHED_ATTR.size)
    if syscall(set_, 0, buf, 0) != 0:
        return None
    return int(before[5])


def run_in_background(nice: int = 0) -> None:
    """Make the calling process a background one for the scheduler: SCHED_BATCH (Linux:
    the same share of the CPU, but its wake-ups never preempt a running task) and `nice`
    added to its niceness. Where either cannot be set, nothing changes. For the run's
    helpers that may lag (the MCAP writer, behind its bounded queue), never for the loop.
    The loop's own wake-ups preempt it by their short slice (`request_slice_ns`), not by
    this: a SCHED_BATCH task keeps the CPU for its slice against a waking default one."""
    if hasattr(os, "sched_setscheduler") and hasattr(os, "SCHED_BATCH"):
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, os.SCHED_BATCH, os.sched_param(0))
    if nice:
        with contextlib.suppress(OSError):
            os.nice(nice)


def set_realtime(priority: int) -> tuple[int, int]:
    """SCHED_FIFO at `priority` (1-99) for the calling thread, with SCHED_RESET_ON_FORK
    (the threads and processes it starts get the default policy, not this one). Return
    the (policy, priority) it had, for `restore_policy`. Raises OSError where the OS
    refuses (no CAP_SYS_NICE and an rtprio limit below `priority`; not Linux)."""
    if not hasattr(os, "SCHED_FIFO"):
        raise OSError("SCHED_FIFO is not available on this OS")
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    os.sched_setscheduler(0, os.SCHED_FIFO | getattr(os, "SCHED_RESET_ON_FORK", 0),
                          os.sched_param(priority))
    return before


def restore_policy(before: tuple[int, int]) -> None:
    """Put back a thread's policy and priority (`set_realtime`'s answer): going down from
    SCHED_FIFO needs no privilege."""
    with contextlib.suppress(OSError):
        os.sched_setscheduler(0, before[0], os.sched_param(before[1]))


def realtime_refusal(priority: int) -> str | None:
    """Why SCHED_FIFO at `priority` would be refused here (one line), or None if it
    would be taken: tried in a short-lived thread of its own, so that no thread of the
    caller changes."""
    import threading

    answer: list[str | None] = []

    def probe() -> None:
        try:
            set_realtime(priority)
            answer.append(None)
        except OSError as exc:
            answer.append(exc.strerror or str(exc))

    t = threading.Thread(target=probe, name="sched-probe")
    t.start()
    t.join()
    if answer and answer[0] is not None:
        return (f"the OS refused SCHED_FIFO priority {priority} ({answer[0]}): it needs "
                f"CAP_SYS_NICE (root) or a real-time priority limit of at least {priority} "
                "(`ulimit -r`, limits.conf rtprio)")
    return None


def _no_yield() -> None:
    """Where the OS has no sched_yield: a pause that only returns."""


class Yielder:
    """A pause for a background loop: yield the CPU (`os.sched_yield`) once `burst_s`
    have passed since the last yield, else return at once (a clock read). Called after
    each small piece of work, it keeps every stretch of work short, so that a waking
    task on the same CPU waits at most one piece and a burst."""

    def __init__(self, burst_s: float, clock: Callable[[], float] = time.perf_counter,
                 yield_cpu: Callable[[], None] | None = None) -> None:
        self.burst_s = burst_s
        self.yields = 0
        self._clock = clock
        self._yield: Callable[[], None] = (yield_cpu or getattr(os, "sched_yield", None)
                                           or _no_yield)
        self._until = self._clock() + burst_s

    def __call__(self) -> None:
        if self._clock() >= self._until:
            self._yield()
            self.yields += 1
            self._until = self._clock() + self.burst_s

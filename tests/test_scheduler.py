"""The loop thread's requests to the OS scheduler (telemetry.scheduler).

The independent reference is the kernel's own account of a thread, /proc/thread-self/sched
("se.slice", "policy"), read here, not through the sched_getattr call the module uses. Each
test runs in a thread of its own: the slice and policy are per thread, and the test
runner's main thread keeps its own.
"""

from __future__ import annotations

import os
import threading
from pathlib import Path

import pytest

from telemetry.pacing import Pacer
from telemetry.scheduler import (
    WAKEUP_SLICE_NS,
    Yielder,
    request_slice_ns,
    run_in_background,
    sched_slice_ns,
)

PROC_SCHED = Path("/proc/thread-self/sched")


def _proc_field(name: str) -> int | None:
    """A numeric field of this thread's /proc sched file, or None if absent."""
    for line in PROC_SCHED.read_text().splitlines():
        key, _, value = line.partition(":")
        if key.strip() == name:
            return int(float(value))
    return None


def _kernel_has_slices() -> bool:
    return PROC_SCHED.exists() and _proc_field("se.slice") is not None


needs_slices = pytest.mark.skipif(
    not _kernel_has_slices(),
    reason="this kernel reports no EEVDF slice (/proc/thread-self/sched has no se.slice: "
           "not Linux, or before 6.6)")


def _in_thread(fn):
    """Run fn() in a new thread; return what it returned, re-raise what it raised."""
    out: dict = {}

    def target() -> None:
        try:
            out["value"] = fn()
        except BaseException as exc:
            out["error"] = exc

    t = threading.Thread(target=target)
    t.start()
    t.join(30)
    if "error" in out:
        raise out["error"]
    return out["value"]


@needs_slices
def test_slice_request_takes_effect_and_is_put_back():
    def body():
        default = _proc_field("se.slice")
        if sched_slice_ns() is None:
            pytest.skip("the kernel takes no slice request (sched_getattr reports no "
                        "runtime for SCHED_OTHER: Linux before 6.12)")
        assert sched_slice_ns() == default  # the call reads what the kernel says
        before = request_slice_ns(250_000)
        after = _proc_field("se.slice")
        request_slice_ns(before)
        return default, before, after, _proc_field("se.slice")

    default, before, after, restored = _in_thread(body)
    assert before == default
    assert after == 250_000
    assert restored == default


@needs_slices
def test_kernel_clamps_to_its_shortest_slice():
    # kernel/sched/syscalls.c: sched_runtime is clamped to [0.1 ms, 100 ms].
    def body():
        if sched_slice_ns() is None:
            pytest.skip("no slice requests on this kernel (before 6.12)")
        before = request_slice_ns(1_000)
        got = _proc_field("se.slice")
        request_slice_ns(before)
        return got

    assert _in_thread(body) == 100_000


@needs_slices
def test_another_policy_is_left_alone():
    # A thread the user (or the MCAP writer) made SCHED_BATCH: no request is made.
    def body():
        run_in_background()
        if os.sched_getscheduler(0) != os.SCHED_BATCH:
            pytest.skip("SCHED_BATCH could not be set here")
        slice_before = _proc_field("se.slice")
        answer = request_slice_ns(WAKEUP_SLICE_NS)
        return answer, os.sched_getscheduler(0), slice_before, _proc_field("se.slice")

    answer, policy, slice_before, slice_after = _in_thread(body)
    assert answer is None
    assert policy == os.SCHED_BATCH
    assert slice_after == slice_before


@needs_slices
def test_paced_pacer_holds_the_short_slice_between_start_and_stop():
    def body():
        if sched_slice_ns() is None:
            pytest.skip("no slice requests on this kernel (before 6.12)")
        default = _proc_field("se.slice")
        pacer = Pacer(1000.0, 1.0)
        pacer.start()
        during = _proc_field("se.slice")
        pacer.stop()
        unpaced = Pacer(1000.0, None)  # as fast as possible: no sleeping, no request
        unpaced.start()
        unpaced_slice = _proc_field("se.slice")
        unpaced.stop()
        return default, during, _proc_field("se.slice"), unpaced_slice

    default, during, after, unpaced_slice = _in_thread(body)
    assert during == WAKEUP_SLICE_NS
    assert after == default
    assert unpaced_slice == default


def test_yielder_yields_once_a_burst_has_passed():
    # A fake clock (s) read once per call and once after each yield.
    now = [0.0]
    yields: list[float] = []
    pause = Yielder(1e-4, clock=lambda: now[0], yield_cpu=lambda: yields.append(now[0]))
    for t in (0.00004, 0.00009, 0.00010, 0.00012, 0.00019, 0.00020, 0.00050, 0.00051):
        now[0] = t
        pause()
    # Due at 0.1 ms, then 0.1 ms after each yield: 0.2 ms, then 0.3 ms (passed at 0.5 ms).
    assert yields == [0.00010, 0.00020, 0.00050]
    assert pause.yields == 3

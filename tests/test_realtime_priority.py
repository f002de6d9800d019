"""`burnout run --realtime-priority N`: the loop's thread at SCHED_FIFO during the run.

The reference is the kernel's own account of the thread (/proc/self/task/TID/sched,
"policy": 1 is SCHED_FIFO, linux/sched.h), read from another thread while the run goes.
Where the OS refuses real-time priorities (no CAP_SYS_NICE, rtprio limit 0), the run must
refuse to start with one line naming the flag instead.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from sim.scenario import load_scenario
from telemetry.run_config import RunConfig, RunConfigError
from telemetry.runner import Runner
from telemetry.scheduler import realtime_refusal

SCHED_FIFO = 1  # linux/sched.h, as /proc reports it

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="SCHED_FIFO and /proc/self/task are Linux's")


def _policy(tid: int) -> int:
    for line in Path(f"/proc/self/task/{tid}/sched").read_text().splitlines():
        if line.startswith("policy"):
            return int(line.split(":")[1])
    raise AssertionError("no policy line")


def _config(**fields) -> RunConfig:
    sc = load_scenario("normal").with_overrides({"duration_s": 1.5, "rate_hz": 200.0})
    return RunConfig(sc, mavlink=(), status="off", **fields)


def test_the_loop_thread_runs_fifo_during_the_run_and_not_after():
    why = realtime_refusal(10)
    if why is not None:  # the refusal is then what must happen
        with pytest.raises(RunConfigError) as err:
            Runner(_config(realtime_priority=10))
        assert err.value.origin == "realtime_priority"
        return
    tid = threading.get_native_id()
    before = _policy(tid)
    seen: list[int] = []
    done = threading.Event()

    def watch() -> None:
        while not done.is_set():
            seen.append(_policy(tid))
            time.sleep(0.05)

    runner = Runner(_config(realtime_priority=10))
    watcher = threading.Thread(target=watch)
    watcher.start()
    try:
        summary = runner.run()
    finally:
        done.set()
        watcher.join()
    assert summary.samples == 301
    assert SCHED_FIFO in seen  # during the run
    assert before != SCHED_FIFO
    assert _policy(tid) == before  # put back
    assert seen.count(SCHED_FIFO) > len(seen) // 2


def test_threads_started_during_the_run_do_not_inherit_it():
    # SCHED_RESET_ON_FORK: a thread the loop thread starts gets the default policy.
    if realtime_refusal(10) is not None:
        pytest.skip("real-time priorities are refused here (the refusal is tested above)")
    from telemetry.scheduler import restore_policy, set_realtime

    out: list[int] = []

    def child() -> None:
        out.append(_policy(threading.get_native_id()))

    before = set_realtime(10)
    try:
        t = threading.Thread(target=child)
        t.start()
        t.join()
        mine = _policy(threading.get_native_id())
    finally:
        restore_policy(before)
    assert mine == SCHED_FIFO
    assert out == [0]


@pytest.mark.parametrize(("flags", "expected"), [
    (["--realtime-priority", "0"], "--realtime-priority: expected 1..99, got 0"),
    (["--realtime-priority", "100"], "--realtime-priority: expected 1..99, got 100"),
    (["--speed", "max", "--realtime-priority", "5"], "--realtime-priority: a real-time "
     "priority is for a paced run"),
])
def test_bad_values_are_one_line_naming_the_flag(flags, expected):
    proc = subprocess.run(
        [sys.executable, "-m", "burnout", "run", "--duration", "0.1", "--no-mcap",
         "--no-mavlink", *flags], capture_output=True, text=True, timeout=120,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, proc.stderr
    assert expected in lines[0]

"""The recording handed over by the real-time loop itself (`McapRecorder(pumped=True)`,
`pump`): the same messages as the sender thread's hand-over, whatever slack the loop
gives; never blocking when the writer stops reading; and nothing lost when it resumes.

Reference: the same samples through the unpumped recorder (the sender thread), itself
checked against the run's outputs in tests/test_telemetry_mcap.py and the goldens."""

from __future__ import annotations

import os
import signal
import time

import numpy as np

from sim.instruments import InstrumentSuite, stack
from sim.integrate import Stepper
from sim.model import build_model
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle
from telemetry.attitude import attitude_of
from telemetry.channels import WallClock
from telemetry.mcap_reader import read_messages
from telemetry.mcap_recorder import McapRecorder

META = {"scenario": {"name": "normal"}}
CLOCK = WallClock(1_700_000_000_000_000_000, 1.0)


def _samples(n: int) -> list:
    sc = load_scenario("normal")
    st = Stepper(build_model(load_vehicle(sc.vehicle), sc), 1e-3)
    out = []
    for k in range(n):
        o = st.observe() if k == 0 else st.advance()
        out.append((k, o, InstrumentSuite().measure(stack([o])).samples()[0], attitude_of(o)))
    return out


def _record(path, samples, *, pumped: bool, slack=None, between=None) -> None:
    rec = McapRecorder(path, META, pumped=pumped, clock=CLOCK)
    rec.set_time_origin(CLOCK.origin_unix_ns, 1.0)
    for i, (k, o, rd, att) in enumerate(samples):
        if k % 40 == 0:
            rec.frame(float(o.t_s), b"\xfd\x00\x00\x00\x00\x01\x01\x00\x00\x00xx", "HEARTBEAT")
        rec.sample(k, o, rd, att)
        if pumped:
            left = slack(i) if slack is not None else 1.0
            rec.pump(lambda s=left: s)
        if between is not None:
            between(i, rec)
    stats = rec.close()
    assert stats.dropped == 0 and stats.error is None


def _messages(path) -> list:
    return [(topic, d) for topic, _, d in read_messages(path)]


def test_pumped_hand_over_records_what_the_thread_does(tmp_path):
    """Slack drawn at random (late, none, plenty): the pumped file has the thread's
    messages, in the same order."""
    samples = _samples(700)
    _record(tmp_path / "thread.mcap", samples, pumped=False)
    rng = np.random.default_rng(3)
    slack = rng.choice([-1e-3, 1e-6, 1.0], size=len(samples))
    _record(tmp_path / "pumped.mcap", samples, pumped=True, slack=lambda i: float(slack[i]))
    ref, got = _messages(tmp_path / "thread.mcap"), _messages(tmp_path / "pumped.mcap")
    assert len(ref) == len(got) and got == ref
    assert sum(1 for t, _ in got if t == "/truth") == 700


def test_pump_never_blocks_on_a_stopped_writer(tmp_path):
    """The writer process stopped (SIGSTOP) while the loop pumps on: every `pump` returns
    at once (the socket fills, the rest waits in the queue); once it resumes, `close`
    sends everything and the file has every sample."""
    samples = _samples(3000)
    slowest = []

    def between(i, rec):
        if i == 10:
            os.kill(rec._proc.pid, signal.SIGSTOP)
        if 10 <= i < 2990:
            t = time.perf_counter()
            rec.pump(lambda: 1.0)
            slowest.append(time.perf_counter() - t)
        if i == 2990:
            os.kill(rec._proc.pid, signal.SIGCONT)

    path = tmp_path / "stopped.mcap"
    _record(path, samples, pumped=True, between=between)
    assert max(slowest) < 1.0  # never waited for the stopped writer (it would hang)
    truth = [d for t, d in _messages(path) if t == "/truth"]
    assert [round(d["t_s"] * 1000) for d in truth] == list(range(3000))

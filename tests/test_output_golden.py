"""The run's outputs for a fixed seed are what they were before issue 17's loop changes.

fixtures/golden/run_output.json was written by fixtures/golden/make_output_golden.py
from the code before the real-time loop was reworked (commit d94082e): per channel,
the count and SHA-256 of every MAVLink message received on a clean and on a faulty
link (decoded, sequence numbers and timestamps left out), of every plain-UDP datagram,
and of every MCAP message (wall-clock stamps left out). The reference is that earlier
code's output, not this code's; a difference names the channel that changed.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.helpers.output_golden import run_digest

GOLDEN = Path(__file__).resolve().parents[1] / "fixtures" / "golden" / "run_output.json"
CHANNELS = ("link_clean", "link_faulty", "plain_udp", "mcap")


def _compare(got: dict) -> None:
    want = json.loads(GOLDEN.read_text())
    assert got["received"] == got["sent"], "the capture lost datagrams: not comparable"
    assert got["samples"] == want["samples"]
    assert got["mcap_dropped"] == 0
    for ch in CHANNELS:
        diff = {k: (want[ch].get(k), got[ch].get(k)) for k in set(want[ch]) | set(got[ch])
                if want[ch].get(k) != got[ch].get(k)}
        assert not diff, f"{ch}: (golden, now) differ for {diff}"


@pytest.mark.slow
def test_unpaced_run_matches_the_golden():
    _compare(run_digest())


@pytest.mark.slow
def test_paced_run_matches_the_golden():
    # The real-time path (pacer, prefetch, chunked sends) gives the same outputs as the
    # unpaced one: every timing-dependent step is outside what a seed fixes.
    _compare(run_digest(speed=1.0))

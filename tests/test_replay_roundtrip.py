"""End to end: what `burnout run` records, replayed against the same scenario, matches."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_recorded_run_replays_onto_its_scenario(tmp_path):
    """A 1 s `normal` run recorded to MCAP (ideal instruments, as fast as possible), read by
    the replay's MCAP reader and aligned automatically against a fresh simulation of the
    same scenario: the offset is zero within one sample (1 ms) and the gyro residual is
    below 1e-3 rad/s on every axis (the recorded and simulated ideal gyros are the same
    physics; what remains is resampling). Two independent paths (the real-time emitter
    with its recorder, and the batch simulation) must agree."""
    mcap = tmp_path / "run.mcap"
    run = subprocess.run([sys.executable, "-m", "burnout", "run", "--duration", "1",
                          "--speed", "max", "--no-mavlink", "--mcap", str(mcap)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    out = tmp_path / "replay.json"
    rep = subprocess.run([sys.executable, "-m", "burnout", "replay", str(mcap), "--format",
                          "mcap", "--scenario", "normal", "--json", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert rep.returncode == 0, rep.stderr
    report = json.loads(out.read_text())
    assert report["alignment"]["method"] == "auto"
    assert abs(report["alignment"]["offset_s"]) < 1e-3
    for axis in ("x", "y", "z"):
        rms = report["axes"][axis]["rms_residual_rad_s"]
        assert rms < 1e-3, (axis, rms)
    # And the recording is not trivially flat: the transverse rates swing by ~1 rad/s.
    assert report["axes"]["y"]["peak_recorded_rad_s"] > 0.5

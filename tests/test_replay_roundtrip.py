"""End to end: what `burnout run` records, replayed against the same scenario, matches."""

from __future__ import annotations

import json

import pytest
from helpers.cli import burnout


@pytest.mark.slow
def test_recorded_run_replays_onto_its_scenario(tmp_path, capsys):
    """A 1 s `normal` run recorded to MCAP (ideal instruments, as fast as possible), read by
    the replay's MCAP reader and aligned automatically against a fresh simulation of the
    same scenario: the offset is zero within one sample (1 ms) and the gyro residual is
    below 1e-3 rad/s on every axis (the recorded and simulated ideal gyros are the same
    physics; what remains is resampling). Two independent paths (the real-time emitter
    with its recorder, and the batch simulation) must agree."""
    # Both commands in this process (tests/helpers/cli.py): what is checked is the two
    # paths' agreement, not the command-line processes (tests/test_cli.py has those).
    mcap = tmp_path / "run.mcap"
    run = burnout(capsys, "run", "--duration", "1", "--speed", "max", "--no-mavlink",
                  "--mcap", str(mcap))
    assert run.returncode == 0, run.stderr
    out = tmp_path / "replay.json"
    rep = burnout(capsys, "replay", str(mcap), "--format", "mcap", "--scenario", "normal",
                  "--json", str(out))
    assert rep.returncode == 0, rep.stderr
    report = json.loads(out.read_text())
    assert report["alignment"]["method"] == "auto"
    assert abs(report["alignment"]["offset_s"]) < 1e-3
    for axis in ("x", "y", "z"):
        rms = report["axes"][axis]["rms_residual_rad_s"]
        assert rms < 1e-3, (axis, rms)
    # And the recording is not trivially flat: the transverse rates swing by ~1 rad/s.
    assert report["axes"]["y"]["peak_recorded_rad_s"] > 0.5

"""Replay draws the flight's altitude, speed and acceleration beside the gyro traces
when the recorded log has them (issue 14 item 5), without --channels, on the same
alignment as the gyros; a log without them draws no extra channel. The log: the Altus
fixture with Altus Metrum's `height` and `speed` columns added (its `acceleration` is
the axial accelerometer, read as axial_accel_m_s2)."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest
from helpers.replay_files import ROOT
from test_replay_overlay import _rrd_counts

from burnout.cli import main

ALTUS = ROOT / "fixtures" / "synthetic_case5_altus.csv"


def _altus_with_height_speed(path: Path) -> int:
    rows = [r for r in csv.reader(ALTUS.open()) if r]
    head, body = rows[0], [r for r in rows[1:] if not r[0].startswith("#")]
    ti = head.index("time")
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow([*head, "height", "speed"])
        for r in body:
            t = float(r[ti])
            w.writerow([*r, f"{1000 + 50 * t:.3f}", f"{300 - 9.8 * t:.3f}"])
    return len(body)


@pytest.mark.slow
def test_flight_channels_are_drawn_by_default_when_the_log_has_them(tmp_path, env):
    log = tmp_path / "altus.csv"
    n = _altus_with_height_speed(log)
    rrd = tmp_path / "o.rrd"
    assert main(["replay", str(log), "--scenario", "case5", "--align", "event",
                 "--rrd", str(rrd)]) == 0
    counts = _rrd_counts(rrd)
    for name in ("height", "speed", "axial_accel_m_s2"):
        assert 0.9 * n <= counts[f"/channels/{name}"] <= n, (name, counts[f"/channels/{name}"])
    # The fixture as it is (no height or speed): only the accelerometer it has.
    rrd2 = tmp_path / "p.rrd"
    assert main(["replay", str(ALTUS), "--scenario", "case5", "--align", "event",
                 "--rrd", str(rrd2)]) == 0
    counts2 = _rrd_counts(rrd2)
    assert not counts2["/channels/height"] and not counts2["/channels/speed"]

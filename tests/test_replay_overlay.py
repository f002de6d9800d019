"""The Rerun overlay and the `burnout replay` command, end to end.

The .rrd is checked by the `rerun` command shipped with rerun-sdk (`rerun rrd verify`)
and read back through Rerun's own chunk reader (`rerun.chunk.RrdReader`): the entity
paths and sample counts written must be there. Analytics are off (see rerun_env)."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from helpers.replay_files import ROOT

from burnout.cli import main
from telemetry.npz_log import write_npz
from telemetry.trace import Trace

FIXTURES = ROOT / "fixtures"
TRUTH = json.loads((FIXTURES / "synthetic_case5_truth.json").read_text())
RERUN = Path(sys.executable).parent / "rerun"


def _rrd_counts(path: Path) -> Counter:
    """Rows per entity path on the timeline; static rows (series styles, the metrics
    document) are counted under "static:<path>"."""
    from rerun.chunk import RrdReader

    counts: Counter = Counter()
    for chunk in RrdReader(path).stream():
        key = f"static:{chunk.entity_path}" if chunk.is_static else chunk.entity_path
        counts[key] += chunk.num_rows
    return counts


@pytest.fixture(scope="module")
def sim_npz(tmp_path_factory):
    """A small simulated trace: the fixture's own truth run is not needed, a sine will do
    for the overlay plumbing."""
    t = np.arange(0.0, 6.0, 0.002)
    tr = Trace(t, {f"body_rate_{a}_rad_s": np.sin(2 * np.pi * (3 + i) * t)
                   for i, a in enumerate("xyz")} | {"specific_force_x_m_s2": 40 - 60 * t})
    p = tmp_path_factory.mktemp("sim") / "sim.npz"
    write_npz(tr, p)
    return p


@pytest.mark.slow
def test_cli_overlay_rrd_verified_and_read_back(tmp_path, env, sim_npz, capsys):
    rrd, js, png = tmp_path / "o.rrd", tmp_path / "o.json", tmp_path / "o.png"
    rc = main(["replay", str(FIXTURES / "synthetic_case5_altus.csv"), "--sim", str(sim_npz),
               "--align", "-14.25", "--rrd", str(rrd), "--json", str(js), "--png", str(png)])
    out = capsys.readouterr().out
    assert rc == 0 and "alignment: manual, offset -14.2500 s" in out
    assert "rows out of time order" in out  # the reader's warnings are printed
    res = subprocess.run([str(RERUN), "rrd", "verify", str(rrd)], env=env, capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "verified without error" in (res.stdout + res.stderr)
    counts = _rrd_counts(rrd)
    m = json.loads(js.read_text())
    n = m["samples"]  # common time base: 100 Hz over the overlap 0 .. 5.998 s (the sim's end)
    assert n == 600
    # the reader's repairs and the choice travel with the metrics
    assert "1 rows out of time order sorted" in m["warnings"]
    assert m["source"]["format"] == "altus" and "gyro_roll" in m["source"]["choice"]
    assert m["window_s"] == [pytest.approx(0.0, abs=0.01), pytest.approx(5.99, abs=0.01)]
    for ax in "xyz":
        # dropouts (0.12 + 0.09 + 0.25 s of the 6 s at 100 Hz) are gaps, not points
        assert 540 <= counts[f"/recorded/gyro/{ax}"] < n
        assert counts[f"/simulated/gyro/{ax}"] == n
        assert counts[f"/residual/gyro/{ax}"] == counts[f"/recorded/gyro/{ax}"]
        assert counts[f"/spectrum/recorded/{ax}"] > 10
    assert counts["/envelope/recorded"] == n and counts["/phases"] == 2
    assert counts["static:/metrics"] == 1 and counts["static:/recorded/gyro/x"] == 1
    assert png.stat().st_size > 20_000


def test_cli_recorded_alone_tlog(tmp_path, env, capsys):
    rrd = tmp_path / "alone.rrd"
    assert main(["replay", str(FIXTURES / "synthetic_case5.tlog"), "--rrd", str(rrd)]) == 0
    out = capsys.readouterr().out
    assert "alignment: none" in out and "rms resid" in out
    counts = _rrd_counts(rrd)
    assert counts["/recorded/gyro/x"] == TRUTH["samples"]
    assert not any(k.startswith("/simulated") for k in counts)


@pytest.mark.slow
def test_cli_scenario_auto_alignment_recovers_fixture_offset(tmp_path, capsys):
    js = tmp_path / "m.json"
    rc = main(["replay", str(FIXTURES / "synthetic_case5.tlog"), "--scenario", "case5",
               "--sensors", "mems-typical", "--align", "auto", "--json", str(js)])
    assert rc == 0
    m = json.loads(js.read_text())
    # the fixture's clock offset, within one sample at its 100 Hz rate
    assert abs(m["alignment"]["offset_s"] - TRUTH["offset_s"]) < 0.01
    assert m["alignment"]["confidence"] > 0.8
    assert m["axes"]["x"]["rms_residual_rad_s"] < 0.05


@pytest.mark.slow
def test_cli_event_alignment_altus(capsys):
    assert main(["replay", str(FIXTURES / "synthetic_case5_altus.csv"), "--scenario", "case5",
                 "--align", "event"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if x.startswith("alignment:"))
    off = float(line.split("offset ")[1].split(" s")[0])
    assert abs(off - TRUTH["offset_s"]) < 0.011  # the phase column has 10 ms steps


@pytest.mark.parametrize("argv, match", [
    (["replay", "missing.csv"], "missing.csv: no such file"),
    (["replay", str(FIXTURES / "synthetic_case5.tlog"), "--align", "soon"], "--align"),
    (["replay", str(FIXTURES / "synthetic_case5.tlog"), "--rrd", "x.png"], "--rrd"),
    (["replay", str(FIXTURES / "synthetic_case5.tlog"), "--format", "ulog"], "ULog"),
    (["replay", str(FIXTURES / "synthetic_case5.tlog"), "--sim", "nope.npz"], "--sim"),
])
def test_cli_bad_input_one_line_exit_2(argv, match, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("burnout: error: ") and match in err and err.count("\n") == 1


def test_cli_low_confidence_warns(tmp_path, capsys):
    # two unrelated noise traces: auto alignment finds no shape in common and says so
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 5.0, 0.01)
    write_npz(Trace(t, {f"gyro_{a}_rad_s": rng.standard_normal(t.size) for a in "xyz"}),
              tmp_path / "a.npz")
    rec = tmp_path / "r.csv"
    rec.write_text("t_s,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s\n" + "\n".join(
        f"{x:.2f},{u:.4f},{v:.4f},{w:.4f}" for x, u, v, w in zip(
            t, *rng.standard_normal((3, t.size)), strict=True)) + "\n")
    assert main(["replay", str(rec), "--sim", str(tmp_path / "a.npz")]) == 0
    assert "warning: low alignment confidence" in capsys.readouterr().out


@pytest.mark.slow
def test_cli_several_recordings_band_spectrogram_channels(tmp_path, env, capsys):
    """Two recordings of the same flight (tlog, Altus) against case5 with a --vary band of
    3 runs: each flight's series under its own name, the band's 5 and 95 % lines with one
    row per simulated sample, a spectrogram image per axis, the extra channel, a JSON
    list, and the metrics document holding each flight's confidence and warnings."""
    rrd, js = tmp_path / "m.rrd", tmp_path / "m.json"
    tlog, altus = FIXTURES / "synthetic_case5.tlog", FIXTURES / "synthetic_case5_altus.csv"
    rc = main(["replay", str(tlog), str(altus), "--scenario", "case5", "--align", "event",
               "--vary", "roll_rate_scale=normal(1,0.05)", "--runs", "3", "--channels",
               "state", "--rrd", str(rrd), "--json", str(js)])
    out = capsys.readouterr().out
    assert rc == 0
    res = subprocess.run([str(RERUN), "rrd", "verify", str(rrd)], env=env, capture_output=True,
                         text=True, timeout=60)
    assert res.returncode == 0 and "verified without error" in (res.stdout + res.stderr)
    m = json.loads(js.read_text())
    assert isinstance(m, list) and len(m) == 2
    assert [x["source"]["file"] for x in m] == [str(tlog), str(altus)]
    # one table row per flight and axis
    assert sum(line.startswith(("synthetic_case5.tlog ", "synthetic_case5_altus.csv "))
               for line in out.splitlines()) == 6
    counts = _rrd_counts(rrd)
    for name, flight in (("synthetic_case5.tlog", m[0]), ("synthetic_case5_altus.csv", m[1])):
        for ax in "xyz":
            assert 0.9 * flight["samples"] <= counts[f"/recorded/{name}/gyro/{ax}"] \
                <= flight["samples"]
            assert counts[f"/residual/{name}/gyro/{ax}"] == counts[f"/recorded/{name}/gyro/{ax}"]
        assert set(flight["outside_band"]) == set("xyz")
        assert all(0.0 <= v <= 1.0 for v in flight["outside_band"].values())
    sim_samples = 6001  # case5: 6 s at 1000 Hz, the band on the simulation's own time base
    for ax in "xyz":
        assert counts[f"/band/gyro/{ax}/lo"] == counts[f"/band/gyro/{ax}/hi"] == sim_samples
        assert counts[f"static:/spectrogram/recorded/{ax}"] == 1
    altus_rows = sum(1 for line in altus.read_text().splitlines()[1:] if line.strip())
    assert 0.9 * altus_rows <= counts["/channels/synthetic_case5_altus.csv_state"] <= altus_rows
    from rerun.chunk import RrdReader

    text = ""
    for chunk in RrdReader(rrd).stream():
        if chunk.entity_path == "/metrics":
            text = str(chunk.to_record_batch().to_pylist())
    assert text.count("confidence 1.000") == 2 and "rows out of time order sorted" in text


@pytest.mark.slow
def test_align_event_failure_lists_the_sources(tmp_path, capsys):
    """--align event on a source without an accelerometer names the other sources."""
    from helpers.replay_files import write_tlog

    t = np.arange(0.0, 3.0, 0.01)
    g = np.column_stack([np.sin(t), np.cos(t), t])
    p = tmp_path / "att.tlog"
    write_tlog(p, t, g, kind="ATTITUDE")
    assert main(["replay", str(p), "--scenario", "case5", "--align", "event"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--align event" in err and "ATTITUDE x300" in err
    assert "--imu" in err


def test_library_errors_carry_the_argument_not_the_flag(tmp_path):
    """The replay library names its own argument as the error's origin, never a flag."""
    from replay.band import simulate_band
    from replay.csv_reader import parse_column_map
    from replay.load import load_simulation, remap_axes
    from replay.session import parse_offset
    from sim.errors import InputError

    trace = Trace(np.array([0.0]), {"gyro_x_rad_s": np.array([0.0])}, {}, {})
    for call, origin in ((lambda: parse_column_map("t=time:h"), "columns"),
                         (lambda: parse_offset("soon"), "how"),
                         (lambda: simulate_band("case5", [], 1, 0), "runs"),
                         (lambda: remap_axes(trace, "x=q"), "axes"),
                         (lambda: load_simulation(tmp_path / "none.npz"), "simulation")):
        with pytest.raises(InputError) as info:
            call()
        assert info.value.origin == origin and "--" not in str(info.value), str(info.value)


@pytest.mark.parametrize("extra, expected", [
    (["--columns", "t=time:h"], "--columns: time unit must be s, ms or us, got 'h'"),
    (["--axes", "x=q"], "--axes: expected AXIS=[-]AXIS with axes x, y, z, got 'x=q'"),
    (["--align", "soon"], "--align: expected auto, event or an offset in seconds, got 'soon'"),
    (["--sim", "missing.npz"], "--sim: missing.npz: no such file"),
    (["--scenario", "case5", "--vary", "thrust_misalignment_deg=0.1", "--runs", "1"],
     "--runs: a band needs at least 2 runs, got 1"),
])
@pytest.mark.slow
def test_replay_command_names_the_flag(tmp_path, monkeypatch, capsys, extra, expected):
    """`burnout replay` maps the library's argument names to its flags: one line, exit 2."""
    monkeypatch.chdir(tmp_path)
    rec = tmp_path / "g.csv"
    rec.write_text("time,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s\n0,0,0,0\n0.01,0,0,0\n")
    assert main(["replay", str(rec), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"burnout: error: {expected}"), err


def test_play_command_names_the_flag(tmp_path, capsys):
    """`burnout play` reads a gyro log through the replay library: its errors name flags."""
    rec = tmp_path / "g.csv"
    rec.write_text("time,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s\n0,0,0,0\n")
    assert main(["play", str(rec), "--columns", "gx=a"]) == 2
    err = capsys.readouterr().err
    assert err == "burnout: error: --columns: no time column given (t=COLUMN)\n", err

"""Acceptance of `burnout replay` on damaged real-world logs (issue 15).

Mutated variants are built here from the fixtures and from the real CATS flight log in
../shared/flightlogs (present beside the clone in CI; skipped with the reason where
absent): a timestamp with one bit flipped (bits 20-62), a non-numeric time cell, a cut
last row, Unix-epoch and microsecond time bases, a dead axis, a pad bias, an
accelerometer blind to the boost, a CSV without a gyro column. Each must give the
correct result with the expected warning, or one line and exit 2.

The whole command runs in a child process under an address-space limit (RLIMIT_AS, so a
regression that allocates from a corrupt time span fails there instead of taking the
machine down); its peak resident memory is read with resource.getrusage(RUSAGE_CHILDREN)
by a small probe process that starts nothing else, and its CPU time (user + system, less
sensitive to a loaded machine than the wall clock) must stay under 10 s.

References are independent of the code under test: the unmutated file's own values (the
csv module or numpy on the text), and the offset the unmutated run finds.
"""

from __future__ import annotations

import functools
import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers.replay_files import CATS_ABSENT, CATS_LOG, ROOT, write_tlog, write_ulog

from replay.common import warnings_of
from replay.load import load_recording

FIXTURES = ROOT / "fixtures"
MAX_RSS_BYTES = 500 * 2**20
MAX_CPU_S = 10.0
AS_LIMIT_BYTES = 4 * 2**30  # the guard: far above the 500 MB asserted, far below the machine
needs_cats = pytest.mark.skipif(not CATS_LOG.is_file(), reason=CATS_ABSENT)

# The probe: runs `burnout ARGS` as its only child, under RLIMIT_AS, and reports that
# child's peak RSS and CPU time (RUSAGE_CHILDREN of a process with one child).
PROBE = r"""
import json, resource, subprocess, sys
limit, argv = int(sys.argv[1]), json.loads(sys.argv[2])
def guard():
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
code = "import sys; from burnout.cli import main; sys.exit(main(sys.argv[1:]))"
p = subprocess.run([sys.executable, "-c", code, *argv], preexec_fn=guard,
                   capture_output=True, text=True)
ru = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"rc": p.returncode, "out": p.stdout, "err": p.stderr,
                  "maxrss_bytes": ru.ru_maxrss * 1024, "cpu_s": ru.ru_utime + ru.ru_stime}))
"""


def run_bounded(argv: list[str]) -> dict:
    env_extra = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "CI": "1"}
    import os

    res = subprocess.run([sys.executable, "-c", PROBE, str(AS_LIMIT_BYTES), json.dumps(argv)],
                         capture_output=True, text=True, timeout=300, cwd=ROOT,
                         env={**os.environ, **env_extra})
    assert res.returncode == 0, res.stderr
    out = json.loads(res.stdout)
    assert out["maxrss_bytes"] < MAX_RSS_BYTES, (argv, out["maxrss_bytes"] / 2**20, out["err"])
    assert out["cpu_s"] < MAX_CPU_S, (argv, out["cpu_s"])
    return out


def one_line_exit_2(out: dict, *needles: str) -> None:
    assert out["rc"] == 2, out
    err = out["err"]
    assert err.startswith("burnout: error: ") and err.count("\n") == 1, err
    for n in needles:
        assert n in err, (n, err)


@pytest.fixture(scope="module")
def sim_npz(tmp_path_factory) -> Path:
    """The case5 scenario simulated once (100 Hz), the comparison for every run below."""
    from burnout.cli import main

    p = tmp_path_factory.mktemp("sim") / "case5.npz"
    assert main(["simulate", "case5", "--rate", "100", "--out", str(p)]) == 0
    return p


@functools.cache
def _cats_lines() -> tuple[str, ...]:
    return tuple(CATS_LOG.read_text().splitlines())  # read once for the module's tests


def _cats_text() -> tuple[str, list[str]]:
    """The real log's header and rows (a fresh list each call: tests damage rows)."""
    lines = _cats_lines()
    return lines[0], list(lines[1:])


def _write(path: Path, header: str, rows: list[str], newline_at_end: bool = True) -> Path:
    path.write_text(header + "\n" + "\n".join(rows) + ("\n" if newline_at_end else ""))
    return path


def _flip(value: float, bit: int) -> float:
    (u,) = struct.unpack("<Q", struct.pack("<d", value))
    return struct.unpack("<d", struct.pack("<Q", u ^ (1 << bit)))[0]


def _offset(out: dict) -> float:
    line = next(x for x in out["out"].splitlines() if x.startswith("alignment:"))
    return float(line.split("offset ")[1].split(" s")[0])


# ----- corrupt timestamps -----------------------------------------------------------------


@functools.cache
def _cats_arrays() -> tuple[np.ndarray, np.ndarray]:
    """The real log's time and six IMU columns, parsed once by numpy for the module's
    tests (read-only: a test that changed them in place would change the others')."""
    data = np.loadtxt(CATS_LOG, delimiter=",", skiprows=1, usecols=(0, 2, 3, 4, 5, 6, 7))
    data.setflags(write=False)
    return data[:, 0], data[:, 1:]


@needs_cats
@pytest.mark.parametrize("bit", range(20, 63))
@pytest.mark.slow
def test_ulog_timestamp_bit_flip_dropped_or_harmless(tmp_path, bit):
    """A ULog of the real flight's gyro (timestamps in us, as PX4 writes them), one
    timestamp with one bit flipped: the sample is dropped as corrupt (counted, warned)
    or, where the flip moves it less than the outlier limit, kept; the time range and
    the other samples are the original ones."""
    t, cols = _cats_arrays()
    t_us = np.round((t - t[0] + 1.0) * 1e6)  # us since boot: positive
    k = 5000
    bad = t_us.copy()
    bad[k] = float(int(bad[k]) ^ (1 << bit))
    p = tmp_path / "f.ulg"
    gyro = np.radians(cols[:, 3:6])
    write_ulog(p, bad * 1e-6, gyro)
    tr = load_recording(p)
    moved_s = abs(bad[k] - t_us[k]) * 1e-6
    if moved_s > 20 * 0.01:  # beyond the outlier limit: 20 median periods of 10 ms
        assert len(tr) == len(t) - 1
        assert any("dropped as corrupt" in w for w in warnings_of(tr))
    else:
        assert len(tr) == len(t)
    assert tr.t_s[0] == pytest.approx(1.0, abs=1e-6)
    assert tr.t_s[-1] == pytest.approx(t_us[-1] * 1e-6, abs=1e-6)
    np.testing.assert_allclose(tr.channels["gyro_y_rad_s"][:k], gyro[:k, 1], rtol=1e-6,
                               atol=1e-6)


def _cats_ulog_arrays() -> tuple[np.ndarray, np.ndarray]:
    """The CATS log's gyro as a ULog would hold it: microseconds from 1 s, rad/s."""
    t, cols = _cats_arrays()
    return np.round((t - t[0] + 1.0) * 1e6), np.radians(cols[:, 3:6])


@pytest.fixture(scope="module")
def clean_ulog_replay(tmp_path_factory, sim_npz) -> dict:
    """The whole command on the clean ULog, once for every flipped bit below (the same
    file and the same bounds each time)."""
    t_us, gyro = _cats_ulog_arrays()
    clean = tmp_path_factory.mktemp("clean") / "clean.ulg"
    write_ulog(clean, t_us * 1e-6, gyro)
    return run_bounded(["replay", str(clean), "--sim", str(sim_npz)])


@needs_cats
@pytest.mark.slow
@pytest.mark.parametrize("bit", [20, 30, 40, 50, 62])
def test_bit_flip_whole_command_bounded(tmp_path, sim_npz, clean_ulog_replay, bit):
    """The issue's failure: bit 40 of one ULog timestamp used 24 GB, bits 50 and 62 gave
    a MemoryError traceback. The whole command with auto alignment now finds the same
    offset as on the clean file, within bounded memory."""
    t_us, gyro = _cats_ulog_arrays()
    bad_p = tmp_path / "bad.ulg"
    bad = t_us.copy()
    bad[12000] = float(int(bad[12000]) ^ (1 << bit))
    write_ulog(bad_p, bad * 1e-6, gyro)
    ref = clean_ulog_replay
    out = run_bounded(["replay", str(bad_p), "--sim", str(sim_npz)])
    assert out["rc"] == 0 and ref["rc"] == 0, out["err"]
    assert abs(_offset(out) - _offset(ref)) < 0.011  # within about one 10 ms sample
    if bit >= 25:
        assert "dropped as corrupt" in out["out"]


@pytest.mark.parametrize("bit", [21, 33, 45, 52, 55, 58, 61, 62])
def test_tlog_vehicle_time_bit_flip(tmp_path, bit):
    """The fixture's gyro, HIGHRES_IMU time_usec with one bit flipped in one message."""
    ref = load_recording(FIXTURES / "synthetic_case5.tlog")
    t_us = np.round(ref.t_s * 1e6)
    bad = t_us.copy()
    bad[200] = float(int(bad[200]) ^ (1 << bit))
    gyro = np.column_stack([ref.channels[f"gyro_{a}_rad_s"] for a in "xyz"])
    p = tmp_path / "f.tlog"
    write_tlog(p, bad * 1e-6, gyro)
    tr = load_recording(p)
    if abs(bad[200] - t_us[200]) * 1e-6 > 20 * 0.01:
        assert len(tr) == len(ref) - 1
        assert not np.any(np.isclose(tr.t_s, t_us[200] * 1e-6, rtol=0, atol=1e-7))
    assert tr.t_s[0] == pytest.approx(ref.t_s[0]) and tr.t_s[-1] == pytest.approx(ref.t_s[-1])


@needs_cats
@pytest.mark.parametrize("bit", [20, 40, 51, 52, 56, 60, 62])
@pytest.mark.slow
def test_cats_time_float_bit_flip(tmp_path, bit):
    """The real CATS log with one `ts` cell's float64 bit flipped (written as text):
    mantissa flips move it by nanoseconds (kept), exponent flips make it huge, tiny or
    inf/nan (dropped); the result's range is the original's."""
    header, rows = _cats_text()
    k = 9000
    cells = rows[k].split(",")
    cells[0] = repr(_flip(float(cells[0]), bit))
    rows[k] = ",".join(cells)
    p = _write(tmp_path / "c.csv", header, rows)
    tr = load_recording(p)
    t, _ = _cats_arrays()
    assert len(tr) in (len(t), len(t) - 1)
    assert tr.t_s[0] == pytest.approx(t[0]) and tr.t_s[-1] == pytest.approx(t[-1])


# ----- CSV damage -----------------------------------------------------------------------


@needs_cats
@pytest.mark.slow
def test_non_numeric_time_cell_keeps_offset_and_memory(tmp_path, sim_npz):
    """One non-numeric time cell with --align auto: 1.42 GB and a shifted offset before.
    The row is dropped and counted; the offset is the clean file's."""
    header, rows = _cats_text()
    clean = _write(tmp_path / "clean.csv", header, rows)
    cells = rows[7000].split(",")
    cells[0] = "12.3x4"
    rows[7000] = ",".join(cells)
    bad = _write(tmp_path / "bad.csv", header, rows)
    ref = run_bounded(["replay", str(clean), "--sim", str(sim_npz), "--align", "auto"])
    out = run_bounded(["replay", str(bad), "--sim", str(sim_npz), "--align", "auto"])
    assert out["rc"] == 0, out["err"]
    assert "1 unreadable rows dropped (first: line 7002, column 'ts'" in out["out"]
    assert abs(_offset(out) - _offset(ref)) < 0.011


def test_non_numeric_time_cell_altus_fixture(tmp_path):
    src = (FIXTURES / "synthetic_case5_altus.csv").read_text().splitlines()
    ref = load_recording(FIXTURES / "synthetic_case5_altus.csv")
    cells = src[100].split(",")
    i_time = src[0].lstrip("#").split(",").index("time")
    cells[i_time] = "n/a"
    src[100] = ",".join(cells)
    p = tmp_path / "a.csv"
    p.write_text("\n".join(src) + "\n")
    tr = load_recording(p)
    assert len(tr) == len(ref) - 1
    assert any("not a number: 'n/a'" in w for w in warnings_of(tr))


@needs_cats
def test_cut_last_row_dropped_with_warning(tmp_path):
    """The logger stopped mid-row: '...,-3.2913165266106446' cut to '...,-3.29'."""
    header, rows = _cats_text()
    rows[-1] = rows[-1][: rows[-1].rfind(",") + 6]
    p = _write(tmp_path / "cut.csv", header, rows, newline_at_end=False)
    tr = load_recording(p)
    t, _ = _cats_arrays()
    assert len(tr) == len(t) - 1 and tr.t_s[-1] == pytest.approx(t[-2])
    assert any("cut short" in w for w in warnings_of(tr))
    # the real file itself ends without a newline, its last row complete: kept, no warning
    whole = load_recording(CATS_LOG)
    assert len(whole) == len(t) and not any("cut short" in w for w in warnings_of(whole))


def test_cut_last_row_fixed_decimals(tmp_path):
    """'25.82' cut to '2' (the issue's example) in a column always written with 2 decimals."""
    p = tmp_path / "g.csv"
    p.write_text("t_s,gyro_x_rad_s\n" + "".join(f"{i / 100:.2f},25.82\n" for i in range(50))
                 + "0.50,2")
    tr = load_recording(p)
    assert len(tr) == 50 and np.all(tr.channels["gyro_x_rad_s"] == 25.82)


@needs_cats
@pytest.mark.slow
def test_csv_without_gyro_column_exit_2(tmp_path):
    header, rows = _cats_text()
    names = header.split(",")
    keep = [i for i, n in enumerate(names) if not n.startswith("G")]
    p = tmp_path / "nogyro.csv"
    p.write_text("\n".join(",".join(r.split(",")[i] for i in keep)
                           for r in [header.replace("ts", "t_s"), *rows[:500]]) + "\n")
    out = run_bounded(["replay", str(p)])
    one_line_exit_2(out, str(p), "no gyro column", "found: id, Ax, Ay, Az")


# ----- time bases -----------------------------------------------------------------------


EPOCH_S = 1710773345.99  # the log: 2024-03-18


@needs_cats
@pytest.mark.slow
def test_unix_epoch_time_base_made_relative(tmp_path, sim_npz):
    header, rows = _cats_text()
    t, _ = _cats_arrays()
    shifted = [f"{float(r.split(',', 1)[0]) + EPOCH_S:.3f},{r.split(',', 1)[1]}" for r in rows]
    p = _write(tmp_path / "epoch.csv", header, shifted)
    tr = load_recording(p)
    assert float(tr.metadata["time_origin_unix_s"]) == pytest.approx(EPOCH_S + t[0], abs=1e-3)
    np.testing.assert_allclose(tr.t_s, t - t[0], atol=2e-3)
    assert any("Unix epoch in s" in w for w in warnings_of(tr))
    js = tmp_path / "m.json"
    out = run_bounded(["replay", str(p), "--sim", str(sim_npz), "--align", "event",
                       "--json", str(js)])
    assert out["rc"] == 0, out["err"]
    m = json.loads(js.read_text())
    assert abs(m["alignment"]["offset_s"]) < 1000  # relative, not -1.7e9
    assert m["source"]["time_origin_utc"].startswith("2024-03-18T14:49")
    assert "from 2024-03-18T14:49" in out["out"]


@needs_cats
@pytest.mark.parametrize("scale, unit", [(1e6, "us"), (1e3, "ms")])
def test_micro_and_milliseconds_time_base_converted(tmp_path, scale, unit):
    header, rows = _cats_text()
    t, _ = _cats_arrays()
    conv = [f"{round(float(r.split(',', 1)[0]) * scale)},{r.split(',', 1)[1]}" for r in rows]
    tr = load_recording(_write(tmp_path / "u.csv", header, conv))
    np.testing.assert_allclose(tr.t_s, t, atol=1e-6)
    assert any(f"looks like {unit}" in w for w in warnings_of(tr))


@pytest.mark.parametrize("unit, scale", [("ns", 1e9), ("us", 1e6)])
def test_epoch_in_finer_units(tmp_path, unit, scale):
    t = np.arange(500) * 0.004
    p = tmp_path / "e.csv"
    p.write_text("t_s,gyro_x_rad_s\n" + "".join(
        f"{round((EPOCH_S + x) * scale)},{np.sin(2 * np.pi * 5 * x):.6f}\n" for x in t))
    tr = load_recording(p)
    np.testing.assert_allclose(tr.t_s, t, atol=1e-5)
    assert tr.metadata["time_unit"] == unit


# ----- implausible data ------------------------------------------------------------------


def _cats_variant(tmp_path: Path, fn) -> Path:
    header, rows = _cats_text()
    names = header.split(",")
    out = []
    for r in rows:
        cells = dict(zip(names, r.split(","), strict=True))
        fn(cells)
        out.append(",".join(cells[n] for n in names))
    return _write(tmp_path / "v.csv", header, out)


@needs_cats
def test_dead_axis_warned(tmp_path):
    def dead(c):
        c["Gy"] = "0"
    tr = load_recording(_cats_variant(tmp_path, dead))
    assert any(w.startswith("dead or stuck axis: gyro_y_rad_s") for w in warnings_of(tr))
    clean = load_recording(CATS_LOG)
    assert not any("dead" in w for w in warnings_of(clean))


@needs_cats
@pytest.mark.slow
def test_pad_bias_warned(tmp_path):
    """A steady 64 deg/s 'roll' on the pad (the issue's broken export)."""
    def bias(c):
        c["Gx"] = repr(float(c["Gx"]) + 64.0)
    tr = load_recording(_cats_variant(tmp_path, bias))
    w = [x for x in warnings_of(tr) if x.startswith("pad bias")]
    assert len(w) == 1 and "gyro_x_rad_s reads +6" in w[0], warnings_of(tr)
    assert not any("pad bias" in x for x in warnings_of(load_recording(CATS_LOG)))


@needs_cats
@pytest.mark.slow
def test_accelerometer_blind_to_boost_warned(tmp_path):
    """Accelerometer axes under 0.3 m/s^2 through a 9 g boost."""
    def blind(c):
        for k in ("Ax", "Ay", "Az"):
            c[k] = repr(float(c[k]) * 0.003)
    tr = load_recording(_cats_variant(tmp_path, blind))
    assert any(w.startswith("accelerometer does not see the boost") for w in warnings_of(tr))
    assert not any("boost" in w for w in warnings_of(load_recording(CATS_LOG)))


def test_sample_rate_change_warned(tmp_path):
    t = np.concatenate([np.arange(0, 10, 0.1), 10 + np.arange(0, 10, 0.01)])
    p = tmp_path / "r.csv"
    p.write_text("t_s,gyro_x_rad_s\n" + "".join(f"{x:.3f},{np.sin(x):.5f}\n" for x in t))
    tr = load_recording(p)
    assert any(w.startswith("sample rate changes") and "10 .. 100 Hz" in w
               for w in warnings_of(tr)), warnings_of(tr)


def test_slow_pad_phase_and_reset_are_not_outliers():
    """What the outlier check must keep: a slow pad phase (1 Hz, as some flight computers
    log before launch) before the 100 Hz flight, and a clock reset (two power-ups in one
    file: the longer run is kept, the other counted)."""
    from replay.timebase import clean_times

    pad = np.concatenate([np.arange(0.0, 10.0, 1.0), 10 + np.arange(0, 20, 0.01)])
    tb = clean_times(pad)
    assert tb.t_s.size == pad.size and tb.counts["rows_time_outlier"] == 0
    reset = np.concatenate([np.arange(0, 5, 0.01), np.arange(0, 12, 0.01)])
    tb = clean_times(reset)
    assert tb.counts["rows_time_outlier"] == 0 and tb.counts["time_segments"] == 2
    assert tb.t_s.size == 1200 and tb.counts["rows_other_segments"] == 500


def _altus_variant(tmp_path: Path, column: str, fn) -> Path:
    lines = (FIXTURES / "synthetic_case5_altus.csv").read_text().splitlines()
    names = lines[0].lstrip("#").split(",")
    i = names.index(column)
    out = [lines[0]]
    for line in lines[1:]:
        cells = line.split(",")
        if len(cells) > i and cells[i]:
            cells[i] = fn(cells[i])
        out.append(",".join(cells))
    p = tmp_path / "altus.csv"
    p.write_text("\n".join(out) + "\n")
    return p


@pytest.mark.parametrize("case", ["epoch", "us", "dead"])
def test_altus_fixture_variants(tmp_path, case):
    """The synthetic Altus fixture (no real log needed) in an epoch time base, in us, and
    with a dead pitch gyro: the times come back as the fixture's own (relative for the
    epoch one, the phases moved with them) and the warning is given."""
    ref = load_recording(FIXTURES / "synthetic_case5_altus.csv")
    if case == "epoch":
        p = _altus_variant(tmp_path, "time", lambda c: f"{float(c) + EPOCH_S:.4f}")
    elif case == "us":
        p = _altus_variant(tmp_path, "time", lambda c: str(round(float(c) * 1e6)))
    else:
        p = _altus_variant(tmp_path, "gyro_pitch", lambda c: "0.000")
    tr = load_recording(p)
    w = warnings_of(tr)
    if case == "epoch":
        np.testing.assert_allclose(tr.t_s, ref.t_s - ref.t_s[0], atol=1e-3)
        ref_ph = json.loads(ref.metadata["phases"])
        assert json.loads(tr.metadata["phases"])[1][0] == pytest.approx(
            ref_ph[1][0] - ref.t_s[0], abs=1e-3)
        assert any("Unix epoch in s" in x for x in w)
    elif case == "us":
        np.testing.assert_allclose(tr.t_s, ref.t_s, atol=1e-6)
        assert any("looks like us" in x for x in w)
    else:
        assert any(x.startswith("dead or stuck axis: gyro_y_rad_s is 0") for x in w)

"""Replay readers on files whose contents are known independently of the readers.

References: the real CATS flight log (counted with the csv module here), hand-written
CSV text, pymavlink's own encoder (.tlog), the mcap library's Writer, a ULog built byte
by byte from the ULog spec (tests/replay_helpers.py)."""

from __future__ import annotations

import csv
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from helpers.replay_files import (
    CATS_ABSENT,
    CATS_LOG,
    ROOT,
    write_dataflash,
    write_mcap,
    write_tlog,
    write_ulog,
)

from replay.common import warnings_of
from replay.csv_reader import read_altus, read_cats, read_generic, sniff
from replay.load import load_recording
from replay.mavlink_reader import read_dataflash, read_tlog
from replay.mcap_reader import read_mcap
from replay.ulog_reader import read_ulog
from sim.errors import InputError

CATS = CATS_LOG
FIXTURES = ROOT / "fixtures"
DEG = math.pi / 180


def _signal(n: int = 200, dt: float = 0.004) -> tuple[np.ndarray, np.ndarray]:
    t = 3.0 + np.arange(n) * dt
    g = np.column_stack([np.sin(2 * np.pi * 3 * t), 0.5 * np.cos(2 * np.pi * 5 * t), 0.01 * t])
    return t, g


# ----- CSV ----------------------------------------------------------------------------


@pytest.mark.skipif(not CATS.is_file(), reason=CATS_ABSENT)
def test_cats_real_log_counts_and_units():
    with open(CATS, newline="") as fh:
        rows = list(csv.DictReader(fh))
    expected = Counter(r["id"] for r in rows)
    traces = read_cats(CATS)
    assert {k: len(v) for k, v in traces.items()} == dict(expected)
    tr = traces["IMU0"]
    first = next(r for r in rows if r["id"] == "IMU0")
    assert tr.t_s[0] == pytest.approx(float(first["ts"]))
    assert tr.channels["gyro_x_rad_s"][0] == pytest.approx(float(first["Gx"]) * DEG, rel=1e-12)
    assert tr.channels["accel_y_m_s2"][0] == pytest.approx(float(first["Ay"]), rel=1e-12)
    assert json.loads(tr.metadata["imu_sample_counts"]) == dict(expected)
    assert warnings_of(tr) == []


def test_cats_interleaved_imus_and_warts(tmp_path):
    p = tmp_path / "cats.csv"
    p.write_text("ts,id,Ax,Ay,Az,Gx,Gy,Gz\n"
                 "0.00,IMU0,1,2,3,180,0,0\n"
                 "0.00,IMU1,1,2,3,90,0,0\n"
                 "0.02,IMU0,1,2,3,,0,0\n"       # empty cell: missing value
                 "0.01,IMU0,1,2,3,360,0,0\n"    # out of order
                 "0.01,IMU1,1,2,3,45,0,0\n"
                 "0.01,IMU1,1,2,3,46,0,0\n"     # duplicated time
                 "0.02,IMU1,x,2,3,46,0,0\n"     # garbage
                 "0.03,IMU1,1\n")               # too short
    traces = read_cats(p)
    assert set(traces) == {"IMU0", "IMU1"}
    i0, i1 = traces["IMU0"], traces["IMU1"]
    np.testing.assert_allclose(i0.t_s, [0.0, 0.01, 0.02])
    np.testing.assert_allclose(i0.channels["gyro_x_rad_s"][:2], [math.pi, 2 * math.pi])
    assert math.isnan(i0.channels["gyro_x_rad_s"][2])
    assert i0.metadata["rows_unsorted"] == "1" and i0.metadata["values_missing"] == "1"
    np.testing.assert_allclose(i1.channels["gyro_x_rad_s"], [math.pi / 2, math.pi / 4])
    assert i1.metadata["rows_duplicated"] == "1"
    assert i0.metadata["rows_bad"] == "2"  # bad rows are counted file-wide
    assert any("unreadable rows" in w for w in warnings_of(i1))


def test_altus_fixture_phases_and_cleaning():
    p = FIXTURES / "synthetic_case5_altus.csv"
    truth = json.loads((FIXTURES / "synthetic_case5_truth.json").read_text())
    assert sniff(p) == "altus"
    tr = read_altus(p)
    assert tr.metadata["format"] == "altus"
    assert len(tr) == truth["samples"]  # the duplicate collapsed
    assert tr.metadata["rows_duplicated"] == "1" and tr.metadata["rows_unsorted"] == "1"
    assert tr.metadata["values_missing"] == "3"
    phases = json.loads(tr.metadata["phases"])
    assert [n for _, n in phases] == ["boost", "coast"]
    assert abs(phases[1][0] - (truth["burnout_sim_s"] + truth["clock_offset_s"])) <= 0.0101
    # roll rate of the scenario (27.7 rad/s) through the deg/s export, back in rad/s
    assert np.nanmedian(tr.channels["gyro_x_rad_s"]) == pytest.approx(27.7, rel=0.02)


def test_altus_hand_written(tmp_path):
    p = tmp_path / "tm.csv"
    p.write_text("#version,serial,flight,call,time,state,state_name,acceleration,accel_x,"
                 "accel_y,accel_z,gyro_roll,gyro_pitch,gyro_yaw\n"
                 "1,2,3,N0CALL,0.5,3,boost,50,0,0,50,57.29577951308232,0,-180\n"
                 "1,2,3,N0CALL,0.6,5,coast,-5,0,0,-5,0,90,0\n")
    tr = read_altus(p)
    np.testing.assert_allclose(tr.channels["gyro_x_rad_s"], [1.0, 0.0])
    np.testing.assert_allclose(tr.channels["gyro_y_rad_s"], [0.0, math.pi / 2])
    np.testing.assert_allclose(tr.channels["gyro_z_rad_s"], [-math.pi, 0.0])
    np.testing.assert_allclose(tr.channels["axial_accel_m_s2"], [50.0, -5.0])
    assert json.loads(tr.metadata["phases"]) == [[0.5, "boost"], [0.6, "coast"]]


def test_generic_csv_column_map(tmp_path):
    p = tmp_path / "g.csv"
    p.write_text("when_ms,wx,wy,wz\n0,180,0,1\n10,nan,-90,1\n20,0,0,1\n")
    tr = read_generic(p, "t=when_ms:ms,gx=wx:deg_s,gy=wy:deg_s,gz=wz")
    np.testing.assert_allclose(tr.t_s, [0.0, 0.01, 0.02])
    assert tr.channels["gyro_x_rad_s"][0] == pytest.approx(math.pi)
    assert math.isnan(tr.channels["gyro_x_rad_s"][1])
    assert tr.channels["gyro_y_rad_s"][1] == pytest.approx(-math.pi / 2)
    np.testing.assert_allclose(tr.channels["gyro_z_rad_s"], 1.0)  # rad/s by default


@pytest.mark.parametrize("text, match", [
    ("a,b,c\n1,2,3\n", "no time column"),
    ("t_s,gyro_x_rad_s\nfoo,1\nbar,2\n", "no readable rows.*line 2"),
    ("t_s,x,accel_x_m_s2\n0,1,2\n", "no gyro column.*found: x, accel_x_m_s2"),
    ("", "empty file"),
])
def test_csv_bad_inputs(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(InputError, match=match) as exc:
        read_generic(p)
    assert str(p) in str(exc.value) and "\n" not in str(exc.value)


def test_column_map_errors(tmp_path):
    p = tmp_path / "g.csv"
    p.write_text("time,a\n0,1\n")
    for spec, match in (("gx=a", "no time column"), ("t=time,gx=a:rpm", "rad_s or deg_s"),
                        ("t=time,q=a", "unknown key"), ("t=time,gx=zz", "no column 'zz'")):
        with pytest.raises(InputError, match=match):
            read_generic(p, spec)


# ----- MAVLink ------------------------------------------------------------------------


@pytest.mark.parametrize("v1", [False, True])
def test_tlog_highres_imu(tmp_path, v1):
    t, g = _signal()
    p = tmp_path / "a.tlog"
    write_tlog(p, t, g, "HIGHRES_IMU", v1=v1)
    tr = read_tlog(p)
    assert tr.metadata["message"] == "HIGHRES_IMU" and tr.metadata["time_source"] == "vehicle"
    np.testing.assert_allclose(tr.t_s, t, atol=1e-6)
    for i, ax in enumerate("xyz"):
        np.testing.assert_allclose(tr.channels[f"gyro_{ax}_rad_s"], g[:, i], atol=1e-6)
    np.testing.assert_allclose(tr.channels["accel_z_m_s2"], -9.8, rtol=1e-6)


def test_tlog_scaled_imu_and_attitude(tmp_path):
    t, g = _signal(50, 0.01)
    write_tlog(tmp_path / "s.tlog", t, g, "SCALED_IMU")
    tr = read_tlog(tmp_path / "s.tlog")
    np.testing.assert_allclose(tr.channels["gyro_x_rad_s"], np.round(g[:, 0] * 1000) / 1000)
    assert tr.metadata["gyro_clipped"] == "0"
    write_tlog(tmp_path / "a.tlog", t, g, "ATTITUDE")
    tr = read_tlog(tmp_path / "a.tlog")
    assert tr.metadata["message"] == "ATTITUDE"
    np.testing.assert_allclose(tr.channels["gyro_y_rad_s"], g[:, 1], atol=1e-6)


def test_tlog_truncated_and_corrupt(tmp_path):
    t, g = _signal(100)
    p = tmp_path / "a.tlog"
    offsets = write_tlog(p, t, g)
    data = p.read_bytes()
    cut = tmp_path / "cut.tlog"
    cut.write_bytes(data[: offsets[60] + 20])  # record 60 cut mid-frame
    tr = read_tlog(cut)
    assert len(tr) == 60
    assert any("cut-short" in w for w in warnings_of(tr))
    bad = bytearray(data)
    bad[offsets[30] + 8 + 12] ^= 0xFF  # a payload byte of record 30: CRC fails
    (tmp_path / "bad.tlog").write_bytes(bytes(bad))
    tr = read_tlog(tmp_path / "bad.tlog")
    assert 95 <= len(tr) <= 99 and int(tr.metadata["frames_bad"]) >= 1


def test_tlog_without_imu_names_file_and_size(tmp_path):
    p = tmp_path / "junk.tlog"
    p.write_bytes(b"\x00" * 8 + b"not mavlink at all" * 10)
    with pytest.raises(InputError, match=r"junk.tlog: no gyro messages .* in 188 bytes"):
        read_tlog(p)


def test_tlog_fixture_offset():
    tr = load_recording(FIXTURES / "synthetic_case5.tlog")
    truth = json.loads((FIXTURES / "synthetic_case5_truth.json").read_text())
    assert len(tr) == truth["samples"]
    assert tr.t_s[0] == pytest.approx(truth["clock_offset_s"], abs=1e-6)


# ----- ULog ---------------------------------------------------------------------------


@pytest.mark.parametrize("topic", ["sensor_combined", "sensor_gyro"])
def test_ulog_byte_built(tmp_path, topic):
    t, g = _signal()
    p = tmp_path / "a.ulg"
    write_ulog(p, t, g, topic)
    tr = read_ulog(p)
    assert tr.metadata["topic"] == topic
    np.testing.assert_allclose(tr.t_s, t, atol=1e-6)
    np.testing.assert_allclose(tr.channels["gyro_y_rad_s"], g[:, 1], rtol=1e-6, atol=1e-7)


def test_ulog_bad_inputs(tmp_path):
    t, g = _signal()
    write_ulog(tmp_path / "b.ulg", t, g, "battery_status")
    with pytest.raises(InputError, match=r"b\.ulg: no gyro topic"):
        read_ulog(tmp_path / "b.ulg")
    (tmp_path / "c.ulg").write_bytes(b"garbage" * 5)
    with pytest.raises(InputError, match=r"c\.ulg: not a readable ULog"):
        read_ulog(tmp_path / "c.ulg")
    write_ulog(tmp_path / "d.ulg", t, g)
    data = (tmp_path / "d.ulg").read_bytes()
    (tmp_path / "e.ulg").write_bytes(data[: len(data) // 2])
    tr = read_ulog(tmp_path / "e.ulg")  # partial: what is whole is read
    assert 0 < len(tr) < len(t)


# ----- MCAP ---------------------------------------------------------------------------


def test_mcap_json_channels(tmp_path):
    t, g = _signal()
    p = tmp_path / "a.mcap"
    write_mcap(p, t, g)
    traces = read_mcap(p)
    assert set(traces) == {"/imu/gyro"}  # /log has no numeric field
    tr = traces["/imu/gyro"]
    np.testing.assert_allclose(tr.t_s, t)
    np.testing.assert_allclose(tr.channels["gyro_z_rad_s"], g[:, 2])
    assert "gyro_nested_q" in tr.channels and "gyro_label" not in tr.channels


def test_mcap_truncated(tmp_path):
    t, g = _signal(400)
    p = tmp_path / "a.mcap"
    write_mcap(p, t, g, chunk_size=2048)
    data = p.read_bytes()
    (tmp_path / "cut.mcap").write_bytes(data[: len(data) // 2])
    tr = read_mcap(tmp_path / "cut.mcap")["/imu/gyro"]
    assert 0 < len(tr) < 400
    np.testing.assert_allclose(tr.t_s, t[: len(tr)])
    assert any("stopped at byte" in w for w in warnings_of(tr))
    (tmp_path / "junk.mcap").write_bytes(b"\x89MCAP0\r\n" + b"\x01" * 50)
    with pytest.raises(InputError, match=r"junk\.mcap: no JSON messages"):
        read_mcap(tmp_path / "junk.mcap")


def test_load_recording_unknown_suffix(tmp_path):
    p = tmp_path / "x.dat"
    p.write_text("1")
    with pytest.raises(InputError, match="unknown file type"):
        load_recording(p)
    with pytest.raises(InputError, match="no such file"):
        load_recording(Path(tmp_path / "missing.csv"))


# ----- DataFlash ----------------------------------------------------------------------


def test_dataflash_byte_built(tmp_path):
    t, g = _signal(50, 0.01)
    p = tmp_path / "a.bin"
    write_dataflash(p, t, g)
    tr = read_dataflash(p)
    np.testing.assert_allclose(tr.t_s, t, atol=1e-6)
    np.testing.assert_allclose(tr.channels["gyro_x_rad_s"], g[:, 0], rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(tr.channels["accel_z_m_s2"], -9.8, rtol=1e-6)
    tr1 = read_dataflash(p, instance=1)
    np.testing.assert_allclose(tr1.channels["accel_z_m_s2"], -10.8, rtol=1e-6)
    data = bytearray(p.read_bytes())
    rec0 = 2 * 89  # first IMU record: after the two FMT records
    data[rec0 + 10 * 36] = 0x00  # break the sync byte of one record
    (tmp_path / "bad.bin").write_bytes(bytes(data))
    tr = read_dataflash(tmp_path / "bad.bin")
    assert len(tr) == 49 and any("bad record headers" in w for w in warnings_of(tr))
    (tmp_path / "junk.bin").write_bytes(b"junk" * 30)
    with pytest.raises(InputError, match=r"junk\.bin: not a DataFlash log: .* at byte 0"):
        read_dataflash(tmp_path / "junk.bin")


def test_dataflash_damage_is_one_warning_not_a_line_per_byte(tmp_path, capfd):
    """pymavlink's compiled indexer writes a "bad header" line per bad byte to file
    descriptor 2 (past sys.stderr): nothing of it reaches the terminal, and the one
    warning counts what was broken. Reference: the damage itself. Breaking the sync
    byte of 130 of the 36-byte IMU records makes each unreadable whole: 130 x 36 bad
    bytes, the first at the first broken record's offset."""
    t, g = _signal(500, 0.01)
    p = tmp_path / "a.bin"
    write_dataflash(p, t, g)
    data = bytearray(p.read_bytes())
    rec0 = 2 * 89  # first IMU record: after the two FMT records
    broken = range(10, 400, 3)
    for k in broken:
        data[rec0 + k * 36] = 0x00
    (tmp_path / "bad.bin").write_bytes(bytes(data))
    capfd.readouterr()
    tr = read_dataflash(tmp_path / "bad.bin")
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    # Records alternate IMU instances 0 and 1: instance 0 loses the even-numbered ones.
    assert len(tr) == 500 - sum(1 for k in broken if k % 2 == 0)
    assert f"{36 * len(broken)} bytes of bad record headers skipped (first at byte " \
        f"{rec0 + 10 * 36})" in warnings_of(tr)


def test_ulog_prefers_the_raw_highest_rate_gyro_and_says_so(tmp_path):
    """The issue's log: vehicle_angular_velocity at 50 Hz and sensor_combined at 250 Hz;
    the raw 250 Hz one is used, and the choice and the candidates are in the metadata."""
    from helpers.replay_files import write_ulog_topics

    t_fast = np.arange(0, 4, 0.004)
    t_slow = np.arange(0, 4, 0.02)
    g = lambda t: np.column_stack([np.sin(3 * t), np.cos(3 * t), 0 * t])  # noqa: E731
    p = tmp_path / "two.ulg"
    write_ulog_topics(p, {"vehicle_angular_velocity": (t_slow, g(t_slow)),
                          "sensor_combined": (t_fast, g(t_fast))})
    tr = read_ulog(p)
    assert tr.metadata["topic"] == "sensor_combined" and len(tr) == t_fast.size
    assert "250 Hz; raw gyro at the highest rate" in tr.metadata["choice"]
    assert "vehicle_angular_velocity[0] 50 Hz" in tr.metadata["candidates"]
    forced = read_ulog(p, "vehicle_angular_velocity")
    assert len(forced) == t_slow.size and "`imu`" in forced.metadata["choice"]  # the caller asked

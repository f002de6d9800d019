"""MCAP recording: completeness and order, schemas, metadata, raw frames, SIGTERM, kill -9."""

from __future__ import annotations

import base64
import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as m2

from sim.instruments import InstrumentSuite, stack
from sim.integrate import Stepper
from sim.model import build_model
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle
from telemetry.attitude import attitude_of
from telemetry.mcap_reader import read_messages, read_summary, recover
from telemetry.mcap_recorder import McapRecorder
from telemetry.runner import RunConfig, Runner

ROOT = Path(__file__).resolve().parents[1]


def _drain(sock: socket.socket, seconds: float = 0.3) -> list[bytes]:
    sock.settimeout(0.05)
    out, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        with contextlib.suppress(TimeoutError):
            out.append(sock.recvfrom(65536)[0])
    return out


@pytest.mark.slow
def test_run_recording_complete_ordered_with_schemas_and_raw_frames(tmp_path):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    path = tmp_path / "run.mcap"
    sc = load_scenario("normal").with_overrides({"duration_s": 0.4, "seed": 42})
    cfg = RunConfig(sc, speed=None, mcap=str(path), status="off",
                    mavlink=(f"udpout:127.0.0.1:{rx.getsockname()[1]}",))
    before_ns = time.time_ns()
    summary = Runner(cfg).run()
    after_ns = time.time_ns()
    received = _drain(rx)
    rx.close()
    assert summary.samples == 401 and summary.mcap.dropped == 0

    info = read_summary(path)
    for topic in ("/truth", "/imu/gyro", "/imu/accel", "/attitude", "/tf", "/mavlink/frames",
                  "/log", "/link/faults"):
        enc, _name, schema, msg_enc = info["schemas"][topic]
        assert (enc, msg_enc) == ("jsonschema", "json")
        assert schema["type"] == "object" and schema["properties"]
    assert json.loads(info["metadata"]["scenario"]["json"])["name"] == "normal"
    sensors = info["metadata"]["sensors"]
    assert (sensors["preset"], sensors["seed"]) == ("ideal", "42")
    assert info["metadata"]["vehicle"]["name"]
    assert info["metadata"]["software"]["burnout"]

    msgs = read_messages(path)
    truth = [(t, d) for topic, t, d in msgs if topic == "/truth"]
    # every sample once, in order, its simulated time (k / rate) in t_s; the log time is
    # the wall clock: the origin (sample 0, taken during the run by this test's clock)
    # plus k / rate at --speed max
    assert [round(d["t_s"] * 1000) for _, d in truth] == list(range(401))
    origin = int(info["metadata"]["time"]["origin_unix_ns"])
    assert before_ns <= origin <= after_ns
    assert [t for t, _ in truth] == [origin + round(k * 1e6) for k in range(401)]
    # and with the values the model gives
    ref = Stepper(build_model(load_vehicle(sc.vehicle), sc), 1e-3)
    for _ in range(200):
        o = ref.advance()
    assert truth[200][1]["yaw_rad"] == float(o.yaw_rad)
    gyro = [d for topic, _, d in msgs if topic == "/imu/gyro"]
    assert gyro[200]["x_rad_s"] == float(o.body_rate_x_rad_s)  # ideal gyro: the roll rate
    att = [d for topic, _, d in msgs if topic == "/attitude"]
    assert att[200]["roll_rad"] == attitude_of(o).roll_rad

    # raw frames: byte for byte what the ground station received, in the same order
    frames = [base64.b64decode(d["data"]) for topic, _, d in msgs if topic == "/mavlink/frames"]
    assert frames == received
    parser = m2.MAVLink(None)
    decoded = [m.get_type() for f in frames for m in parser.parse_buffer(f) or []]
    names = [d["name"] for topic, _, d in msgs if topic == "/mavlink/frames"]
    assert decoded == names and "ATTITUDE" in names


def _fake_samples(rec: McapRecorder, n: int) -> None:
    sc = load_scenario("normal")
    st = Stepper(build_model(load_vehicle(sc.vehicle), sc), 1e-3)
    for k in range(n):
        o = st.observe() if k == 0 else st.advance()
        rec.sample(k, o, InstrumentSuite().measure(stack([o])).samples()[0], attitude_of(o))
        if k % 50 == 0:
            rec.frame(float(o.t_s), b"\xfd\x00\x00\x00\x00\x01\x01\x00\x00\x00xx", "HEARTBEAT")
        if k % 100 == 99:
            time.sleep(0.03)  # let the writer flush a chunk every so often


@pytest.mark.slow
def test_truncated_file_recovers_up_to_last_chunk(tmp_path):
    path = tmp_path / "full.mcap"
    rec = McapRecorder(path, {"scenario": {"name": "normal"}}, chunk_size=16 * 1024,
                       flush_interval_s=0.02)
    _fake_samples(rec, 600)
    rec.close()
    data = path.read_bytes()
    assert read_summary(path)["chunks"] >= 4
    previous = -1
    for frac in (0.35, 0.6, 0.9):
        cut = tmp_path / f"cut{frac}.mcap"
        cut.write_bytes(data[: int(len(data) * frac)])
        r = recover(cut)
        assert r.stopped_by != "end of file"  # it noticed the cut
        truth = [d for topic, _, d in read_messages(r.path, ["/truth"])]
        n = len(truth)
        assert 0 < n < 600 and n > previous  # more of the file, more recovered
        previous = n
        assert [round(d["t_s"] * 1000) for d in truth] == list(range(n))  # a clean prefix
        assert r.metadata["scenario"] == {"name": "normal"}
        assert read_summary(r.path)["schemas"]["/truth"][0] == "jsonschema"
    # the whole file recovers whole
    whole = recover(path)
    assert whole.messages["/truth"] == 600 and whole.stopped_by == "end of file"


def _run_cli(tmp_path: Path, *extra: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-m", "burnout", "run", "--duration", "30", "--no-mavlink",
         "--speed", "1", *extra],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        start_new_session=True,  # its own process group, so a test can kill it whole
    )


def _wait_for_file(path: Path, size: int, timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if path.exists() and path.stat().st_size > size:
            return
        time.sleep(0.05)
    raise AssertionError(f"{path} did not grow past {size} bytes")


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
@pytest.mark.slow
def test_sigterm_and_ctrl_c_leave_a_complete_file(tmp_path, sig):
    path = tmp_path / "term.mcap"
    proc = _run_cli(tmp_path, "--mcap", str(path))
    try:
        _wait_for_file(path, 20000)
        proc.send_signal(sig)
        _out, err = proc.communicate(timeout=15)
    finally:
        proc.kill()
    assert proc.returncode == 0, err.decode()
    info = read_summary(path)  # has a summary: finalised
    truth = [d for topic, _, d in read_messages(path, ["/truth"])]
    assert 100 < len(truth) < 30001
    assert [round(d["t_s"] * 1000) for d in truth] == list(range(len(truth)))
    assert info["message_count"] >= 4 * len(truth)
    assert b"interrupted" in err


@pytest.mark.slow
def test_kill9_of_the_process_group_is_recoverable(tmp_path):
    """SIGKILL to the emulator and its writer process: a truncated file, recovered."""
    path = tmp_path / "killed.mcap"
    proc = _run_cli(tmp_path, "--mcap", str(path))
    try:
        _wait_for_file(path, 60000)
        time.sleep(0.6)  # at least one more flush interval
        os.killpg(proc.pid, signal.SIGKILL)  # no chance to finalise, for anyone
        proc.communicate(timeout=10)
    finally:
        proc.kill()
    r = recover(path)
    assert r.stopped_by != "end of file"  # it was cut short
    truth = [d for topic, _, d in read_messages(r.path, ["/truth"])]
    assert len(truth) > 100
    assert [round(d["t_s"] * 1000) for d in truth] == list(range(len(truth)))
    assert np.isfinite([d["yaw_rad"] for d in truth]).all()


@pytest.mark.slow
def test_kill9_of_the_emulator_alone_still_finishes_the_file(tmp_path):
    """The writer process sees its pipe close and finalises what it received."""
    path = tmp_path / "parent-killed.mcap"
    proc = _run_cli(tmp_path, "--mcap", str(path))
    try:
        _wait_for_file(path, 20000)
        proc.kill()
        proc.communicate(timeout=10)
    finally:
        proc.kill()
    end = time.monotonic() + 10
    while time.monotonic() < end:
        try:
            info = read_summary(path)
            break
        except Exception:
            time.sleep(0.1)  # the writer is still finishing
    else:
        raise AssertionError("file not finalised after the parent was killed")
    assert info["message_count"] > 100


@pytest.mark.slow
def test_a_flush_writes_everything_received_while_the_run_goes_on(tmp_path):
    """The writer holds what it receives between flushes (encoded in one stretch), but a
    flush still puts all of it on disk: with the recorder still open, a copy of the file
    recovers every sample handed over (polled until it does, at most 20 s)."""
    path = tmp_path / "open.mcap"
    rec = McapRecorder(path, {"scenario": {"name": "normal"}}, flush_interval_s=0.1)
    try:
        _fake_samples(rec, 300)
        deadline = time.monotonic() + 20
        got = 0
        while got < 300 and time.monotonic() < deadline:
            time.sleep(0.05)
            snap = tmp_path / "snap.mcap"
            snap.write_bytes(path.read_bytes())
            got = recover(snap, tmp_path / "snap-rec.mcap").messages.get("/truth", 0)
        assert got == 300, f"only {got} of 300 samples on disk while the recording is open"
    finally:
        rec.close()
    assert read_summary(path)["message_count"] >= 5 * 300

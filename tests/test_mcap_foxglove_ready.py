"""The MCAP opens in the tools people use: read with the independent `mcap` library reader
(its summary, not ours), every message of every channel valid against its channel's JSON
schema (the `jsonschema` package, Draft 2020-12), Foxglove's well-known schemas where they
apply, wall-clock log times; and a recording stopped at any moment is a valid MCAP."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import jsonschema
import pytest
from mcap.reader import make_reader

from sim.scenario import load_scenario
from telemetry.channels import TOPICS
from telemetry.faults import parse_fault_option
from telemetry.runner import RunConfig, Runner

ROOT = Path(__file__).resolve().parents[1]
# gyro.x NaN burst, yaw-gyro and accel.z dropouts: nulls in the data, valid flags both ways
FAULTS = "gyro.x:nan@0.10-0.15;yaw_gyro:dropout@0.2-0.3;accel.z:dropout@0.25-0.3"


def _read(path: Path):
    """Summary, metadata and every message through mcap's own reader (seeks the summary)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, f"{path}: no summary"
        meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        msgs = [(ch.topic, schema, m) for schema, ch, m in reader.iter_messages()]
    return summary, meta, msgs


@pytest.fixture(scope="module")
def faulted(tmp_path_factory):
    path = tmp_path_factory.mktemp("fx") / "faulted.mcap"
    sc = load_scenario("normal").with_overrides({"duration_s": 0.4, "seed": 3})
    before = time.time_ns()
    runner = Runner(RunConfig(sc, speed=None, mcap=str(path), status="off",
                              sensors="mems-typical", sensor_faults=FAULTS,
                              mavlink=("udpout:127.0.0.1:9",),
                              faults=(parse_fault_option("loss=0.2"),)))
    runner.log("a line for /log")
    runner.run()
    return path, before, time.time_ns()


def _validate(path: Path) -> dict[str, int]:
    """Every message of `path` against its channel's JSON schema; messages per topic."""
    summary, _meta, msgs = _read(path)
    topics = {ch.topic for ch in summary.channels.values()}
    assert topics == set(TOPICS)
    validators = {}
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        assert (schema.encoding, ch.message_encoding) == ("jsonschema", "json")
        doc = json.loads(schema.data)
        jsonschema.Draft202012Validator.check_schema(doc)
        validators[ch.topic] = jsonschema.Draft202012Validator(doc)
    per_topic: dict[str, int] = {}
    def not_json(c: str) -> None:
        raise AssertionError(f"{c} in a JSON message")  # NaN/Infinity break other readers

    for topic, _schema, m in msgs:
        obj = json.loads(m.data, parse_constant=not_json)
        errors = list(validators[topic].iter_errors(obj))
        assert not errors, f"{topic} message {m.sequence}: {errors[0].message}"
        per_topic[topic] = per_topic.get(topic, 0) + 1
    assert summary.statistics.message_count == len(msgs)
    return per_topic


@pytest.mark.slow
def test_every_message_valid_against_its_channel_schema(faulted):
    path, _, _ = faulted
    per_topic = _validate(path)
    for topic in ("/truth", "/imu/gyro", "/imu/accel", "/attitude", "/tf"):
        assert per_topic[topic] == 401
    assert per_topic["/mavlink/frames"] > 50
    assert per_topic["/link/faults"] > 10 and per_topic["/log"] >= 1


@pytest.fixture(scope="module")
def flight_run(tmp_path_factory):
    """30 s of the whole flight (burnout run flight), thrust scaled down so the apogee
    stays low; 50 Hz, as fast as possible."""
    path = tmp_path_factory.mktemp("fl") / "flight.mcap"
    sc = load_scenario("flight").with_overrides({"duration_s": 30.0, "rate_hz": 50.0,
                                                 "thrust_scale": 0.4})
    Runner(RunConfig(sc, speed=None, mcap=str(path), status="off", mavlink=())).run()
    return path


@pytest.mark.slow
def test_a_flight_recording_is_valid_and_its_position_is_a_foxglove_location_fix(flight_run):
    per_topic = _validate(flight_run)
    for topic in ("/truth", "/flight", "/baro"):
        assert per_topic[topic] == 30 * 50 + 1
    assert per_topic["/gps"] == per_topic["/location"] == 30 * 10 + 1  # 10 Hz epochs
    summary, _meta, msgs = _read(flight_run)
    by_name = {summary.schemas[ch.schema_id].name: ch.topic for ch in summary.channels.values()}
    assert by_name["foxglove.LocationFix"] == "/location"  # what the Map panel looks for
    flight = {round(json.loads(m.data)["t_s"] * 1000): json.loads(m.data)
              for t, _, m in msgs if t == "/flight"}
    fixes = [json.loads(m.data) for t, _, m in msgs if t == "/location"]
    for fix in fixes[::25]:
        f = flight[round(fix["t_s"] * 1000)]
        assert (fix["latitude"], fix["longitude"], fix["altitude"]) == (
            f["lat_deg"], f["lon_deg"], f["alt_msl_m"])
    phases = [f["phase_name"] for f in flight.values()]
    assert phases[0] == "PAD" and "FIRST_STAGE_BOOST" in phases and phases[-1] == "BURNOUT"


@pytest.mark.slow
def test_nan_and_dropout_are_null_with_validity(faulted):
    path, _, _ = faulted
    _, _, msgs = _read(path)
    gyro = {round(json.loads(m.data)["t_s"] * 1000): json.loads(m.data)
            for t, _, m in msgs if t == "/imu/gyro"}
    accel = {round(json.loads(m.data)["t_s"] * 1000): json.loads(m.data)
             for t, _, m in msgs if t == "/imu/accel"}
    # NaN fault: null, and the sensor did report (valid true)
    assert gyro[120]["x_rad_s"] is None and gyro[120]["valid"]["x"] is True
    assert isinstance(gyro[120]["y_rad_s"], float)
    # dropout: null and not valid
    assert gyro[250]["yaw_gyro_rad"] is None and gyro[250]["valid"]["yaw_gyro"] is False
    assert accel[270]["z_m_s2"] is None and accel[270]["valid"]["z"] is False
    assert accel[270]["valid"]["x"] is True and math.isfinite(accel[270]["x_m_s2"])
    # outside the windows: numbers, valid
    assert math.isfinite(gyro[50]["x_rad_s"]) and all(gyro[50]["valid"].values())


def test_log_times_are_wall_clock_and_foxglove_schemas(faulted):
    path, before, after = faulted
    summary, meta, msgs = _read(path)
    origin = int(meta["time"]["origin_unix_ns"])
    assert before <= origin <= after  # a real date, taken by this test's own clock
    assert summary.statistics.message_start_time >= origin
    for topic, _schema, m in msgs:
        obj = json.loads(m.data)
        t_s = obj["t_s"]
        # --speed max: origin + simulated time, to the nanosecond rounding
        assert m.log_time == m.publish_time == origin + round(t_s * 1e9), topic
    by_name = {summary.schemas[ch.schema_id].name: ch.topic for ch in summary.channels.values()}
    assert by_name["foxglove.FrameTransform"] == "/tf"
    assert by_name["foxglove.Log"] == "/log"
    tf = [json.loads(m.data) for t, _, m in msgs if t == "/tf"]
    att = [json.loads(m.data) for t, _, m in msgs if t == "/attitude"]
    for a, b in zip(tf, att, strict=True):
        assert a["rotation"] == {"x": b["q"]["x"], "y": b["q"]["y"], "z": b["q"]["z"],
                                 "w": b["q"]["w"]}
        ns = a["timestamp"]["sec"] * 10**9 + a["timestamp"]["nsec"]
        assert ns == origin + round(a["t_s"] * 1e9)
    # the vehicle turns in the 3D panel: the rotation is not constant
    assert len({round(x["rotation"]["z"], 6) for x in tf}) > 10


def test_foxglove_schemas_have_foxglove_structure():
    """The derived schemas against Foxglove's documented message layout (docs.foxglove.dev,
    FrameTransform and Log): field names and JSON types."""
    from telemetry.foxglove_schemas import foxglove_jsonschema

    ft = foxglove_jsonschema("FrameTransform")
    assert ft["title"] == "foxglove.FrameTransform"
    assert set(ft["properties"]) == {"timestamp", "parent_frame_id", "child_frame_id",
                                     "translation", "rotation"}
    assert set(ft["properties"]["timestamp"]["properties"]) == {"sec", "nsec"}
    assert set(ft["properties"]["rotation"]["properties"]) == set("xyzw")
    assert ft["properties"]["rotation"]["properties"]["w"]["type"] == "number"
    log = foxglove_jsonschema("Log")
    assert {"timestamp", "level", "message", "name", "file", "line"} <= set(log["properties"])
    levels = {o["title"]: o["const"] for o in log["properties"]["level"]["oneOf"]}
    assert levels["INFO"] == 2 and levels["WARNING"] == 3 and levels["FATAL"] == 5
    v = jsonschema.Draft202012Validator(log)
    assert not v.is_valid({"timestamp": {"sec": 1, "nsec": 2}, "level": 9, "message": "x",
                           "name": "", "file": "", "line": 0})  # 9 is no level: it can fail


# ----- never a file that is not MCAP ---------------------------------------------------


def _valid(path: Path) -> int:
    """Message count of a valid, finished MCAP (raises on anything else)."""
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert {ch.topic for ch in summary.channels.values()} == set(TOPICS)
    return summary.statistics.message_count


def test_empty_recording_is_a_valid_mcap(tmp_path):
    from telemetry.mcap_recorder import McapRecorder

    rec = McapRecorder(tmp_path / "empty.mcap", {"scenario": {"name": "normal"}})
    rec.close()
    assert _valid(tmp_path / "empty.mcap") == 0
    rec.close()  # idempotent


def _script(tmp_path: Path, body: str) -> subprocess.CompletedProcess:
    code = textwrap.dedent("""
        import os, signal, sys, time
        import telemetry.mcap_recorder as m
        from telemetry.mcap_recorder import McapRecorder
        path = sys.argv[1]
    """) + textwrap.dedent(body)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-c", code, str(tmp_path / "r.mcap")], env=env,
                          capture_output=True, text=True, timeout=60, start_new_session=True)


def _wait_valid(path: Path, timeout: float = 20.0) -> int:
    end = time.monotonic() + timeout
    while True:
        try:
            return _valid(path)
        except Exception:
            if time.monotonic() > end:
                raise
            time.sleep(0.05)  # the writer process is finishing the file after its parent


@pytest.mark.slow
def test_interrupted_while_the_writer_starts_leaves_a_valid_file(tmp_path):
    """A KeyboardInterrupt inside the constructor, after the empty file is in place and
    before the writer is told to go: the empty recording stays, valid."""
    res = _script(tmp_path, """
        real = m.write_empty
        def interrupted(*a, **k):
            real(*a, **k)
            raise KeyboardInterrupt
        m.write_empty = interrupted
        try:
            McapRecorder(path, {"scenario": {"name": "normal"}})
        except KeyboardInterrupt:
            print("interrupted")
    """)
    assert res.stdout.strip() == "interrupted", res.stderr
    assert _valid(tmp_path / "r.mcap") == 0


@pytest.mark.slow
def test_ctrl_c_to_the_group_while_the_writer_boots_and_parent_exit(tmp_path):
    """Ctrl-C reaches the whole process group, also the writer process while Python boots
    in it (before it can ignore signals); then the parent dies without closing: the writer
    finishes the file from the samples it got."""
    res = _script(tmp_path, """
        # this process is not the subject; a handler (not SIG_IGN, which the writer
        # would inherit through exec) keeps it alive
        signal.signal(signal.SIGINT, lambda *_: None)
        real = m.write_empty
        def ctrl_c(*a, **k):
            real(*a, **k)
            os.killpg(os.getpgrp(), signal.SIGINT)  # the writer is booting now
        m.write_empty = ctrl_c
        rec = McapRecorder(path, {"scenario": {"name": "normal"}})
        rec.log(0.0, "hello")
        rec.close()
        print("closed", rec.error)
    """)
    assert res.stdout.strip() == "closed None", res.stderr
    assert _valid(tmp_path / "r.mcap") == 1  # the log line


@pytest.mark.slow
def test_recorder_never_closed_is_finished_at_exit(tmp_path):
    """An exception past every cleanup: the interpreter still exits (no wait on the writer
    process) and the file is finished."""
    res = _script(tmp_path, """
        rec = McapRecorder(path, {"scenario": {"name": "normal"}})
        rec.log(0.0, "hello")
        raise SystemExit(3)
    """)
    assert res.returncode == 3, res.stderr
    assert _wait_valid(tmp_path / "r.mcap") == 0  # the line was never handed over


@pytest.mark.slow
def test_parent_killed_right_after_start_leaves_a_valid_file(tmp_path):
    res = _script(tmp_path, """
        rec = McapRecorder(path, {"scenario": {"name": "normal"}})
        rec.log(0.0, "hello")
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    assert res.returncode == -signal.SIGKILL
    assert _wait_valid(tmp_path / "r.mcap") >= 0


def _run(tmp_path: Path, *extra: str) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-m", "burnout", "run", "--speed", "max", "--duration", "30",
         "--no-mavlink", "--mcap", str(tmp_path / "x.mcap"), *extra],
        cwd=tmp_path, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        start_new_session=True)


@pytest.mark.slow
def test_sigterm_right_after_start_never_leaves_an_invalid_file(tmp_path):
    proc = _run(tmp_path)
    proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=60)
    path = tmp_path / "x.mcap"
    if path.exists():  # killed before the recording was opened: no file at all is fine
        _wait_valid(path)
    assert not list(tmp_path.glob(".*.partial")) or not path.exists()


@pytest.mark.slow
def test_sigterm_after_the_first_output_leaves_a_valid_file(tmp_path):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(30)  # bounds a run that never starts; the count below decides
    proc = _run(tmp_path, "--udp", f"127.0.0.1:{rx.getsockname()[1]}")
    try:
        # The run is under way, its samples going out (one plain-UDP datagram each): the
        # signal after the 2000th received. (Its first status line, the signal before,
        # comes only after 5 s when stderr is not a terminal.)
        for _ in range(2000):
            rx.recv(2048)
        proc.send_signal(signal.SIGTERM)
        rest: list[bytes] = []
        t = threading.Thread(target=lambda: rest.append(proc.stderr.read()))
        t.start()
        rc = proc.wait(timeout=60)
        t.join()
    finally:
        proc.kill()
        rx.close()
    assert rc == 0, rest
    # Nothing recorded is lost: the file holds every message the summary counted.
    said = re.search(rb"MCAP: \S+ \((\d+) messages\)", rest[0])
    assert said, rest
    assert _valid(tmp_path / "x.mcap") == int(said.group(1)) > 1000

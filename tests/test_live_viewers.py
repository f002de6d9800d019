"""Live viewing during a run: a Foxglove WebSocket client (the `websockets` package speaking
the Foxglove WebSocket protocol as Foxglove does) sees the channels advertised and receives their
messages; a Rerun stream carries one row per sample per series. Count-based: the run is
stopped once the client has what it waits for."""

from __future__ import annotations

import asyncio
import contextlib
import json
import signal
import struct
import subprocess
import sys
import threading
import time
from pathlib import Path

import jsonschema
import pytest
from helpers.replay_files import rerun_env

from sim.scenario import load_scenario
from telemetry.channels import TOPICS
from telemetry.foxglove_live import parse_hostport
from telemetry.runner import RunConfig, Runner

RERUN = Path(sys.executable).parent / "rerun"


def _runner(tmp_path: Path, **kw) -> Runner:
    sc = load_scenario("normal").with_overrides({"duration_s": 20.0, "seed": 1})
    return Runner(RunConfig(sc, speed=1.0, mavlink=(), status="off",
                            mcap=str(tmp_path / "r.mcap"), **kw))


def test_hostport_parsing():
    assert parse_hostport(None) == ("127.0.0.1", 8765)
    assert parse_hostport("") == ("127.0.0.1", 8765)
    assert parse_hostport("9000") == ("127.0.0.1", 9000)
    assert parse_hostport("0.0.0.0:9001") == ("0.0.0.0", 9001)
    assert parse_hostport("[::1]:9002") == ("::1", 9002)
    from sim.errors import InputError

    # The library names its RunConfig field; `burnout run` renames it to --foxglove.
    with pytest.raises(InputError, match=r"^foxglove: expected HOST:PORT") as info:
        parse_hostport("host:port")
    assert info.value.origin == "foxglove"


async def _client(port: int, want: dict[str, int]) -> tuple[dict, dict[str, list]]:
    import websockets

    got: dict[str, list] = {t: [] for t in want}
    # foxglove-sdk's server speaks the protocol under its current name, foxglove.sdk.v1
    # (the same messages as foxglove.websocket.v1): clients offer both, as Foxglove and
    # Lichtblick do
    # close_timeout: the server does not answer the client's close frame while the run
    # goes on (the client then waited websockets' default 10 s at the end of every
    # test); what is checked is all received before the close.
    async with websockets.connect(f"ws://127.0.0.1:{port}",
                                  subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                                  max_size=None, close_timeout=0.5) as ws:
        assert ws.subprotocol == "foxglove.sdk.v1"
        channels: dict[int, dict] = {}
        subs: dict[int, str] = {}
        while any(len(got[t]) < n for t, n in want.items()):
            raw = await asyncio.wait_for(ws.recv(), timeout=30)
            if isinstance(raw, str):
                msg = json.loads(raw)
                if msg.get("op") == "advertise":
                    for ch in msg["channels"]:
                        channels[ch["id"]] = ch
                        if ch["topic"] in want and ch["topic"] not in subs.values():
                            sid = len(subs) + 1
                            subs[sid] = ch["topic"]
                            await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
                                {"id": sid, "channelId": ch["id"]}]}))
                continue
            # binary Message Data: opcode 1, uint32 subscription id, uint64 log time, payload
            assert raw[0] == 1
            sid, log_time = struct.unpack_from("<IQ", raw, 1)
            got[subs[sid]].append((log_time, json.loads(raw[13:])))
    return {ch["topic"]: ch for ch in channels.values()}, got


@pytest.mark.slow
def test_foxglove_client_gets_advertisements_and_messages(tmp_path):
    runner = _runner(tmp_path, foxglove="127.0.0.1:0")  # port 0: a free one
    sink = runner.live.sinks[0]
    stop = threading.Event()
    result: dict = {}

    def run() -> None:
        result["summary"] = runner.run(stop)

    th = threading.Thread(target=run)
    th.start()
    try:
        want = {"/imu/gyro": 50, "/tf": 50, "/mavlink/frames": 20}
        advertised, got = asyncio.run(_client(sink.port, want))
    finally:
        stop.set()
        th.join(30)
    assert set(advertised) == set(TOPICS)  # the recording's channels, all of them
    tf = advertised["/tf"]
    assert (tf["schemaName"], tf["encoding"], tf["schemaEncoding"]) == (
        "foxglove.FrameTransform", "json", "jsonschema")
    assert advertised["/log"]["schemaName"] == "foxglove.Log"
    for topic, rows in got.items():
        validator = jsonschema.Draft202012Validator(json.loads(advertised[topic]["schema"]))
        for log_time, obj in rows:
            validator.validate(obj)
            # log time: the wall clock of the emission, the recording's rule (speed 1)
            assert log_time == runner.live.clock.ns(obj["t_s"])
        ts = [obj["t_s"] for _, obj in rows]
        assert ts == sorted(ts)
    # consecutive samples, none skipped on the way (1 kHz: t_s steps of 1 ms)
    steps = {round((b[1]["t_s"] - a[1]["t_s"]) * 1000) for a, b in
             zip(got["/imu/gyro"], got["/imu/gyro"][1:], strict=False)}
    assert steps == {1}
    assert result["summary"].interrupted


@pytest.mark.slow
def test_foxglove_port_taken_is_one_line_error(tmp_path):
    from sim.errors import InputError

    first = _runner(tmp_path, foxglove="127.0.0.1:0")
    port = first.live.sinks[0].port
    try:
        with pytest.raises(InputError, match=rf"^foxglove: cannot serve on 127\.0\.0\.1:{port}"):
            _runner(tmp_path / "b", foxglove=f"127.0.0.1:{port}")
    finally:
        first.close_outputs()
        first._close_links()
    assert first.recorder.close().error is None


def _rrd_rows(path: Path) -> dict[str, int]:
    from rerun.chunk import RrdReader

    rows: dict[str, int] = {}
    for chunk in RrdReader(path).stream():
        if not chunk.is_static:
            rows[chunk.entity_path] = rows.get(chunk.entity_path, 0) + chunk.num_rows
    return rows


@pytest.mark.slow
def test_rerun_stream_to_a_viewer_server_has_one_row_per_sample(tmp_path, monkeypatch):
    """`--rerun-connect` to a `rerun` server on loopback that saves what it receives: after
    the run, the .rrd read back with Rerun's own reader has one row per sample on every
    series (the sensor faults' NaN burst is a gap). The server's stream has no footer, so
    `rerun rrd verify` does not apply to it (it does to `burnout replay --rrd` files)."""
    env = rerun_env(tmp_path)
    monkeypatch.setenv("XDG_CONFIG_HOME", env["XDG_CONFIG_HOME"])
    monkeypatch.setenv("CI", "1")
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rrd = tmp_path / "live.rrd"
    server = subprocess.Popen([str(RERUN), "--bind", "127.0.0.1", "--port", str(port),
                               "--save", str(rrd)], env=env, stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL)
    try:
        sc = load_scenario("normal").with_overrides({"duration_s": 0.5, "seed": 1})
        runner = Runner(RunConfig(sc, speed=None, mavlink=(), status="off", mcap=None,
                                  sensor_faults="gyro.y:nan@0.1-0.2",
                                  sensors="mems-typical",
                                  rerun_connect=f"rerun+http://127.0.0.1:{port}/proxy"))
        summary = runner.run()
        assert summary.samples == 501
        sent = dict(runner.live.sinks[0].rows)
        assert sent["/imu/gyro/x"] == 501 and sent["/imu/gyro/y"] == 401  # 100 NaN samples
        # the server writes what it received as it comes: wait for the rows (bounded)
        end = time.monotonic() + 30
        rows: dict[str, int] = {}
        while time.monotonic() < end:
            with contextlib.suppress(Exception):  # a chunk still being written
                rows = _rrd_rows(rrd)
            if all(rows.get(p, 0) >= n for p, n in sent.items()):
                break
            time.sleep(0.2)
    finally:
        server.send_signal(signal.SIGINT)  # its Ctrl-C: it closes the file
        try:
            server.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.communicate()
    rows = _rrd_rows(rrd)
    for path, n in sent.items():
        assert rows.get(path) == n, (path, rows)


def test_bad_foxglove_address_names_the_flag(tmp_path, monkeypatch, capsys):
    """`burnout run` renames the library's `foxglove` origin to its flag: one line, exit 2."""
    from burnout.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["run", "--no-mavlink", "--no-mcap", "--foxglove=host:port"]) == 2
    err = capsys.readouterr().err
    assert err == "burnout: error: --foxglove: expected HOST:PORT, got 'host:port'\n", err

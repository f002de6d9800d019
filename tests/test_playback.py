"""burnout play: a recording's frames go back on the wire byte for byte, at their spacing."""

from __future__ import annotations

import base64
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import burnout

from telemetry.links import open_link, parse_endpoint
from telemetry.mcap_reader import read_messages
from telemetry.playback import frames_from_tlog, play, select

FIXTURES = Path(__file__).resolve().parent.parent / "fixtures"


def _receiver() -> tuple[socket.socket, list[tuple[float, bytes]], threading.Event]:
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    # A large receive buffer: --speed max sends hundreds of datagrams in a burst, more than
    # the default buffer holds, and the test is about the player, not the kernel.
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(0.2)
    got: list[tuple[float, bytes]] = []
    done = threading.Event()

    def loop() -> None:
        while not done.is_set():
            try:
                data = sock.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                return
            got.append((time.monotonic(), data))

    threading.Thread(target=loop, daemon=True).start()
    return sock, got, done


@pytest.mark.slow
def test_mcap_frames_played_back_byte_for_byte_at_their_spacing(tmp_path, capsys):
    """A 1 s run recorded to MCAP (its /mavlink/frames channel holds each frame as sent),
    played to a UDP socket at real speed: the datagrams are those frames, in order, byte
    for byte (the recorder's copy is independent of the player), and their arrival times
    keep the recorded spacing: the whole span within 50 ms and the median per-frame
    timing error under 10 ms (a shared machine: under load the player's wake-ups were seen
    4.7 ms late in median; a player that ignored the spacing would be off by the whole
    span, and the span check holds it to 50 ms)."""
    mcap = tmp_path / "run.mcap"
    # The recording in this process (not what is checked); the player in its own, so
    # that its pacing shares no interpreter with the receiver below.
    rec = burnout(capsys, "run", "--duration", "1", "--speed", "max", "--mavlink",
                  "udpout:127.0.0.1:9", "--mcap", str(mcap))
    assert rec.returncode == 0, rec.stderr
    recorded = [(t / 1e9, base64.b64decode(m["data"]))
                for _topic, t, m in read_messages(mcap, topics=["/mavlink/frames"])]
    assert len(recorded) > 100
    sock, got, done = _receiver()
    port = sock.getsockname()[1]
    play_run = subprocess.run([sys.executable, "-m", "burnout", "play", str(mcap),
                               "--mavlink", f"udpout:127.0.0.1:{port}"],
                              capture_output=True, text=True, timeout=120)
    time.sleep(0.3)
    done.set()
    sock.close()
    assert play_run.returncode == 0, play_run.stderr
    assert [d for _t, d in got] == [d for _t, d in recorded]
    t_rec = np.array([t for t, _d in recorded]) - recorded[0][0]
    t_got = np.array([t for t, _d in got]) - got[0][0]
    assert abs(t_got[-1] - t_rec[-1]) < 0.05
    assert np.median(np.abs(t_got - t_rec)) < 10e-3


def test_tlog_frames_match_pymavlink_parsing():
    """The tlog fixture, written with pymavlink's encoder: our framing gives the same frames
    and timestamps as pymavlink's own tlog reader (an independent parser), and every frame
    goes out once, as fast as possible."""
    from pymavlink import mavutil

    path = FIXTURES / "synthetic_case5.tlog"
    frames, rest = frames_from_tlog(path)
    assert rest == 0
    conn = mavutil.mavlink_connection(str(path), notimestamps=False, dialect="common")
    ref = []
    while True:
        msg = conn.recv_msg()
        if msg is None:
            break
        ref.append((msg._timestamp, bytes(msg.get_msgbuf())))
    assert [f.data for f in frames] == [d for _t, d in ref]
    assert np.allclose([f.t_s for f in frames], [t for t, _d in ref], atol=1e-6)
    sock, got, done = _receiver()
    link = open_link(parse_endpoint(f"udpout:127.0.0.1:{sock.getsockname()[1]}"))
    stats = play(select(frames, 1.0, 2.0), [link], speed=None)
    link.close()
    time.sleep(0.3)
    done.set()
    sock.close()
    window = [f for f in frames if 1.0 <= f.t_s - frames[0].t_s <= 2.0]
    assert stats.sent == len(window) and [d for _t, d in got] == [f.data for f in window]


@pytest.mark.slow
def test_bad_recordings_give_one_line(tmp_path, capsys):
    junk = tmp_path / "junk.tlog"
    junk.write_bytes(b"\x00" * 8 + b"\x42" * 50)
    cut = tmp_path / "cut.tlog"
    blob = (FIXTURES / "synthetic_case5.tlog").read_bytes()
    cut.write_bytes(blob[: len(blob) // 2 + 5])
    for args, code, needle in (
        ([str(junk)], 2, "junk.tlog: byte 0: expected a tlog record"),
        ([str(tmp_path / "x.csv")], 2, "no such file"),
        ([str(cut), "--speed", "max", "--mavlink", "udpout:127.0.0.1:9"], 0,
         "trailing bytes after frame"),
        ([str(cut), "--mavlink", "bogus:1"], 2, "--mavlink bogus:1: expected KIND:HOST:PORT"),
    ):
        res = burnout(capsys, "play", *args)
        assert res.returncode == code, res.stderr
        assert needle in res.stderr
        assert "Traceback" not in res.stderr


@pytest.mark.slow
def test_gyro_log_played_as_highres_imu():
    """An Altus-format gyro log (not MAVLink) played as telemetry: a pymavlink receiver
    (independent decoder) sees rocket heartbeats and one HIGHRES_IMU per sample with a
    full gyro reading, in order, whose xgyro is the log's roll rate (the replay reader's
    cleaned trace: sorted, duplicates dropped, deg/s -> rad/s; float32 on the wire)."""
    from pymavlink.dialects.v20 import common as mavlink2

    from replay.load import load_recording

    path = FIXTURES / "synthetic_case5_altus.csv"
    trace = load_recording(path, "altus")
    gyro = np.column_stack([trace.channels[f"gyro_{a}_rad_s"] for a in "xyz"])
    roll = gyro[~np.isnan(gyro).any(axis=1), 0]  # a sample without a full gyro is not sent
    sock, got, done = _receiver()
    # --speed 20, not max: a max-speed burst overflows the sender's non-blocking socket
    # buffer, and the player counts those sends as not sent (it does not retry).
    res = subprocess.run([sys.executable, "-m", "burnout", "play", str(path), "--format",
                          "altus", "--speed", "20", "--mavlink",
                          f"udpout:127.0.0.1:{sock.getsockname()[1]}"],
                         capture_output=True, text=True, timeout=120)
    time.sleep(0.3)
    done.set()
    sock.close()
    assert res.returncode == 0, res.stderr
    assert " 0 not sent" in res.stderr
    parser = mavlink2.MAVLink(None)
    msgs = [m for _t, d in got for m in (parser.parse_buffer(d) or [])]
    beats = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    imu = [m for m in msgs if m.get_type() == "HIGHRES_IMU"]
    assert beats and all(b.type == mavlink2.MAV_TYPE_ROCKET for b in beats)
    assert len(imu) == len(roll)
    assert np.allclose([m.xgyro for m in imu], roll, rtol=1e-6, atol=1e-6)

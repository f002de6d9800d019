"""The emulator survives its environment: peers that go and come back, signals, a full disk.

References: the run's own plain-UDP samples (what was emitted, by sequence number)
against its MCAP recording (what was recorded); the pacer's statistics for "keeps its
schedule" (every sample released, none skipped, never ahead of its deadline, as
`telemetry.pacing` promises at speed 1). A run whose peer goes and comes back is
stopped, as Ctrl-C stops it, as soon as the test has seen the peer served again: event
driven, it never waits for a fixed scenario length (nor fails when a loaded machine
is slower than one).
"""

from __future__ import annotations

import contextlib
import os
import resource
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as m2
from test_telemetry_mavlink import Gcs, PtySock

from sim.scenario import load_scenario
from telemetry import udp_plain
from telemetry.mcap_reader import read_messages, recover
from telemetry.runner import RunConfig, Runner

ROOT = Path(__file__).resolve().parents[1]


# The scenario length of a run the test stops itself (Background.finish) once it has seen
# what it checks: long enough that no loaded machine reaches the end first; only a hang
# guard, since the test's own waits are bounded.
UNTIL_STOPPED_S = 120.0


class Background:
    """A Runner in a thread."""

    def __init__(self, duration_s: float = UNTIL_STOPPED_S, rate_hz: float = 200.0,
                 **kw) -> None:
        self.rate_hz = rate_hz
        sc = load_scenario("normal").with_overrides(
            {"duration_s": duration_s, "rigid": True, "rate_hz": rate_hz})
        self.runner = Runner(RunConfig(sc, status="off", **kw))
        self.stop = threading.Event()
        self.summary = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        self.summary = self.runner.run(self.stop)

    def join(self, timeout: float = 30.0):
        self.thread.join(timeout)
        assert not self.thread.is_alive(), "run did not end"
        return self.summary

    def finish(self):
        """Stop the run as Ctrl-C does, once the test has seen what it checks, and check
        that it was still running then (it outlived the peer's going and coming back,
        which no exception ended) and that it kept its schedule up to the stop: every
        sample from 0 to the last one released (none skipped) and the last one not
        before its deadline (a lower bound that holds on any machine; how late a loaded
        machine runs is the pacing benchmark's business, not a test's)."""
        assert self.thread.is_alive(), "the run ended before the test stopped it"
        self.stop.set()
        summary = self.join()
        assert summary.interrupted  # by the stop: the run had not reached its end
        t_last_s = self.runner.vehicle.t_s  # the simulated time of the last sample
        assert summary.samples == round(t_last_s * self.rate_hz) + 1  # none skipped
        assert summary.samples > 1
        assert summary.pacer.elapsed_s >= t_last_s - 1.0 / self.rate_hz
        return summary


@pytest.fixture()
def background():
    """Background runs for the test (`background(**RunConfig fields)`), each stopped at
    the end even when the test fails before its `finish`."""
    runs: list[Background] = []

    def start(**kw) -> Background:
        runs.append(Background(**kw))
        return runs[-1]

    yield start
    for run in runs:
        run.stop.set()
    for run in runs:
        run.thread.join(30)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _until(pred, timeout_s: float = 15.0) -> None:
    """Wait for an event the test cannot be told of (a counter moving, a peer noticed
    gone); the time-out only bounds a hang."""
    end = time.monotonic() + timeout_s
    while not pred():
        assert time.monotonic() < end, "the event never came"
        time.sleep(0.02)


@pytest.mark.slow
def test_udp_ground_station_away_then_back(background) -> None:
    port = _free_port()
    run = background(mavlink=(f"udpout:127.0.0.1:{port}",))
    link = run.runner.links[0]
    # Nobody listening: ICMP port unreachable, frames counted as dropped.
    _until(lambda: link.dropped_frames > 10)
    dropped_while_away = link.dropped_frames
    assert dropped_while_away > 0
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", port))  # the ground station comes back
    g = Gcs(rx, None, False)
    g.of("HEARTBEAT")  # the first of each after it is back, however late the machine runs
    g.of("HIGHRES_IMU")
    rx.close()
    run.finish()


@pytest.mark.slow
def test_tcp_client_disconnects_and_reconnects(background) -> None:
    run = background(mavlink=("tcpin:127.0.0.1:0",))
    addr = run.runner.links[0].address
    c1 = socket.create_connection(addr, timeout=5)
    g1 = Gcs(c1, None, True)
    assert g1.of("HEARTBEAT")
    c1.close()  # the ground station goes away
    _until(lambda: not run.runner.links[0].inner.clients)  # and the vehicle noticed
    c2 = socket.create_connection(addr, timeout=5)  # and comes back
    g2 = Gcs(c2, None, True)
    assert g2.of("HIGHRES_IMU")
    assert g2.set_param("DAMPING_SCALE", 1.5).param_value == 1.5  # it answers too
    c2.close()
    run.finish()


@pytest.mark.slow
def test_tcp_server_goes_away_and_the_vehicle_reconnects(background) -> None:
    srv = socket.socket()
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind(("127.0.0.1", 0))
    port = srv.getsockname()[1]
    srv.listen(1)
    srv.settimeout(5)
    run = background(mavlink=(f"tcp:127.0.0.1:{port}",))
    conn, _ = srv.accept()
    assert Gcs(conn, None, True).of("HEARTBEAT")
    conn.close()
    srv.close()  # the ground station's server is gone
    _until(lambda: run.runner.links[0].inner.conn is None)  # the vehicle noticed
    srv2 = socket.socket()
    srv2.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv2.bind(("127.0.0.1", port))
    srv2.listen(1)
    srv2.settimeout(5)
    conn2, _ = srv2.accept()  # the vehicle retries once a second
    assert Gcs(conn2, None, True).of("HIGHRES_IMU")
    conn2.close()
    srv2.close()
    run.finish()
    assert run.runner.links[0].dropped_frames > 0  # counted while away


@pytest.mark.slow
def test_serial_pty_closed_and_reopened(tmp_path, background) -> None:
    """A ground station on a pseudo-terminal goes away; a new one appears at the same path."""
    link_path = tmp_path / "ttyGCS"
    m1, s1 = os.openpty()
    link_path.symlink_to(os.ttyname(s1))
    run = background(mavlink=(f"serial:{link_path}:115200",))
    g1 = Gcs(PtySock(m1), None, True)
    assert g1.of("HEARTBEAT")
    os.close(s1)
    os.close(m1)  # the pseudo-terminal is gone: writes fail, the port is closed
    serial_link = run.runner.links[0].inner
    _until(lambda: serial_link.port is None)
    assert serial_link.port is None and not run.runner.links[0].connected
    m2_, s2 = os.openpty()
    link_path.unlink()
    link_path.symlink_to(os.ttyname(s2))  # the ground station is back at the same path
    g2 = Gcs(PtySock(m2_), None, True)
    assert g2.of("HIGHRES_IMU", timeout=5)
    assert serial_link.reopened == 1
    run.finish()
    os.close(s2)
    os.close(m2_)
    assert serial_link.dropped_frames > 0


# ----- signals: everything emitted is recorded ---------------------------------------

def _cli(tmp_path: Path, *extra: str, preexec=None) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen(
        [sys.executable, "-m", "burnout", "run", "--no-mavlink", *extra],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        start_new_session=True, preexec_fn=preexec,
    )


def _receiver() -> tuple[socket.socket, list[bytes], threading.Event, threading.Thread]:
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(0.1)
    got: list[bytes] = []
    stop = threading.Event()

    def loop() -> None:
        while not stop.is_set():
            with contextlib.suppress(TimeoutError):
                got.append(rx.recv(2048))

    th = threading.Thread(target=loop, daemon=True)
    th.start()
    return rx, got, stop, th


def _emitted_vs_recorded(got: list[bytes], mcap_path: Path) -> tuple[list, list]:
    emitted = [udp_plain.decode(d) for d in got]
    recorded = [m for _, _, m in read_messages(mcap_path, ["/imu/gyro"])]
    return emitted, recorded


def _same_samples(emitted: list, recorded: list) -> None:
    # Each emitted sample (sequence k) is recorded as sample k with the same values
    # (the datagram carries float32 rates: compare at float32).
    by_t = {round(r["t_s"] * 1000): r for r in recorded}
    for s in emitted:
        r = by_t[round(s.t_s * 1000)]
        assert np.float32(r["x_rad_s"]) == np.float32(s.gyro_rad_s[0])
        assert np.float32(r["z_rad_s"]) == np.float32(s.gyro_rad_s[2])


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.slow
def test_signal_records_every_sample_emitted(tmp_path, sig) -> None:
    rx, got, stop, th = _receiver()
    path = tmp_path / "sig.mcap"
    proc = _cli(tmp_path, "--duration", "30", "--mcap", str(path),
                "--udp", f"127.0.0.1:{rx.getsockname()[1]}")
    try:
        end = time.monotonic() + 20
        while len(got) < 1500 and time.monotonic() < end:
            time.sleep(0.05)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
        time.sleep(0.2)
        stop.set()
        th.join(2)
        rx.close()
    assert proc.returncode == 0, err.decode()
    assert b"interrupted" in err
    emitted, recorded = _emitted_vs_recorded(got, path)
    assert len(emitted) >= 1500
    # Every sample emitted is in the finished file, and nothing else: the recording
    # holds exactly samples 0..N-1 and the last one emitted is the last one recorded.
    seqs = [s.seq for s in emitted]
    assert len(recorded) == max(seqs) + 1
    assert [round(r["t_s"] * 1000) for r in recorded] == list(range(len(recorded)))
    _same_samples(emitted, recorded)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.slow
def test_signal_during_start_up_ends_cleanly_with_a_valid_recording(tmp_path, sig) -> None:
    """Ctrl-C or SIGTERM while the run is still starting (its first heartbeat is out, the
    model is being built): handled from the program's first line, so the process ends
    by itself (no default handler: 143 or a traceback) and the MCAP file is complete."""
    from telemetry.mcap_reader import read_summary

    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.bind(("127.0.0.1", 0))
    rx.settimeout(20)
    path = tmp_path / "early.mcap"
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [sys.executable, "-m", "burnout", "run", "--duration", "30", "--mcap", str(path),
         "--mavlink", f"udpout:127.0.0.1:{rx.getsockname()[1]}"],
        cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        first = rx.recv(65536)  # the boot heartbeat: sent before the model is built
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
        rx.close()
    assert first[0] == 0xFD and first[7] == 0  # HEARTBEAT
    text = err.decode()
    assert proc.returncode in (0, 130), text
    assert "Traceback" not in text
    if path.exists():  # the signal came once the recording was open: it is finished
        summary = read_summary(path)
        assert summary is not None
    else:  # before it opened: nothing written
        assert "interrupted" in text


@pytest.mark.slow
def test_kill9_everything_up_to_the_last_chunk_is_recoverable(tmp_path) -> None:
    rx, got, stop, th = _receiver()
    path = tmp_path / "k9.mcap"
    proc = _cli(tmp_path, "--duration", "30", "--mcap", str(path),
                "--udp", f"127.0.0.1:{rx.getsockname()[1]}")
    try:
        end = time.monotonic() + 20
        while len(got) < 2500 and time.monotonic() < end:
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate(timeout=10)
    finally:
        proc.kill()
        stop.set()
        th.join(2)
        rx.close()
    r = recover(path)
    emitted, recorded = _emitted_vs_recorded(got, r.path)
    # The documented bound: at most one flush interval (0.5 s) plus a queue's worth lost.
    assert len(recorded) >= len(emitted) - 1000
    assert [round(x["t_s"] * 1000) for x in recorded] == list(range(len(recorded)))
    _same_samples([s for s in emitted if s.seq < len(recorded)], recorded)


def _limit_file_size() -> None:
    # Python ignores SIGXFSZ, so a write past the limit fails with EFBIG ("File too
    # large"), as a write to a full disk fails with ENOSPC.
    resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))


@pytest.mark.slow
def test_full_disk_stops_recording_with_a_message_and_emission_goes_on(tmp_path) -> None:
    rx, got, stop, th = _receiver()
    path = tmp_path / "full.mcap"
    proc = _cli(tmp_path, "--duration", "6", "--speed", "2", "--mcap", str(path),
                "--udp", f"127.0.0.1:{rx.getsockname()[1]}", preexec=_limit_file_size)
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
        time.sleep(0.2)
        stop.set()
        th.join(2)
        rx.close()
    text = err.decode()
    assert proc.returncode == 0, text
    lines = [ln for ln in text.splitlines() if "MCAP recording stopped" in ln]
    assert len(lines) == 1 and "File too large" in lines[0], text
    assert "mcap-recovery" in lines[0]
    # Emission went on to the end: every sample of the 6 s went out.
    assert len(got) == 6001
    assert path.stat().st_size <= 300_000
    r = recover(path)
    recorded = [m for _, _, m in read_messages(r.path, ["/imu/gyro"])]
    assert 0 < len(recorded) < 6001
    assert [round(x["t_s"] * 1000) for x in recorded] == list(range(len(recorded)))


@pytest.mark.slow
def test_fault_free_run_loses_no_mavlink_frames_to_the_wrapper(tmp_path) -> None:
    """Without faults the FaultyLink is a pass-through: what is recorded went out."""
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
    rx.bind(("127.0.0.1", 0))
    sc = load_scenario("normal").with_overrides({"duration_s": 1.0, "rigid": True})
    path = tmp_path / "clean.mcap"
    Runner(RunConfig(sc, speed=2.0, mavlink=(f"udpout:127.0.0.1:{rx.getsockname()[1]}",),
                     mcap=str(path), status="off")).run()
    got = Gcs(rx, None, False).collect(0.3)
    rx.close()
    recorded = read_messages(path, ["/mavlink/frames"])
    assert len(got) == len(recorded) > 100
    assert not read_messages(path, ["/link/faults"])
    assert m2.MAVLINK_MSG_ID_HEARTBEAT in {m["msgid"] for _, _, m in recorded}


@pytest.mark.slow
def test_udpin_ground_station_restarted_on_a_new_port(monkeypatch, background) -> None:
    """The first peer keeps the link while it talks; silent for the timeout, a new one
    (the same ground station restarted, on another port) takes over."""
    from telemetry.links import UdpInLink

    monkeypatch.setattr(UdpInLink, "PEER_TIMEOUT_S", 1.5)
    run = background(mavlink=("udpin:127.0.0.1:0",))
    addr = run.runner.links[0].address
    hb = m2.MAVLink(None, srcSystem=255, srcComponent=190)
    beat = hb.heartbeat_encode(m2.MAV_TYPE_GCS, m2.MAV_AUTOPILOT_INVALID, 0, 0, 0).pack(hb)
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    a.bind(("127.0.0.1", 0))
    a.sendto(beat, addr)
    assert Gcs(a, addr, False).of("HEARTBEAT")
    b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b.bind(("127.0.0.1", 0))
    a.sendto(beat, addr)  # the first is live (its heartbeat just now) ...
    b.sendto(beat, addr)  # ... so a second station is ignored
    assert Gcs(b, addr, False).collect(0.3) == []
    a.close()  # the first goes away ...
    inner = run.runner.links[0].inner
    # ... and stays silent for the link's timeout (the link's own clock decides).
    _until(lambda: inner._clock() - inner._peer_seen > UdpInLink.PEER_TIMEOUT_S)
    b.sendto(beat, addr)  # ... and after its timeout the new one is answered
    assert Gcs(b, addr, False).of("HIGHRES_IMU")
    b.close()
    run.finish()
    assert run.runner.links[0].peer_changes == 1

"""`burnout run` from the command line: the default path, --speed max, bad input."""

from __future__ import annotations

import contextlib
import os
import re
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from helpers.cli import burnout
from pymavlink.dialects.v20 import common as m2

from burnout.cli import main
from telemetry.mcap_reader import read_messages, read_summary

ROOT = Path(__file__).resolve().parents[1]


def _burnout(args: list[str], cwd: Path, timeout: float = 30) -> subprocess.CompletedProcess:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "burnout", *args], cwd=cwd, env=env,
                          capture_output=True, timeout=timeout)


@pytest.mark.slow
def test_default_run_sends_mavlink_records_and_summarises(tmp_path):
    rx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        rx.bind(("127.0.0.1", 14550))  # the default endpoint, if this machine has it free
        extra: list[str] = []
    except OSError:
        rx.bind(("127.0.0.1", 0))
        extra = ["--mavlink", f"udpout:127.0.0.1:{rx.getsockname()[1]}"]
    rx.settimeout(0.1)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen([sys.executable, "-m", "burnout", "run", "--duration", "0.5", *extra],
                            cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    frames = []
    end = time.monotonic() + 20
    drain_until = None
    while time.monotonic() < end:
        with contextlib.suppress(TimeoutError):
            frames.append(rx.recvfrom(65536)[0])
        if drain_until is None and proc.poll() is not None:
            drain_until = time.monotonic() + 0.3  # what is still in the socket buffer
        if drain_until is not None and time.monotonic() > drain_until:
            break
    _out, err = proc.communicate(timeout=10)
    rx.close()
    assert proc.returncode == 0, err.decode()
    msgs = [m for f in frames for m in m2.MAVLink(None).parse_buffer(f) or []]
    hb = [m for m in msgs if m.get_type() == "HEARTBEAT"]
    assert hb and hb[0].type == m2.MAV_TYPE_ROCKET
    assert {"ATTITUDE", "HIGHRES_IMU"} <= {m.get_type() for m in msgs}
    # a recording under runs/, named by date and scenario, finalised
    files = list((tmp_path / "runs").glob("*-normal.mcap"))
    assert len(files) == 1 and re.match(r"\d{8}-\d{6}-normal\.mcap", files[0].name)
    assert len(read_messages(files[0], ["/truth"])) == 501
    assert read_summary(files[0])["metadata"]["run"]["speed"] == "1.0"
    # not a tty: plain summary lines, no carriage-return status line
    text = err.decode()
    assert "\r" not in text and "done: 501 samples" in text and "late" in text


@pytest.mark.slow
def test_speed_max_runs_faster_than_real_time(tmp_path):
    # 30 s of flight at 100 Hz: the same 3001 samples as 3 s at 1 kHz, about 0.5 s of
    # work unpaced. A paced run cannot beat the wall clock, so finishing in half the
    # simulated time shows the run was not paced, with a 30-fold margin for a loaded host
    # (not a speed target: those live in benchmarks/).
    r = _burnout(["run", "--duration", "30", "--rate", "100", "--speed", "max",
                  "--no-mavlink", "--mcap", "max.mcap"], tmp_path)
    assert r.returncode == 0, r.stderr.decode()
    wall = float(re.search(rb"simulated 30\.000 s in ([0-9.]+) s wall", r.stderr).group(1))
    assert wall < 15.0
    assert b"0 late" in r.stderr
    assert len(read_messages(tmp_path / "max.mcap", ["/truth"])) == 3001


@pytest.mark.slow
def test_sensor_preset_and_seed_recorded(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # in process: the real process is the tests above
    r = burnout(capsys, "run", "--duration", "0.2", "--speed", "max", "--no-mavlink", "--mcap",
                "s.mcap", "--sensors", "mems-typical", "--seed", "7")
    assert r.returncode == 0, r.stderr
    meta = read_summary(tmp_path / "s.mcap")["metadata"]
    assert (meta["sensors"]["preset"], meta["sensors"]["seed"]) == ("mems-typical", "7")
    assert '"seed": 7' in meta["scenario"]["json"]


@pytest.mark.parametrize(
    ("args", "flag"),
    [
        (["--mavlink", "udp:1.2.3.4"], "--mavlink"),
        (["--mavlink", "udpout:127.0.0.1:notaport"], "--mavlink"),
        (["--udp", "127.0.0.1"], "--udp"),
        (["--speed", "0"], "--speed"),
        (["--sensors", "no-such-preset"], "--sensors"),
        (["--stream", "NOPE=3"], "--stream"),
        (["--set", "nosuchfield=1"], "--set"),
        (["--set", "link_faults=loss=3"], "--set"),  # link faults, read by telemetry
        (["--sysid", "0"], "--sysid"),
        (["--signing-key", "short.key"], "--signing-key"),
        (["--mavlink-version", "1", "--signing-key", "good.key"], "--signing-key"),
        (["--faults", "loss=1.5"], "--faults"),
        (["--faults", "udpout:127.0.0.1:9@loss=0.1"], "--faults"),
        (["--faults", "latency=soon"], "--faults"),
    ],
)
def test_bad_input_is_one_line_exit_2(tmp_path, monkeypatch, capsys, args, flag):
    (tmp_path / "short.key").write_bytes(b"x" * 5)
    (tmp_path / "good.key").write_bytes(b"k" * 32)
    monkeypatch.chdir(tmp_path)
    try:
        code = main(["run", "--duration", "0.1", *args])  # a recording would be made
    except SystemExit as exc:  # argparse-level errors exit from the parser
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and flag in err and "error" in err
    assert not (tmp_path / "runs").exists()



def test_link_faults_of_a_scenario_file_through_the_commands(tmp_path, monkeypatch, capsys):
    """A scenario file's `link_faults` key is the wire's: `burnout run` reads it (a bad
    value is one line naming the file and the field), and the commands that do not use
    it read the rest of the file as before."""
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "lossy.toml"
    bad.write_text('format = "burnout-scenario/1"\nrigid = true\nlink_faults = "loss=3"\n',
                   encoding="utf-8")
    assert main(["run", str(bad), "--duration", "0.1", "--no-mcap"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert f"{bad}: field 'link_faults': 'loss=3': expected a probability in [0, 1]" in err
    assert not (tmp_path / "runs").exists()
    assert main(["simulate", str(bad), "--duration", "0.05", "--out", "s.csv"]) == 0
    assert (tmp_path / "s.csv").read_text().count("\n") > 40  # 1 kHz for 0.05 s

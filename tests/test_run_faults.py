"""Link faults in a whole run: what a ground station receives is what the recording says.

The reference for every check is the MCAP file of the same run: /mavlink/frames holds
each frame as the vehicle sent it, /link/faults each fault injected. A ground station
double (a plain loopback UDP socket, pymavlink's parser) must receive exactly the sent
frames minus the lost ones plus the duplicates, with the corrupted ones failing its CRC.
"""

from __future__ import annotations

import base64
import dataclasses
import socket
import threading
import time
from collections import Counter

import pytest
from pymavlink.dialects.v20 import common as m2
from test_telemetry_mavlink import Gcs

from sim.errors import InputError
from sim.scenario import load_scenario
from telemetry.faults import parse_fault_option
from telemetry.mcap_reader import read_messages
from telemetry.runner import RunConfig, Runner
from tests.helpers.udp_sinks import UdpSinks

LOST = {"loss", "burst", "outage", "bandwidth", "overflow"}


def _run(tmp_path, faults: list[str], n_sinks: int = 1, duration_s: float = 3.0,
         seed: int = 0, name: str = "run.mcap", rate_hz: float = 500.0):
    sc = load_scenario("normal").with_overrides(
        {"duration_s": duration_s, "rate_hz": rate_hz, "rigid": True, "seed": seed})
    path = tmp_path / name
    with UdpSinks(n_sinks) as sinks:
        urls = sinks.urls
        opts = tuple(parse_fault_option(f.replace("URL0", urls[0])) for f in faults)
        # Real time at 4x: the receivers keep up (at 'max' the loopback buffer could
        # overflow, which would be a loss we did not inject).
        summary = Runner(RunConfig(sc, speed=4.0, mavlink=urls, mcap=str(path), faults=opts,
                                   status="off")).run()
    got = sinks.got
    return summary, path, urls, got


def _recorded(path):
    msgs = read_messages(path, ["/mavlink/frames", "/link/faults"])
    frames = [base64.b64decode(m["data"]) for topic, _, m in msgs if topic == "/mavlink/frames"]
    faults = [m for topic, _, m in msgs if topic == "/link/faults"]
    return frames, faults


def _accepted(datagrams: list[bytes]) -> list[bytes]:
    """Frames a pymavlink receiver accepts (CRC good, known message), as bytes."""
    out = []
    for d in datagrams:
        rx = m2.MAVLink(None)
        rx.robust_parsing = True
        out += [bytes(m.get_msgbuf()) for m in (rx.parse_buffer(d) or [])
                if m.get_type() != "BAD_DATA" and not m.get_type().startswith("UNKNOWN")]
    return out


@pytest.mark.slow
def test_ground_station_sees_sent_minus_lost_plus_duplicates(tmp_path) -> None:
    spec = "loss=0.1,burst=0.05:4,dup=0.05,reorder=0.05:3,latency=20ms,jitter=5ms,ber=2e-4"
    summary, path, _, got = _run(tmp_path, [spec])
    frames, faults = _recorded(path)
    assert len(frames) > 500
    lost = {f["frame"] for f in faults if f["kind"] in LOST}
    dups = Counter(f["frame"] for f in faults if f["kind"] == "duplicate")
    corrupt = {f["frame"] for f in faults if f["kind"] == "corrupt"}
    assert lost and dups and corrupt  # every fault kind of the spec happened
    # Frame i on the link is the i-th frame the vehicle sent (one endpoint).
    expected = Counter()
    for i, f in enumerate(frames):
        if i not in lost and i not in corrupt:
            expected[bytes(f)] += 1 + dups[i]
    received = Counter(bytes(f) for f in _accepted(got[0]))
    assert received == expected
    # Every datagram that arrived is one delivered frame (corrupted ones included).
    assert len(got[0]) == sum(1 + dups[i] for i in range(len(frames)) if i not in lost)
    # Loss fraction near the spec: 10 % independent + 5 % in bursts.
    frac = len(lost) / len(frames)
    assert 0.08 < frac < 0.22
    kinds = next(iter(summary.faults.values()))
    assert kinds["loss"] == sum(f["kind"] == "loss" for f in faults)


@pytest.mark.slow
def test_same_seed_same_faults_in_the_recording(tmp_path) -> None:
    spec = "loss=0.2,dup=0.05,reorder=0.05"
    a = _recorded(_run(tmp_path, [spec], name="a.mcap", duration_s=2.0)[1])[1]
    b = _recorded(_run(tmp_path, [spec], name="b.mcap", duration_s=2.0)[1])[1]
    c = _recorded(_run(tmp_path, [spec], name="c.mcap", duration_s=2.0, seed=1)[1])[1]
    key = [(f["kind"], f["frame"], f["seq"], f["msgid"]) for f in a]
    assert key == [(f["kind"], f["frame"], f["seq"], f["msgid"]) for f in b]
    assert key != [(f["kind"], f["frame"], f["seq"], f["msgid"]) for f in c]


@pytest.mark.slow
def test_faults_apply_to_one_endpoint_only(tmp_path) -> None:
    summary, path, urls, got = _run(tmp_path, ["URL0@loss=0.5,outage=1-1.5"], n_sinks=2,
                                    duration_s=2.0)
    frames, faults = _recorded(path)
    assert {f["endpoint"] for f in faults} == {urls[0]}
    assert Counter(_accepted(got[1])) == Counter(bytes(f) for f in frames)  # untouched
    assert len(got[0]) < 0.6 * len(frames)
    # Nothing sent during the outage reached the faulty endpoint.
    lost = {f["frame"] for f in faults}
    t_of = {i: m["t_s"] for i, (_, _, m) in enumerate(
        x for x in read_messages(path, ["/mavlink/frames"]))}
    assert all(i in lost for i, t in t_of.items() if 1.0 <= t < 1.5)
    meta_faults = summary.faults[urls[0]]
    assert meta_faults["outage"] > 0


def _scenario_file(tmp_path, name: str, link_faults: str) -> str:
    path = tmp_path / name
    path.write_text('format = "burnout-scenario/1"\nduration_s = 0.5\nrigid = true\n'
                    f"link_faults = {link_faults!r}\n", encoding="utf-8")
    return str(path)


def test_fault_spec_in_the_scenario_file_and_its_errors(tmp_path) -> None:
    sink = UdpSinks(1)  # a bound port: what arrives is not read
    url = sink.urls[0]
    good = _scenario_file(tmp_path, "lossy.toml", "loss=1")
    cfg = RunConfig.from_scenario_file(good, speed=None, mavlink=(url,), status="off")
    assert not hasattr(cfg.scenario, "link_faults")  # the wire's, not the simulator's
    s = Runner(cfg).run()
    assert s.frames and s.faults[url]["loss"] == sum(s.frames.values())
    # The file's key is read by telemetry, which names the file and the field.
    bad = _scenario_file(tmp_path, "flight.toml", "loss=3")
    with pytest.raises(InputError, match=r"flight\.toml: field 'link_faults': 'loss=3': "
                                         r"expected a probability") as err:
        RunConfig.from_scenario_file(bad, speed=None, mavlink=(url,), status="off")
    assert (err.value.field, err.value.origin.endswith("flight.toml")) == ("link_faults", True)
    # An endpoint the file names that the run does not have: the file and field again.
    elsewhere = _scenario_file(tmp_path, "elsewhere.toml", "udpout:127.0.0.1:1@loss=0.1")
    with pytest.raises(InputError, match=r"elsewhere\.toml: field 'link_faults': .*"
                                         r"no such endpoint among the links"):
        Runner(RunConfig.from_scenario_file(elsewhere, speed=None, mavlink=(url,),
                                            status="off"))
    with pytest.raises(InputError, match=r"^faults: .*no such endpoint among the links"):
        Runner(RunConfig(cfg.scenario, speed=None, mavlink=(url,), status="off",
                         faults=(parse_fault_option("udpout:127.0.0.1:1@loss=0.1"),)))
    sink.close()


def test_link_faults_key_is_left_to_telemetry(tmp_path) -> None:
    """sim reads the file without the key (its Scenario has no wire field); a key nobody
    claims is still an unknown field."""
    from sim.scenario import Scenario, read_scenario_file
    from telemetry.fault_spec import SCENARIO_KEYS

    path = _scenario_file(tmp_path, "f.toml", "loss=0.2; udpout:127.0.0.1:9@dup=0.1")
    assert "link_faults" not in {f.name for f in dataclasses.fields(Scenario)}
    doc = read_scenario_file(path, claim=SCENARIO_KEYS)
    assert doc.claimed == {"link_faults": "loss=0.2; udpout:127.0.0.1:9@dup=0.1"}
    assert doc.scenario == Scenario(duration_s=0.5, rigid=True)
    with pytest.raises(InputError, match=r"f\.toml: unknown scenario field 'link_faults'"):
        load_scenario(path)
    # The CLI's other commands read the same file (simulate, sweep, replay --scenario).
    assert load_scenario(path, claim=SCENARIO_KEYS) == doc.scenario


@pytest.mark.slow
def test_fault_parameters_over_mavlink(tmp_path) -> None:
    """A ground station switches faults on and off at run time with PARAM_SET."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    sc = load_scenario("normal").with_overrides({"duration_s": 30.0, "rigid": True,
                                                 "rate_hz": 200.0})
    runner = Runner(RunConfig(sc, mavlink=(f"udpout:127.0.0.1:{s.getsockname()[1]}",),
                              mcap=str(tmp_path / "p.mcap"), status="off"))
    stop = threading.Event()
    th = threading.Thread(target=runner.run, args=(stop,), daemon=True)
    th.start()
    g = Gcs(s, None, False)
    try:
        g.of("HEARTBEAT")
        params = g.param_list()
        assert params["FLT_LOSS"] == 0.0 and "FLT_LATENCY_MS" in params
        m = g.set_param("FLT_LATENCY_MS", 100.0)
        assert m.param_value == pytest.approx(100.0)
        g.send(g.mav.param_set_encode(1, 1, b"FLT_OUTAGE", 1.0, m2.MAV_PARAM_TYPE_REAL32))
        g.collect(0.3)  # what was on its way before the switch (100 ms latency)
        assert g.collect(0.5) == []  # the radio is down: nothing at all arrives
        # Uplink down too: this PARAM_SET never reaches the vehicle.
        g.send(g.mav.param_set_encode(1, 1, b"FLT_LOSS", 0.5, m2.MAV_PARAM_TYPE_REAL32))
        time.sleep(0.2)
        assert runner.links[0].faults.loss == 0.0
        runner.links[0].set_param("FLT_OUTAGE", 0.0)  # the test's own hand on the switch
        assert g.of("HEARTBEAT", timeout=3)
        assert g.set_param("FLT_LATENCY_MS", 0.0).param_value == 0.0
    finally:
        stop.set()
        th.join(10)
        g.close()
    kinds = Counter(m["kind"] for _, _, m in read_messages(tmp_path / "p.mcap", ["/link/faults"]))
    assert kinds["delay"] > 0 and kinds["outage"] > 0 and kinds["uplink-outage"] >= 1

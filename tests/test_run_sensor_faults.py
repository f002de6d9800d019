"""Sensor faults on the wire: MAVLink, plain UDP and the MCAP say what the fault says.

Reference: the same run without faults (same seed). Outside the fault windows every
message must be identical to it; inside, the documented representation
(docs/faults-sensors.md): a stuck value, NaN, HIGHRES_IMU fields_updated bits cleared for
a dropout, SCALED_IMU skipped (int16 cannot say "missing"), UDP dropout flags.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as m2

from sim.errors import InputError
from sim.scenario import load_scenario
from telemetry import udp_plain
from telemetry.mcap_reader import read_messages
from telemetry.runner import RunConfig, Runner
from tests.helpers.udp_sinks import UdpSinks

SPEC = "gyro.z:stuck=0.1@0.5-1.0; gyro:dropout@1.5-1.7; accel:nan@2-2.1"


def _run(tmp_path, sensor_faults: str, name: str):
    sc = load_scenario("normal").with_overrides({"duration_s": 2.5, "rate_hz": 500.0,
                                                 "rigid": True})
    path = tmp_path / name
    with UdpSinks(2) as sinks:
        Runner(RunConfig(sc, speed=4.0, mavlink=sinks.urls[:1],
                         udp=f"127.0.0.1:{sinks.ports[1]}", mcap=str(path),
                         sensors="mems-typical", sensor_faults=sensor_faults,
                         stream_rates=(("HIGHRES_IMU", 500.0), ("SCALED_IMU", 500.0)),
                         status="off")).run()
    mav_got, udp_got = sinks.got
    rx = m2.MAVLink(None)
    msgs = [m for d in mav_got for m in (rx.parse_buffer(d) or [])]
    imu = {m.time_usec: m for m in msgs if m.get_type() == "HIGHRES_IMU"}
    scaled = {m.time_boot_ms: m for m in msgs if m.get_type() == "SCALED_IMU"}
    udp = {round(s.t_s * 500): s for s in map(udp_plain.decode, udp_got)}
    gyro = {round(m["t_s"] * 500): m for _, _, m in read_messages(path, ["/imu/gyro"])}
    return imu, scaled, udp, gyro, path, msgs


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("sf")
    return _run(tmp, SPEC, "faulted.mcap"), _run(tmp, "", "clean.mcap")


def _window(t_s: float) -> str | None:
    for lo, hi, what in ((0.5, 1.0, "stuck"), (1.5, 1.7, "dropout"), (2.0, 2.1, "nan")):
        if lo - 1e-9 <= t_s < hi - 1e-9:
            return what
    return None


@pytest.mark.slow
def test_highres_imu_and_scaled_imu(runs) -> None:
    (imu, scaled, *_), (imu0, scaled0, *_) = runs
    assert len(imu) == len(imu0) > 1000
    for us, m in imu.items():
        ref = imu0[us]
        w = _window(us / 1e6)
        if w is None:
            # The same message; the frames differ in their sequence numbers (the faulted
            # run also sends STATUSTEXT as its fault windows open and close).
            assert m.get_payload() == ref.get_payload()
        elif w == "stuck":
            assert m.zgyro == np.float32(0.1) and m.xgyro == ref.xgyro
        elif w == "dropout":
            assert m.fields_updated == 0x07  # accelerometer bits only
            assert (m.xgyro, m.ygyro, m.zgyro) == (0.0, 0.0, 0.0) and m.xacc == ref.xacc
        else:
            assert math.isnan(m.xacc) and m.fields_updated == 0x3F and m.xgyro == ref.xgyro
    for ms in scaled0:
        w = _window(ms / 1e3)
        if w in ("dropout", "nan"):
            assert ms not in scaled  # cannot be represented: skipped
        else:
            assert ms in scaled


@pytest.mark.slow
def test_plain_udp_flags_and_values(runs) -> None:
    (_, _, udp, *_), (_, _, udp0, *_) = runs
    assert len(udp) == len(udp0) == 1251
    for k, s in udp.items():
        w = _window(k / 500)
        if w == "dropout":
            assert s.flags & udp_plain.FLAG_GYRO_DROPOUT and math.isnan(s.gyro_rad_s[0])
        else:
            assert not s.flags & udp_plain.FLAG_GYRO_DROPOUT
        if w is None:
            assert s.gyro_rad_s == udp0[k].gyro_rad_s and s.accel_m_s2 == udp0[k].accel_m_s2


def test_mcap_records_the_faulted_readings_and_the_spec(runs) -> None:
    (_, _, _, gyro, path, _), (_, _, _, gyro0, *_) = runs
    for k, g in gyro.items():
        w = _window(k / 500)
        if w is None:
            assert g == gyro0[k]
        elif w == "stuck":
            assert g["z_rad_s"] == 0.1
        elif w == "dropout":
            assert g["x_rad_s"] is None  # NaN is written as null
    from telemetry.mcap_reader import read_summary

    meta = read_summary(path)["metadata"]["sensors"]
    assert meta["faults"] == SPEC


def test_statustext_announces_each_window_as_it_opens_and_closes(runs) -> None:
    """The windows of SPEC, in order: a STATUSTEXT "sensor fault on" just before the
    first sample inside each window, "off" just before the first sample after it (the
    reference is the spec's own times, at 500 Hz); none in the run without faults."""
    (*_, msgs), (*_, msgs0) = runs

    def announcements(ms: list) -> list[tuple[str, int]]:
        out, pending = [], []
        for m in ms:
            if m.get_type() == "STATUSTEXT" and m.text.startswith("sensor fault"):
                pending.append(m.text.split(":")[0].removeprefix("sensor fault "))
            elif m.get_type() == "HIGHRES_IMU":
                out += [(kind, round(m.time_usec / 1e3)) for kind in pending]
                pending = []
        return out

    assert announcements(msgs) == [("on", 500), ("off", 1000), ("on", 1500), ("off", 1700),
                                   ("on", 2000), ("off", 2100)]
    assert announcements(msgs0) == []


@pytest.mark.slow
def test_bad_sensor_fault_spec_names_its_origin() -> None:
    """The library names the RunConfig field; the command line's table maps it to the flag."""
    from burnout.cli import FLAG_OF_ARGUMENT

    sc = load_scenario("normal")
    with pytest.raises(InputError, match=r"^sensor_faults: item 'gyro\.q:nan@1-2'") as info:
        Runner(RunConfig(sc, speed=None, mavlink=(), status="off",
                         sensor_faults="gyro.q:nan@1-2"))
    assert str(info.value.renamed(FLAG_OF_ARGUMENT)).startswith(
        "--sensor-faults: item 'gyro.q:nan@1-2'")

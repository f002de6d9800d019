"""The whole flight on the wire (issue 14, items 3-4 for `burnout run`).

The flight: the packaged `flight` scenario (two-stage nitehawk9) with the thrust scaled
to 0.4, so that the apogee (about 23.6 km at 78.8 s) stays below the MS5611's 10 mbar
floor (about 31 km, docs/flight.md) and a flight computer can see it in the pressure;
90 s at 50 Hz. The reference for every check is the trajectory itself
(`sim.flight.simulate_flight`, checked against RocketPy in tests/test_trajectory_rocketpy.py),
never the wire's encoding of it.

- MAVProxy, as the ground station, prints the flight-phase STATUSTEXTs in order and its
  GLOBAL_POSITION_INT state is the trajectory's position at that message's time.
- A flight-computer double (a pymavlink station on a TCP link, so that a run as fast as
  possible loses nothing) detects liftoff, burnout and apogee
  from HIGHRES_IMU and SCALED_PRESSURE alone, within one sample period plus the sensor's
  lag of the trajectory's moments; the barometer agrees with the trajectory's pressure
  within the preset's noise.

Synchronisation is by events and counts (a STATUSTEXT, a GCS heartbeat); time-outs only
bound a hung process.
"""

from __future__ import annotations

import base64
import itertools
import json
import math
import queue
import re
import socket
import struct
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as m2

from sim.atmosphere import pressure_altitude_m
from sim.flight import simulate_flight
from sim.scenario import load_scenario
from sim.sensors.barometer import BarometerSpec
from sim.vehicle import load_vehicle
from telemetry.mavlink_flight import FIELD_BARO, FIELD_DIFF_PRESS, FIELD_MAG
from telemetry.mcap_reader import read_messages
from telemetry.runner import RunConfig, Runner
from tests.helpers.tcp_station import run_to_tcp_station
from tests.test_mavlink_conformance import MAVPROXY, TIMEOUT_S, MavProxy, _free_udp_port

G0 = 9.80665
RATE_HZ = 50.0
OVERRIDES = {"thrust_scale": 0.4, "duration_s": 90.0, "rate_hz": RATE_HZ}
OFF = ("ATTITUDE", "ATTITUDE_QUATERNION", "SCALED_IMU", "SYSTEM_TIME", "SYS_STATUS",
       "EXTENDED_SYS_STATE")


def _scenario():
    return load_scenario("flight").with_overrides(OVERRIDES)


@pytest.fixture(scope="module")
def truth():
    sc = _scenario()
    return simulate_flight(sc, load_vehicle(sc.vehicle))


@pytest.fixture(scope="module")
def fc_msgs():
    """The flight, as fast as possible, to a pymavlink station on a TCP link (the
    kernel buffers what the station has not read yet: nothing is lost); every message
    it got. The run starts once the station's heartbeat has arrived."""
    rates = (*tuple((n, 0.0) for n in OFF), ("HIGHRES_IMU", RATE_HZ), ("SCALED_PRESSURE", RATE_HZ))
    summary, msgs = run_to_tcp_station(_scenario(), rates, TIMEOUT_S)
    seqs = [m.get_seq() for m in msgs if m.get_srcSystem() == 1]
    gaps = sum((b - a - 1) % 256 for a, b in itertools.pairwise(seqs))
    assert gaps == 0, f"{gaps} frames lost on loopback: the detections would be unfair"
    assert summary.samples == round(OVERRIDES["duration_s"] * RATE_HZ) + 1
    return msgs


def _dense(truth, t0: float, t1: float, dt: float = 1e-3):
    t = np.arange(t0, t1, dt)
    return t, truth.trajectory.sample(t)


@pytest.mark.slow
def test_a_flight_computer_detects_liftoff_burnout_and_apogee(truth, fc_msgs):
    msgs = fc_msgs
    period = 1.0 / RATE_HZ
    imu = [m for m in msgs if m.get_type() == "HIGHRES_IMU"]
    baro = [m for m in msgs if m.get_type() == "SCALED_PRESSURE"]
    assert len(imu) == len(baro) == round(OVERRIDES["duration_s"] * RATE_HZ) + 1
    t_imu = np.array([m.time_usec * 1e-6 for m in imu])
    ax = np.array([m.xacc for m in imu])

    # Liftoff: the axial specific force leaves the pad's 1 g (ideal IMU: no lag).
    i_lift = int(np.argmax(ax > 1.5 * G0))
    t_lift = truth.trajectory.event_time("liftoff")
    assert t_lift <= t_imu[i_lift] <= t_lift + period, (t_imu[i_lift], t_lift)

    # Burnout as a flight computer sees it: after the last ignition the axial specific
    # force turns negative (drag only). Truth: where the trajectory's thrust falls below
    # its drag, on a 1 ms grid.
    t_ign = max(e.t_s for e in truth.trajectory.events if e.name == "ignition")
    after = t_imu > t_ign + 0.5
    i_bo = int(np.argmax(after & (ax < 0.0)))
    t, tr = _dense(truth, t_ign + 0.5, t_ign + 30.0)
    t_bo = float(t[np.argmax(tr.thrust_n < tr.drag_n)])
    assert t_bo <= t_imu[i_bo] <= t_bo + period, (t_imu[i_bo], t_bo)

    # Apogee: the vertex of a parabola fitted to the pressure altitude over +-5 s around
    # the lowest pressure. The barometer's vent lag delays it by lag_s.
    spec = BarometerSpec.from_preset("ms5611")
    tb = np.array([m.time_boot_ms * 1e-3 for m in baro])
    p = np.array([m.press_abs * 100.0 for m in baro])
    assert p.min() > spec.range_min_pa  # the apogee is below the sensor's floor
    i_min = int(np.argmin(p))
    win = np.abs(tb - tb[i_min]) <= 5.0
    a2, a1, _ = np.polyfit(tb[win] - tb[i_min], pressure_altitude_m(p[win]), 2)
    t_apogee_seen = tb[i_min] - a1 / (2 * a2)
    t_apogee = truth.trajectory.event_time("apogee")
    assert abs(t_apogee_seen - t_apogee) <= period + spec.lag_s, (t_apogee_seen, t_apogee)


@pytest.mark.slow
def test_the_barometer_agrees_with_the_trajectory_within_its_noise(truth, fc_msgs):
    msgs = fc_msgs
    spec = BarometerSpec.from_preset("ms5611")
    baro = [m for m in msgs if m.get_type() == "SCALED_PRESSURE"]
    tb = np.array([m.time_boot_ms * 1e-3 for m in baro])
    p = np.array([m.press_abs * 100.0 for m in baro])
    # Where the vehicle is still (the pad) or nearly (within 1 s of apogee, |v_up| < 10
    # m/s), the vent lag moves the reading by under 0.3 Pa: the rest is the noise,
    # white (noise_pa RMS) plus the counts' rounding (resolution / sqrt(12)).
    t_ap = truth.trajectory.event_time("apogee")
    sigma = math.hypot(spec.noise_pa, spec.resolution_pa / math.sqrt(12))
    for name, sel in (("pad", tb < truth.trajectory.event_time("liftoff") - 0.2),
                      ("apogee", np.abs(tb - t_ap) <= 1.0)):
        ref = truth.trajectory.sample(tb[sel]).pressure_pa
        r = p[sel] - ref
        n = r.size
        assert n >= 50, name
        # Mean: 4 standard errors plus the lag's bound; spread: within 30 % of sigma.
        assert abs(r.mean()) < 4 * sigma / math.sqrt(n) + 0.3, (name, r.mean(), sigma)
        assert 0.7 * sigma < r.std() < 1.3 * sigma, (name, r.std(), sigma)


@pytest.mark.slow
def test_hil_sensor_carries_the_barometer_as_px4_reads_it(truth, tmp_path):
    """PX4 (SimulatorMavlink.cpp) takes the barometer from HIL_SENSOR only when bits 9,
    11 and 12 are all set, and the airspeed sensor when bit 10 is: set on the first
    message after each new conversion (50 Hz), in hPa, m and degC."""
    cfg = RunConfig(_scenario(), mavlink=(), speed=None, status="off", hil=True,
                    mcap=str(tmp_path / "hil.mcap"))
    Runner(cfg).run()
    mav = m2.MAVLink(None)
    msgs = [mav.decode(bytearray(base64.b64decode(d["data"])))
            for topic, _, d in read_messages(tmp_path / "hil.mcap")
            if topic == "/mavlink/frames"
            and d["name"] in ("HIL_SENSOR", "HIL_GPS", "SYS_STATUS")]
    hil = [m for m in msgs if m.get_type() == "HIL_SENSOR"]
    gps = [m for m in msgs if m.get_type() == "HIL_GPS"]
    assert hil and gps
    with_baro = [m for m in hil if m.fields_updated & FIELD_BARO == FIELD_BARO]
    # 50 Hz conversions in a 90 s run, each carried once.
    assert abs(len(with_baro) - 90 * 50) <= 2
    assert all(m.fields_updated & FIELD_DIFF_PRESS for m in with_baro)
    assert all(m.fields_updated & FIELD_MAG == FIELD_MAG for m in hil)
    # Pressure altitude from the reading agrees with the field; hPa, not Pa.
    f = with_baro[len(with_baro) // 2]
    assert f.pressure_alt == pytest.approx(
        float(pressure_altitude_m(f.abs_pressure * 100.0)), abs=0.5)
    ref = truth.trajectory.sample([f.time_usec * 1e-6]).pressure_pa[0] / 100.0
    assert f.abs_pressure == pytest.approx(ref, abs=0.5)
    # HIL_GPS: no fix above the COCOM altitude (18 km in the preset), a 3D fix on the pad.
    t_ap = truth.trajectory.event_time("apogee")
    top = min(gps, key=lambda m: abs(m.time_usec * 1e-6 - t_ap))
    assert top.fix_type == 0 and top.eph == 65535
    pad = [m for m in gps if m.time_usec * 1e-6 < 1.9]
    assert pad and pad[-1].fix_type == 3
    # SYS_STATUS (1 Hz, the t = 1 s one on the pad, the 79 s one at apogee): GPS and
    # barometer present; the GPS healthy with a fix, not without.
    status = [m for m in msgs if m.get_type() == "SYS_STATUS"]
    gps_bit, baro_bit = m2.MAV_SYS_STATUS_SENSOR_GPS, m2.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    assert all(m.onboard_control_sensors_present & (gps_bit | baro_bit) == gps_bit | baro_bit
               for m in status)
    assert status[1].onboard_control_sensors_health & gps_bit
    assert not status[79].onboard_control_sensors_health & gps_bit
    assert status[79].onboard_control_sensors_health & baro_bit  # 23.6 km: in range


# ----- MAVProxy as the ground station ------------------------------------------------


class MavProxyOut(MavProxy):
    """tests/test_mavlink_conformance.py's MavProxy, connecting out to the vehicle."""

    def __init__(self, port: int) -> None:
        if not Path(MAVPROXY).exists():
            pytest.skip("mavproxy.py not installed (pip install -e '.[test]')")
        self.t0 = time.monotonic()
        self.proc = subprocess.Popen(
            [MAVPROXY, f"--master=udpout:127.0.0.1:{port}", "--no-state", "--streamrate=-1"],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, bufsize=1)
        self.lines: queue.Queue[tuple[float, str]] = queue.Queue()
        self.seen: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()


PHASE_TEXTS = ("liftoff", "stage 0 separation", "stage 1 ignition", "motor burnout",
               "exit from the atmosphere", "apogee")


@pytest.mark.slow
def test_mavproxy_shows_position_altitude_and_flight_phases(truth):
    port = _free_udp_port()
    # The vehicle listens (udpin) and MAVProxy connects to it: the run starts only once
    # MAVProxy's heartbeat has arrived, so it sees every message from liftoff on.
    rates = tuple((n, 0.0) for n in (*OFF, "HIGHRES_IMU", "SCALED_PRESSURE"))
    cfg = RunConfig(_scenario(), mavlink=(f"udpin:127.0.0.1:{port}",), speed=20.0,
                    status="off", stream_rates=rates, linger_s=3 * TIMEOUT_S)
    runner = Runner(cfg)
    mp = MavProxyOut(port)
    stop = threading.Event()
    th = threading.Thread(target=runner.run, args=(stop,), daemon=True)
    try:
        end = time.monotonic() + TIMEOUT_S
        while runner.vehicle.gcs_seen_on[0] is None and time.monotonic() < end:
            runner.vehicle.service()
            time.sleep(0.01)  # polling the socket, not synchronising: the heartbeat decides
        assert runner.vehicle.gcs_seen_on[0] is not None, "MAVProxy never sent a heartbeat"
        th.start()
        for text in PHASE_TEXTS:
            mp.expect(re.escape(text) + r" t=")
        mp.expect(r"end of run")
        mp.send("status GLOBAL_POSITION_INT")
        _, m = mp.expect(r"GLOBAL_POSITION_INT \{(.*)\}")
        fields = dict(kv.split(" : ") for kv in m.group(1).split(", "))
        t_s = int(fields["time_boot_ms"]) * 1e-3
        ref = truth.trajectory.sample([t_s])
        assert int(fields["lat"]) == pytest.approx(ref.lat_deg[0] * 1e7, abs=2)
        assert int(fields["lon"]) == pytest.approx(ref.lon_deg[0] * 1e7, abs=2)
        assert int(fields["alt"]) == pytest.approx(ref.alt_msl_m[0] * 1e3, abs=2)
        site = truth.trajectory.conditions.site
        assert int(fields["relative_alt"]) == pytest.approx(
            (ref.alt_msl_m[0] - site.altitude_m) * 1e3, abs=2)
        mp.send("status HOME_POSITION")
        _, m = mp.expect(r"HOME_POSITION \{latitude : (-?\d+), longitude : (-?\d+), "
                         r"altitude : (-?\d+)")
        assert int(m.group(1)) == round(site.latitude_deg * 1e7)
        assert int(m.group(3)) == round(site.altitude_m * 1e3)
        mp.send("status HEARTBEAT")
        _, m = mp.expect(r"HEARTBEAT \{type : (\d+), autopilot : (\d+), base_mode : (\d+), "
                         r"custom_mode : (\d+), system_status : (\d+)")
        assert int(m.group(4)) == int(truth.trajectory.phase([t_s])[0])  # DESCENT = 7
        assert int(m.group(3)) & m2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
    finally:
        mp.close()
        stop.set()
        if th.is_alive():
            th.join(TIMEOUT_S)


# ----- plain UDP, version 2 -----------------------------------------------------------


@pytest.mark.parametrize("fmt", ["binary", "json"])
def test_plain_udp_version_2_carries_the_flight_and_version_1_is_unchanged(truth, fmt):
    """A flight run sends version 2 (the version-1 layout, then the flight block at byte
    60: docs/udp-format.md); the layout is read here with struct, not the decoder."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(5.0)
    sc = load_scenario("flight").with_overrides({**OVERRIDES, "duration_s": 3.0})
    cfg = RunConfig(sc, mavlink=(), speed=None, status="off",
                    udp=f"127.0.0.1:{sock.getsockname()[1]}", udp_format=fmt)
    Runner(cfg).run()
    grams = [sock.recv(4096) for _ in range(3 * 50 + 1)]
    sock.close()
    from telemetry import udp_plain

    samples = [udp_plain.decode(g) for g in grams]
    assert all(s.version == 2 and s.flight is not None for s in samples)
    k = 2 * 50 + 25  # t = 2.5 s, in the first-stage boost
    ref = truth.track.take(k)
    if fmt == "binary":
        assert len(grams[k]) == 140 and struct.unpack_from("<H", grams[k], 4)[0] == 2
        phase, fix = struct.unpack_from("<BB", grams[k], 60)
        lat, lon = struct.unpack_from("<dd", grams[k], 64)
        (alt,) = struct.unpack_from("<f", grams[k], 80)
        (baro_p,) = struct.unpack_from("<f", grams[k], 108)
    else:
        fo = json.loads(grams[k])["flight"]
        phase, fix, lat, lon, alt = (fo["phase"], fo["gps_fix_type"], fo["lat_deg"],
                                     fo["lon_deg"], fo["alt_msl_m"])
        baro_p = fo["baro_pressure_pa"]
    assert phase == 1 and fix == 3  # FIRST_STAGE_BOOST, a 3D fix low and slow
    assert lat == pytest.approx(ref.lat_deg, abs=1e-9)
    assert lon == pytest.approx(ref.lon_deg, abs=1e-9)
    assert alt == pytest.approx(ref.alt_msl_m, abs=0.01)
    assert baro_p == pytest.approx(ref.pressure_pa, abs=20.0)  # noise, lag at ~200 m/s
    # A paper scenario still sends version 1, 60 bytes.
    v1 = udp_plain.encode_binary(udp_plain.UdpSample(0, 0.0, (0, 0, 0), 0, (0, 0, 0),
                                                     (0, 0, 0)))
    assert len(v1) == 60 and struct.unpack_from("<H", v1, 4)[0] == 1
    assert udp_plain.decode(v1).flight is None


# ----- HOME_POSITION and the paper scenarios ------------------------------------------


def test_home_position_is_sent_on_connect_and_answered_to_request_message_242(truth):
    from telemetry.mavlink_vehicle import MavlinkVehicle, VehicleConfig
    from tests.test_mavlink_conformance import GCS, SCENARIO, MemoryLink, _ask

    link = MemoryLink()
    v = MavlinkVehicle([link], VehicleConfig(flight=True), dict(SCENARIO), clock=lambda: 1.7e9)
    site = truth.trajectory.conditions.site
    v.set_flight_home(site)
    link.out.clear()
    # A ground station's first heartbeat: HOME_POSITION to it.
    got = _ask(v, link, GCS.heartbeat_encode(m2.MAV_TYPE_GCS, m2.MAV_AUTOPILOT_INVALID,
                                             0, 0, 0))
    assert [m.get_type() for m in got] == ["HOME_POSITION"]
    for cmd, p1 in ((m2.MAV_CMD_REQUEST_MESSAGE, m2.MAVLINK_MSG_ID_HOME_POSITION),
                    (m2.MAV_CMD_GET_HOME_POSITION, 0)):
        got = _ask(v, link, GCS.command_long_encode(1, 1, cmd, 0, p1, 0, 0, 0, 0, 0, 0))
        ack = [m for m in got if m.get_type() == "COMMAND_ACK"]
        home = [m for m in got if m.get_type() == "HOME_POSITION"]
        assert ack[0].result == m2.MAV_RESULT_ACCEPTED and len(home) == 1
        h = home[0]
        assert (h.latitude, h.longitude, h.altitude) == (
            round(site.latitude_deg * 1e7), round(site.longitude_deg * 1e7),
            round(site.altitude_m * 1e3))


def test_a_paper_scenario_sends_no_flight_streams_and_the_same_heartbeat():
    from telemetry.mavlink_streams import FLIGHT_STREAMS

    sc = load_scenario("normal").with_overrides({"duration_s": 0.5})
    runner = Runner(RunConfig(sc, mavlink=("udpout:127.0.0.1:9",), speed=None,
                              status="off"))
    frames: list = []
    runner.vehicle.set_recorder(lambda t, f, name: frames.append((name, f)))
    summary = runner.run()
    assert not set(summary.frames) & {*FLIGHT_STREAMS, "HOME_POSITION"}
    p = m2.MAVLink(None)
    hb = [p.decode(bytearray(f)) for n, f in frames if n == "HEARTBEAT"]
    assert hb and all(m.custom_mode == 0 and m.base_mode == 0 for m in hb)


def test_mavlink_1_gets_home_position_without_its_extension(truth):
    from telemetry.mavlink_vehicle import MavlinkVehicle, VehicleConfig
    from tests.test_mavlink_conformance import SCENARIO, MemoryLink

    link = MemoryLink()
    v = MavlinkVehicle([link], VehicleConfig(flight=True, mavlink_version=1), dict(SCENARIO),
                       clock=lambda: 1.7e9)
    v.set_flight_home(truth.trajectory.conditions.site)
    frame = link.out[-1]
    assert frame[0] == 0xFE and frame[5] == m2.MAVLINK_MSG_ID_HOME_POSITION


def test_a_flight_run_stops_at_its_duration_even_before_burnout():
    """sim.flight computes the boost whole; the run ends at duration_s (1 s: 101 samples
    at 100 Hz, the first at t = 0)."""
    sc = load_scenario("flight").with_overrides({"duration_s": 1.0})
    summary = Runner(RunConfig(sc, mavlink=(), speed=None, status="off")).run()
    assert summary.samples == 101 and summary.sim_time_s == pytest.approx(1.0)


def test_request_message_of_a_flight_stream_is_denied_without_a_flight():
    from telemetry.mavlink_vehicle import MavlinkVehicle, VehicleConfig
    from tests.test_mavlink_conformance import GCS, SCENARIO, MemoryLink, _ask

    link = MemoryLink()
    v = MavlinkVehicle([link], VehicleConfig(), dict(SCENARIO), clock=lambda: 1.7e9)
    got = _ask(v, link, GCS.command_long_encode(
        1, 1, m2.MAV_CMD_REQUEST_MESSAGE, 0, m2.MAVLINK_MSG_ID_GPS_RAW_INT, 0, 0, 0, 0, 0, 0))
    assert [(m.get_type(), m.result) for m in got] == [("COMMAND_ACK", m2.MAV_RESULT_DENIED)]

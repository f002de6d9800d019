"""The channels a run publishes, recorded (MCAP) and live (Foxglove): topics, JSON schemas,
timestamps, and the JSON message of each sample.

One home for what a message looks like, so the recording and the live server carry the
same channels. All messages are JSON with a JSON Schema (encoding "jsonschema"):

    /truth           every Observation field (units in the names)
    /imu/gyro        gyro x, y, z (rad/s, body frame), the yaw-gyro trace (rad), `valid`
    /imu/accel       specific force x, y, z (m/s^2, body frame), `valid`
    /attitude        roll, pitch, yaw (rad) and quaternion, as MAVLink's ATTITUDE: relative
                     to the burnout flight path in the paper's window, to the launch site's
                     local NED in a whole flight (telemetry.attitude)
    /tf              foxglove.FrameTransform: the body frame "rocket" in the flight-path
                     frame "flight_path" (a whole flight: in "ned"), the attitude
                     quaternion, for Foxglove's 3D panel
    /mavlink/frames  every MAVLink frame exactly as sent (base64), with its header
    /log             foxglove.Log: event lines (parameter changes, warnings)
    /link/faults     every injected link fault (`telemetry.faults.FaultEvent`)

A whole flight (`burnout run flight`) adds, empty otherwise:

    /flight          per sample: phase (FlightPhase code and name), altitude MSL and above
                     the site, speed, airspeed, climb rate, Mach, dynamic pressure, the
                     axial specific force (the acceleration a flight computer measures),
                     geodetic position (the trajectory's truth)
    /baro            per sample: the barometer model's reading (Pa, degC, pressure altitude
                     m, `updated` at a new conversion, `saturated` at its range limits)
    /gps             per GPS epoch: the receiver's fix (fix_type 0: no fix, then null)
    /location        foxglove.LocationFix of the vehicle (the truth, as GLOBAL_POSITION_INT)
                     at each GPS epoch, for Foxglove's Map panel

Time: every message keeps the simulated time since boot in its `t_s` field (s). The
MCAP log and publish times, and the `timestamp` of the Foxglove messages, are wall-clock
Unix time (ns) of the emission: `WallClock` maps t_s to origin + t_s / speed, where the
origin is the wall-clock time of sample 0 (a `--speed max` run: origin + t_s).

Numbers that are not finite (a sensor dropout, a NaN fault, a diverged value) are JSON
`null`, and the schemas say so (`"type": ["number", "null"]`); the `valid` object of the
IMU channels tells a dropout (false: no reading) from a sensor that reported NaN (true).
The Foxglove schemas come from the installed foxglove-sdk (`telemetry.foxglove_schemas`),
with burnout's `t_s` added to their properties.
"""

from __future__ import annotations

import base64
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass

import orjson

from telemetry.foxglove_schemas import foxglove_jsonschema

TOPICS = ("/truth", "/imu/gyro", "/imu/accel", "/attitude", "/tf", "/mavlink/frames", "/log",
          "/link/faults", "/flight", "/baro", "/gps", "/location")
LOCATION_FRAME = "wgs84"
# FlightPhase code -> name (sim.trajectory.FlightPhase, fixed codes: docs/flight.md)
PHASE_NAMES = ("PAD", "FIRST_STAGE_BOOST", "COAST", "SECOND_STAGE_BOOST", "BURNOUT",
               "EXO_COAST", "APOGEE", "DESCENT", "IMPACT", "END")
FLIGHT_FIELDS = ("alt_msl_m", "alt_agl_m", "speed_m_s", "airspeed_m_s", "vel_up_m_s", "mach",
                 "dynamic_pressure_pa", "axial_specific_force_m_s2", "lat_deg", "lon_deg")
BARO_FIELDS = ("pressure_pa", "temperature_c", "altitude_m")
GPS_FIELDS = ("lat_deg", "lon_deg", "alt_msl_m", "vel_north_m_s", "vel_east_m_s",
              "vel_down_m_s", "eph_m", "epv_m")
PARENT_FRAME = "flight_path"
FLIGHT_PARENT_FRAME = "ned"  # a whole flight: the launch site's local NED frame
CHILD_FRAME = "rocket"
LOG_NAME = "burnout"
# foxglove.Log levels (the SDK's LogLevel values)
LOG_INFO, LOG_WARNING, LOG_ERROR = 2, 3, 4

_T = {"type": "number", "description": "simulated time since boot, s"}
_NUM = {"type": ["number", "null"],
        "description": "null: not a finite number (a sensor dropout or NaN fault)"}
_INT = {"type": "integer"}
_BOOL = {"type": "boolean"}


def _schema(title: str, props: dict[str, dict], description: str = "") -> dict:
    out = {"title": title, "type": "object", "properties": props, "required": list(props)}
    if description:
        out["description"] = description
    return out


_VALID = ("valid: false where a sensor dropout left no reading (the value is then null); "
          "true otherwise, also for a sensor that reported NaN (null)")


def truth_schema(names: tuple[str, ...]) -> dict:
    """JSON schema of /truth: one number (or null, when not finite) per Observation field."""
    return _schema("burnout.Truth", {n: (_T if n == "t_s" else _NUM) for n in names})


def _foxglove(name: str) -> dict:
    s = foxglove_jsonschema(name)
    return {**s, "properties": {**s["properties"], "t_s": _T}}


def schemas(names: tuple[str, ...]) -> dict[str, tuple[str, dict]]:
    """topic -> (schema name, JSON schema) for a run whose Observation has `names`."""
    return {
        "/truth": ("burnout.Truth", truth_schema(names)),
        "/imu/gyro": ("burnout.Gyro", _schema(
            "burnout.Gyro",
            {"t_s": _T, "x_rad_s": _NUM, "y_rad_s": _NUM, "z_rad_s": _NUM, "yaw_gyro_rad": _NUM,
             "valid": _schema("valid", {"x": _BOOL, "y": _BOOL, "z": _BOOL, "yaw_gyro": _BOOL})},
            _VALID)),
        "/imu/accel": ("burnout.Accel", _schema(
            "burnout.Accel",
            {"t_s": _T, "x_m_s2": _NUM, "y_m_s2": _NUM, "z_m_s2": _NUM,
             "valid": _schema("valid", {"x": _BOOL, "y": _BOOL, "z": _BOOL})}, _VALID)),
        "/attitude": ("burnout.Attitude", _schema(
            "burnout.Attitude",
            {"t_s": _T, "roll_rad": _NUM, "pitch_rad": _NUM, "yaw_rad": _NUM,
             "q": _schema("q", {"w": _NUM, "x": _NUM, "y": _NUM, "z": _NUM})})),
        "/tf": ("foxglove.FrameTransform", _foxglove("FrameTransform")),
        "/mavlink/frames": ("burnout.MavlinkFrame", _schema(
            "burnout.MavlinkFrame",
            {"t_s": _T, "name": {"type": "string"}, "msgid": _INT, "seq": _INT,
             "sysid": _INT, "compid": _INT, "mavlink_version": _INT,
             "data": {"type": "string", "contentEncoding": "base64"}})),
        "/log": ("foxglove.Log", _foxglove("Log")),
        "/flight": ("burnout.Flight", _schema("burnout.Flight", {
            "t_s": _T, "phase": {"type": "integer", "minimum": 0, "maximum": 9},
            "phase_name": {"type": "string", "enum": list(PHASE_NAMES)},
            **dict.fromkeys(FLIGHT_FIELDS, _NUM)},
            "the trajectory's truth at each sample (FlightPhase codes: docs/flight.md)")),
        "/baro": ("burnout.Barometer", _schema("burnout.Barometer", {
            "t_s": _T, **dict.fromkeys(BARO_FIELDS, _NUM), "updated": _BOOL,
            "saturated": _BOOL}, "the barometer model's reading at each sample")),
        "/gps": ("burnout.Gps", _schema("burnout.Gps", {
            "t_s": _T, "fix_type": {"type": "integer", "enum": [0, 3]},
            **dict.fromkeys(GPS_FIELDS, _NUM), "satellites": _INT},
            "the GPS receiver's fix at each epoch; fix_type 0 (no fix): position null")),
        "/location": ("foxglove.LocationFix", _foxglove("LocationFix")),
        "/link/faults": ("burnout.LinkFault", {
            "title": "burnout.LinkFault", "type": "object",
            "properties": {"t_s": _T, "endpoint": {"type": "string"},
                           "kind": {"type": "string"}, "frame": _INT, "seq": _INT,
                           "msgid": _INT, "delay_s": _NUM, "bits": _NUM, "behind": _NUM,
                           "queued_bytes": _NUM, "bytes": _NUM},
            "required": ["t_s", "endpoint", "kind", "frame", "seq", "msgid"]}),
    }


class PendingEvents:
    """What the run loop hands an output between two samples: the MAVLink frames sent, the
    /log lines and the /link/faults events, kept until they go out with the next sample.
    The recorder and the live feed share this part of their interface."""

    def __init__(self) -> None:
        self._frames: list[tuple[float, bytes, str]] = []
        self._logs: list[tuple[float | None, object, int | None]] = []

    def frame(self, t_s: float, frame: bytes, name: str) -> None:
        """A MAVLink frame as sent; goes out with the next sample (or at close)."""
        self._frames.append((t_s, frame, name))

    def log(self, t_s: float, text: str, level: int = LOG_INFO) -> None:
        """An event line for the /log channel (a foxglove.Log level: 2 info, 3 warning)."""
        self._logs.append((t_s, text, level))

    def fault(self, event: dict[str, object]) -> None:
        """An injected link fault for the /link/faults channel (goes with the next sample)."""
        self._logs.append((None, event, None))


@dataclass(frozen=True)
class WallClock:
    """Simulated time -> wall-clock Unix ns: origin_unix_ns + t_s / speed (speed None, as
    fast as possible: origin + t_s, so a generated log still reads as a flight's time)."""

    origin_unix_ns: int
    speed: float | None = 1.0

    def ns(self, t_s: float) -> int:
        return self.origin_unix_ns + max(0, round(t_s * 1e9 / (self.speed or 1.0)))

    def metadata(self) -> dict[str, str]:
        """The MCAP "time" metadata record: how log_time relates to t_s."""
        return {"origin_unix_ns": str(self.origin_unix_ns),
                "speed": "max" if self.speed is None else repr(self.speed),
                "log_time": "origin_unix_ns + t_s * 1e9 / speed (speed max: 1), ns since "
                            "the Unix epoch; t_s, the simulated time, is in every message"}


def frame_header(frame: bytes) -> dict[str, int]:
    """msgid, seq, sysid, compid and version from a MAVLink 1 or 2 frame's header."""
    if frame[:1] == b"\xfd" and len(frame) >= 10:
        return {"mavlink_version": 2, "seq": frame[4], "sysid": frame[5], "compid": frame[6],
                "msgid": int.from_bytes(frame[7:10], "little")}
    if frame[:1] == b"\xfe" and len(frame) >= 6:
        return {"mavlink_version": 1, "seq": frame[2], "sysid": frame[3], "compid": frame[4],
                "msgid": frame[5]}
    return {"mavlink_version": 0, "seq": 0, "sysid": 0, "compid": 0, "msgid": -1}


_FRAME_JSON = (b'{"t_s": %r, "name": "%s", "mavlink_version": %d, "seq": %d, "sysid": %d, '
               b'"compid": %d, "msgid": %d, "data": "%s"}')
_FRAME_JSON_S = _FRAME_JSON.replace(b"%r", b"%s")  # the time's repr made by the caller
# The starts of orjson's text for a float of magnitude under 1e-4 written without an
# exponent (Python's repr has one there: 1e-05 against orjson's 0.00001).
_SMALL = (b"0.0000", b"-0.0000")


def frame_json(t_s: float, frame: bytes, name: str) -> bytes:
    """The /mavlink/frames message of one frame: json.dumps of t_s, name, the header
    fields (`frame_header`) and the frame in base64, written through one template when
    the name needs no escaping (every MAVLink message name)."""
    h = frame_header(frame)
    if type(t_s) is float and name.isascii() and name.isidentifier():
        return _FRAME_JSON % (t_s, name.encode(), h["mavlink_version"], h["seq"], h["sysid"],
                              h["compid"], h["msgid"], base64.b64encode(frame))
    return json.dumps({"t_s": t_s, "name": name, **h,
                       "data": base64.b64encode(frame).decode()}).encode()


def float_reprs(values: tuple[float, ...]) -> list[bytes]:
    """`repr(v).encode()` of each of `values` (finite Python floats): what json.dumps and
    `_num` write. From one orjson call, eight times faster than the reprs one by one
    (1.9 against 16 us for a sample's 37 floats on the project's VM: most of the
    recorder's encoding). orjson writes the same shortest round-trip digits, and the
    same text everywhere except under 1e-4 in magnitude (0.00001 and 2.5e-7 against
    repr's 1e-05 and 2.5e-07): those take repr itself (tests/test_float_reprs.py
    compares both on every binary exponent and millions of random doubles).
    Raises TypeError on a value orjson does not write (a numpy scalar)."""
    raw = orjson.dumps(values)
    out = raw[1:-1].split(b",")
    for mark in (b"e-", b"0.0000"):  # where orjson's text of a small value may be
        at = raw.find(mark)
        while at >= 0:  # (one or two a sample at most, usually none)
            i = raw.count(b",", 0, at)  # the value's index
            text = out[i]
            if b"e-" in text or text.startswith(_SMALL):  # (not 10.00001, say)
                out[i] = repr(values[i]).encode()
            end = raw.find(b",", at)
            at = raw.find(mark, end) if end >= 0 else -1
    return out


def _num(x: object) -> str:
    """A number as JSON text: float repr (what json.dumps writes), null when not finite."""
    v = float(x)  # type: ignore[arg-type]
    return repr(v) if v - v == 0.0 else "null"  # v - v is NaN for NaN and +-inf


def _bool(b: object) -> str:
    return "true" if b else "false"


def _stamp(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def pack_flight(fs, site_alt_m: float) -> tuple:
    """The plain tuple of a whole flight's sample (`telemetry.flight_feed.FlightSample`)
    for `pack_sample`: (phase, flight values, baro values, baro flags, gps or None)."""
    s, b, g = fs.state, fs.baro, fs.gps
    flight = (s.alt_msl_m, s.alt_msl_m - site_alt_m, s.speed_m_s, s.airspeed_m_s,
              s.vel_up_m_s, s.mach, s.dynamic_pressure_pa, s.axial_specific_force_m_s2,
              s.lat_deg, s.lon_deg)
    gps = None
    if fs.gps_new and g is not None:
        gps = (g.t_s, g.fix_type, tuple(getattr(g, n) for n in GPS_FIELDS), g.satellites,
               (s.lat_deg, s.lon_deg, s.alt_msl_m), (s.vel_east_m_s, s.vel_north_m_s,
                                                     s.vel_up_m_s))
    return (int(s.phase), flight, (b.pressure_pa, b.temperature_c, b.altitude_m),
            (b.updated, b.saturated), gps)


def sample_head(values: tuple[float, ...], rd, att) -> tuple:
    """What `pack_sample` packs of one sample besides its index, frames, log lines and
    flight: the Observation's values (plain floats, in `names` order), the readings, the
    attitude. Computed ahead for a chunk's samples where the loop can
    (`telemetry.sample_prep`)."""
    return (values, rd.gyro_rad_s, rd.accel_m_s2, rd.yaw_gyro_rad,
            (att.roll_rad, att.pitch_rad, att.yaw_rad), att.q,
            (*rd.gyro_valid, rd.yaw_gyro_valid, *rd.accel_valid))


def pack_sample(index: int | None, names: tuple[str, ...], obs, rd, att,
                frames: list, logs: list, flight: tuple | None = None,
                head: tuple | None = None) -> tuple:
    """The plain tuple the real-time loop hands over for one sample (cheap: no encoding);
    index None carries only frames and log lines; `flight` from `pack_flight` (a whole
    flight); `head`: this sample's `sample_head`, if computed ahead. `Encoder` turns it
    into JSON."""
    if index is None:
        return (None, None, None, None, None, None, None, None, frames, logs, None)
    if head is None:
        head = sample_head(tuple([float(getattr(obs, n)) for n in names]), rd, att)
    return (index, *head, frames, logs, flight)


def _tf_template(parent: str) -> bytes:
    """A foxglove.FrameTransform's JSON of the body frame in `parent` (%-template: time
    s and ns, the rotation's x, y, z, w, t_s)."""
    return (b'{"timestamp":{"sec":%d,"nsec":%d},"parent_frame_id":"' + parent.encode()
            + b'","child_frame_id":"' + CHILD_FRAME.encode()
            + b'","translation":{"x":0.0,"y":0.0,"z":0.0},'
            b'"rotation":{"x":%s,"y":%s,"z":%s,"w":%s},"t_s":%s}')


class Encoder:
    """JSON bytes of every message of one packed sample, for the recorder and the live
    server alike. The sample channels go through fixed text templates (json.dumps of a
    dict per message is most of the writer's time at 1 kHz); frames and events, rarer,
    through json.dumps. The output is plain JSON that any parser reads (tests check it
    strictly against the schemas)."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names
        self.t_index = names.index("t_s")
        self._truth = ("{" + ",".join(f'"{n}":%s' for n in names) + "}").encode()
        self._gyro = (b'{"t_s":%s,"x_rad_s":%s,"y_rad_s":%s,"z_rad_s":%s,"yaw_gyro_rad":%s,'
                      b'"valid":{"x":%s,"y":%s,"z":%s,"yaw_gyro":%s}}')
        self._accel = (b'{"t_s":%s,"x_m_s2":%s,"y_m_s2":%s,"z_m_s2":%s,'
                       b'"valid":{"x":%s,"y":%s,"z":%s}}')
        self._att = (b'{"t_s":%s,"roll_rad":%s,"pitch_rad":%s,"yaw_rad":%s,'
                     b'"q":{"w":%s,"x":%s,"y":%s,"z":%s}}')
        self._tf = _tf_template(PARENT_FRAME)
        self._tf_flight = _tf_template(FLIGHT_PARENT_FRAME)
        # The fast path (every value finite, every channel valid: nearly every sample):
        # the same text, from each float's repr (what json.dumps and `_num` write) made
        # once for the sample (`float_reprs`), the valid flags written in.
        self._n_values = len(names)
        self._gyro_s = (b'{"t_s":%s,"x_rad_s":%s,"y_rad_s":%s,"z_rad_s":%s,"yaw_gyro_rad":%s,'
                        b'"valid":{"x":true,"y":true,"z":true,"yaw_gyro":true}}')
        self._accel_s = (b'{"t_s":%s,"x_m_s2":%s,"y_m_s2":%s,"z_m_s2":%s,'
                         b'"valid":{"x":true,"y":true,"z":true}}')
        self._names_ok: set[str] = set()  # frame names that need no JSON escaping

    def encode(self, item: tuple, clock: WallClock
               ) -> list[tuple[str, float, int | None, bytes]]:
        """(topic, t_s, sequence or None, JSON bytes) of every message of one packed
        sample: its frames and events first (they were sent before it), then the sample's
        channels (sequence: the sample index; None: the writer numbers them per topic)."""
        index, values, g, a, yaw_trace, euler, q, valid, frames, logs, flight = item
        out: list[tuple[str, float, int | None, bytes]] = []
        if frames:
            self._frames(frames, out)
        if logs:
            self._logs(logs, clock, out)
        if index is None:
            return out
        t = values[self.t_index]
        total = sum(values) + sum(g) + sum(a) + yaw_trace + sum(euler) + sum(q)
        if (total - total == 0.0 and all(valid)  # NaN or inf anywhere: the general path
                and type(t) is type(g[0]) is type(a[0]) is type(q[0]) is float):
            # Every float's repr once (most of the cost), in one call: t_s is in all five
            # messages and q in /attitude and /tf. After the values (/truth, t_s among
            # them): gyro x y z, yaw trace, accel x y z, roll pitch yaw, q w x y z.
            try:
                p = float_reprs((*values, *g, yaw_trace, *a, *euler, *q))
            except TypeError:  # a value not a Python float: every number through _num
                p = None
            if p is not None:
                n = self._n_values
                ts = p[self.t_index]
                ns = clock.ns(t)
                tf = self._tf if flight is None else self._tf_flight
                out += (("/truth", t, index, self._truth % tuple(p[:n])),
                        ("/imu/gyro", t, index, self._gyro_s % (ts, *p[n:n + 4])),
                        ("/imu/accel", t, index, self._accel_s % (ts, *p[n + 4:n + 7])),
                        ("/attitude", t, index, self._att % (ts, *p[n + 7:n + 14])),
                        ("/tf", t, index, tf % (ns // 1_000_000_000, ns % 1_000_000_000,
                                                *p[n + 11:n + 14], p[n + 10], ts)))
                if flight is not None:
                    out += self._flight(index, t, flight, clock)
                return out
        out += self._general(index, t, g, a, yaw_trace, euler, q, valid, values, flight,
                             clock)
        return out

    def _frames(self, frames: list, out: list) -> None:
        """The /mavlink/frames messages: `frame_json`'s text, the template filled here
        with the header read straight from a MAVLink 2 frame, and the time's repr kept
        while it repeats (the frames of one sample share their time)."""
        last_t, last_r = None, b""
        ok = self._names_ok
        for t_s, frame, name in frames:
            if (type(t_s) is float and frame[:1] == b"\xfd" and len(frame) >= 10
                    and (name in ok or self._name_ok(name))):
                if t_s != last_t or not t_s:  # 0.0 == -0.0: their reprs differ
                    last_t, last_r = t_s, repr(t_s).encode()
                out.append(("/mavlink/frames", t_s, None, _FRAME_JSON_S % (
                    last_r, name.encode(), 2, frame[4], frame[5], frame[6],
                    int.from_bytes(frame[7:10], "little"), base64.b64encode(frame))))
            else:
                out.append(("/mavlink/frames", t_s, None, frame_json(t_s, frame, name)))

    def _name_ok(self, name: str) -> bool:
        """Whether a frame name goes into the template unescaped (remembered if so)."""
        if isinstance(name, str) and name.isascii() and name.isidentifier():
            self._names_ok.add(name)
            return True
        return False

    def _logs(self, logs: list, clock: WallClock, out: list) -> None:
        for t_s, text, level in logs:
            if t_s is None:  # a fault event (a dict): see McapRecorder.fault
                out.append(("/link/faults", text["t_s"], None, json.dumps(
                    {k: (v if not isinstance(v, float) or math.isfinite(v) else None)
                     for k, v in text.items()}).encode()))
            else:
                out.append(("/log", t_s, None, json.dumps({
                    "timestamp": _stamp(clock.ns(t_s)), "level": level, "message": text,
                    "name": LOG_NAME, "file": "", "line": 0, "t_s": t_s}).encode()))

    def _general(self, index: int, t: float, g, a, yaw_trace, euler, q, valid, values,
                 flight, clock: WallClock) -> list[tuple[str, float, int | None, bytes]]:
        """The sample's channels when a value is not finite, a channel not valid, or a
        value not a float: every number through `_num`."""
        out: list[tuple[str, float, int | None, bytes]] = []
        ts = repr(float(t)).encode()
        out.append(("/truth", t, index,
                    self._truth % tuple([_num(v).encode() for v in values])))
        out.append(("/imu/gyro", t, index, self._gyro % (
            ts, *(_num(v).encode() for v in (*g, yaw_trace)),
            *(_bool(b).encode() for b in valid[:4]))))
        out.append(("/imu/accel", t, index, self._accel % (
            ts, *(_num(v).encode() for v in a), *(_bool(b).encode() for b in valid[4:]))))
        qs = [_num(c).encode() for c in q]  # w, x, y, z
        out.append(("/attitude", t, index,
                    self._att % (ts, *(_num(v).encode() for v in euler), *qs)))
        if b"null" not in qs:  # FrameTransform has no null: no transform this sample
            ns = clock.ns(t)
            tf = self._tf if flight is None else self._tf_flight
            out.append(("/tf", t, index, tf % (ns // 1_000_000_000, ns % 1_000_000_000,
                                               qs[1], qs[2], qs[3], qs[0], ts)))
        if flight is not None:
            out += self._flight(index, t, flight, clock)
        return out


    def _flight(self, index: int, t: float, flight: tuple, clock: WallClock
                ) -> Iterator[tuple[str, float, int | None, bytes]]:
        phase, values, baro, (updated, saturated), gps = flight
        yield "/flight", t, index, json.dumps({
            "t_s": t, "phase": phase, "phase_name": PHASE_NAMES[phase],
            **{n: _finite(v) for n, v in zip(FLIGHT_FIELDS, values, strict=True)}}).encode()
        yield "/baro", t, index, json.dumps({
            "t_s": t, **{n: _finite(v) for n, v in zip(BARO_FIELDS, baro, strict=True)},
            "updated": bool(updated), "saturated": bool(saturated)}).encode()
        if gps is None:
            return
        t_fix, fix_type, fix, sats, (lat, lon, alt), _vel_enu = gps
        yield "/gps", t_fix, None, json.dumps({
            "t_s": t_fix, "fix_type": int(fix_type),
            **{n: _finite(v) for n, v in zip(GPS_FIELDS, fix, strict=True)},
            "satellites": int(sats)}).encode()
        yield "/location", t_fix, None, json.dumps({
            "timestamp": _stamp(clock.ns(t_fix)), "frame_id": LOCATION_FRAME,
            "latitude": lat, "longitude": lon, "altitude": alt,
            "position_covariance": [0.0] * 9, "position_covariance_type": 0,
            "metadata": [], "t_s": t_fix}).encode()


def _finite(v: object) -> float | None:
    """A float, or None (JSON null) when it is not finite."""
    x = float(v)  # type: ignore[arg-type]
    return x if math.isfinite(x) else None

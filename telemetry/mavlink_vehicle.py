"""The emulator as a MAVLink vehicle: streams, parameters and commands over any links.

Uses the pymavlink dialect modules directly (never `mavutil`, which switches dialect
and protocol version through environment variables at import time). One encoder
packs every outgoing frame once; the same bytes go to every link and to the
recorder. Each (link, peer) gets its own parser, so partial frames from one peer
cannot corrupt another's.

Streams are scheduled on simulated time (time since boot = simulated time, in every
timestamp), so `--speed 4` sends them four times as often per wall second, and
`--speed max` as fast as the simulation runs. A stream cannot be faster than the
sample rate: it is sent at most once per sample.

Attitude: roll, pitch, yaw relative to the burnout flight path (see
`telemetry.attitude`), not a NED attitude; rates and accelerations in the body frame
(x along the rocket axis).
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict, deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

from pymavlink.dialects.v10 import common as mavlink1
from pymavlink.dialects.v20 import common as mavlink2

from sim.model import Observation
from telemetry.attitude import Attitude
from telemetry.links import Link

if TYPE_CHECKING:  # annotations only: the sensor models (scipy) need not load here
    from sim.instruments import ImuSample

def highres_imu_fields_updated(rd: ImuSample) -> int:
    """HIGHRES_IMU / HIL_SENSOR fields_updated bits 0-5 (x/y/z acc, x/y/z gyro): a bit
    set for each channel with a reading, cleared for each dropped one."""
    bits = 0
    for i, ok in enumerate((*rd.accel_valid, *rd.gyro_valid)):
        if ok:
            bits |= 1 << i
    return bits


mav = mavlink2  # constants are the same in both dialects

# The scenario fields a ground station may change live (scenario field -> kind).
SCENARIO_PARAMS: tuple[tuple[str, str], ...] = (
    ("restoring_scale", "float"),
    ("damping_scale", "float"),
    ("roll_rate_scale", "float"),
    ("bent_payload", "bool"),
    ("arbitrary_moment", "bool"),
    ("vibratory_scale", "float"),
)


@dataclass(frozen=True)
class StreamSpec:
    """One periodic message: its name, id, default rate (Hz) and rate parameter name."""

    name: str
    msgid: int
    default_hz: float
    param: str
    hil_only: bool = False


STREAMS: tuple[StreamSpec, ...] = (
    StreamSpec("SYSTEM_TIME", mav.MAVLINK_MSG_ID_SYSTEM_TIME, 1.0, "SR_SYSTEM_TIME"),
    StreamSpec("ATTITUDE", mav.MAVLINK_MSG_ID_ATTITUDE, 50.0, "SR_ATTITUDE"),
    StreamSpec("ATTITUDE_QUATERNION", mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, 50.0, "SR_ATT_QUAT"),
    StreamSpec("HIGHRES_IMU", mav.MAVLINK_MSG_ID_HIGHRES_IMU, 100.0, "SR_HIGHRES_IMU"),
    StreamSpec("SCALED_IMU", mav.MAVLINK_MSG_ID_SCALED_IMU, 25.0, "SR_SCALED_IMU"),
    StreamSpec("HIL_SENSOR", mav.MAVLINK_MSG_ID_HIL_SENSOR, 250.0, "SR_HIL_SENSOR", True),
    StreamSpec(
        "HIL_STATE_QUATERNION", mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 50.0, "SR_HIL_STATE_Q",
        True,
    ),
)
STREAM_BY_NAME = {s.name: s for s in STREAMS}
STREAM_BY_ID = {s.msgid: s for s in STREAMS}
HEARTBEAT_HZ = 1.0

# REQUEST_DATA_STREAM groups (deprecated protocol, still sent by older tools).
DATA_STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    mav.MAV_DATA_STREAM_ALL: tuple(s.name for s in STREAMS),
    mav.MAV_DATA_STREAM_RAW_SENSORS: ("HIGHRES_IMU", "SCALED_IMU", "HIL_SENSOR"),
    mav.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYSTEM_TIME",),
    mav.MAV_DATA_STREAM_POSITION: ("HIL_STATE_QUATERNION",),
    mav.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE", "ATTITUDE_QUATERNION"),
}

INT16_MAX = 32767
HIGHRES_FIELDS = 0x3F  # xacc yacc zacc xgyro ygyro zgyro updated
HIL_SENSOR_RESET = 1 << 31
MAX_PARSERS = 32  # bounded: a flood from many source ports evicts the oldest parsers
PARAMS_PER_SERVICE = 8  # PARAM_VALUEs sent per service call while a list is pending
PARAM_VALUE_BYTES = 25 + 12 + 13  # payload, MAVLink 2 header and CRC, signature
BANDWIDTH_SHARE = 0.8  # of a serial line's byte rate the streams may use


@dataclass(frozen=True)
class ParamDef:
    """A parameter: MAVLink name (<= 16 chars), what it controls, limits. Values are REAL32."""

    name: str
    target: str  # "scenario:<field>", "stream:<message name>" or "link:<FLT_* name>"
    kind: str  # "float", "bool" (0/1) or "rate" (Hz, 0 = off)
    minimum: float
    maximum: float


@dataclass(frozen=True)
class VehicleConfig:
    """Identity, protocol and streams of the emulated vehicle. Rates in Hz (0 = off)."""

    sysid: int = 1
    compid: int = mav.MAV_COMP_ID_AUTOPILOT1
    mavlink_version: int = 2
    hil: bool = False
    rates_hz: tuple[tuple[str, float], ...] = ()  # overrides of the defaults
    signing_key: bytes | None = None
    signing_link_id: int = 0


class LinkParams(Protocol):
    """Run-time link parameters (the FLT_* fault parameters): name, limits, get, set."""

    def definitions(self) -> list[tuple[str, float, float]]: ...

    def get(self, name: str) -> float: ...

    def set(self, name: str, value: float) -> bool: ...


def default_rates(hil: bool) -> dict[str, float]:
    """Default rate (Hz) of each stream; HIL messages are off unless `hil`."""
    return {s.name: (s.default_hz if (hil or not s.hil_only) else 0.0) for s in STREAMS}


def signing_timestamp() -> int:
    """MAVLink signing timestamp: 10 us units since 2015-01-01 UTC."""
    return int((time.time() - 1420070400) * 1e5)


class MavlinkVehicle:
    """Answers ground stations and emits the streams on every link.

    on_param(field, value) -> bool applies a scenario parameter live (False = refused).
    on_frame(t_s, frame, name) sees every frame exactly as sent. log(text) reports events.
    """

    def __init__(
        self,
        links: list[Link],
        config: VehicleConfig,
        scenario_values: dict[str, float | bool],
        *,
        on_param: Callable[[str, float | bool], bool] | None = None,
        on_frame: Callable[[float, bytes, str], None] | None = None,
        log: Callable[[str], None] = lambda text: None,
        link_params: LinkParams | None = None,
    ) -> None:
        self.links = links
        self.config = config
        self.on_param = on_param
        self.on_frame = on_frame
        self.log = log
        dialect = mavlink2 if config.mavlink_version == 2 else mavlink1
        self.dialect = dialect
        self.enc = dialect.MAVLink(None, srcSystem=config.sysid, srcComponent=config.compid)
        if config.signing_key is not None:
            if config.mavlink_version != 2:
                raise ValueError("signing needs MAVLink 2")
            self.enc.signing.secret_key = config.signing_key
            self.enc.signing.link_id = config.signing_link_id
            self.enc.signing.timestamp = signing_timestamp()
            self.enc.signing.sign_outgoing = True
        self.defaults = default_rates(config.hil)
        self.rates = dict(self.defaults)
        for name, hz in config.rates_hz:
            if name not in self.rates:
                raise ValueError(f"unknown stream {name!r} (known: {', '.join(self.rates)})")
            self.rates[name] = float(hz)
        self.params: list[ParamDef] = [
            ParamDef(f.upper(), f"scenario:{f}", kind, 0.0, 1e3 if kind == "float" else 1.0)
            for f, kind in SCENARIO_PARAMS
        ]
        self.params += [ParamDef(s.param, f"stream:{s.name}", "rate", 0.0, 1e4) for s in STREAMS]
        self.link_params = link_params
        if link_params is not None:
            self.params += [ParamDef(name, f"link:{name}", "float", lo, hi)
                            for name, lo, hi in link_params.definitions()]
        self.param_index = {p.name: i for i, p in enumerate(self.params)}
        self.scenario_values = dict(scenario_values)
        self.state = mav.MAV_STATE_BOOT
        self.t_s = 0.0
        self._last_index: dict[str, int] = {}
        self._hb_index = -1
        self._sample: tuple[Observation, ImuSample, Attitude] | None = None
        self._parsers: OrderedDict[tuple[int, object], object] = OrderedDict()
        self._pending_params: deque[int] = deque()
        self._clip_reported = False
        self._hil_first = True
        self._unix_at_boot = time.time()
        self.gcs_last_seen: float | None = None
        self.counts: dict[str, int] = {}
        self.parse_errors = 0
        self.refused = 0
        self.bandwidth_notes: list[str] = []
        self._fit_bandwidth()

    # ----- parameters -------------------------------------------------------------

    def param_value(self, p: ParamDef) -> float:
        """Current value of a parameter as sent (float)."""
        kind, _, key = p.target.partition(":")
        if kind == "scenario":
            return float(self.scenario_values[key])
        if kind == "link" and self.link_params is not None:
            return float(self.link_params.get(key))
        return float(self.rates[key])

    def _send_param(self, index: int) -> None:
        p = self.params[index]
        self._send(
            self.enc.param_value_encode(
                p.name.encode(), self.param_value(p), mav.MAV_PARAM_TYPE_REAL32,
                len(self.params), index,
            )
        )

    def _set_param(self, p: ParamDef, value: float) -> bool:
        if not (math.isfinite(value) and p.minimum <= value <= p.maximum):
            return False
        kind, _, key = p.target.partition(":")
        if kind == "stream":
            self.set_rate(key, value)
            return True
        if kind == "link":
            if self.link_params is None or not self.link_params.set(key, value):
                return False
            self.log(f"parameter {p.name} = {value:g}")
            return True
        new: float | bool = bool(round(value)) if p.kind == "bool" else float(value)
        if p.kind == "bool" and value not in (0.0, 1.0):
            return False
        if self.on_param is not None and not self.on_param(key, new):
            return False
        self.scenario_values[key] = new
        self.log(f"parameter {p.name} = {new}")
        return True

    # ----- streams ----------------------------------------------------------------

    def set_rate(self, name: str, hz: float) -> None:
        """Set a stream's rate (Hz, 0 = off), effective from the next sample."""
        self.rates[name] = max(0.0, float(hz))
        self._fit_bandwidth()
        # The new schedule starts at its next multiple of the interval (no burst now).
        self._last_index[name] = math.floor(self.t_s * self.rates[name] + 1e-6)

    def _frame_len(self, name: str) -> int:
        # Payload sizes with header and CRC (and signature when signing).
        msgtype = self.dialect.mavlink_map[STREAM_BY_NAME[name].msgid]
        extra = 12 if self.config.mavlink_version == 2 else 8
        if self.config.signing_key is not None:
            extra += 13
        return msgtype.unpacker.size + extra

    def stream_bytes_per_s(self) -> float:
        """Bytes per second the configured streams and heartbeat need."""
        hb = self.dialect.mavlink_map[mav.MAVLINK_MSG_ID_HEARTBEAT].unpacker.size + 12
        return HEARTBEAT_HZ * hb + sum(hz * self._frame_len(n) for n, hz in self.rates.items())

    def _fit_bandwidth(self) -> None:
        """Lower every stream rate in proportion when they do not fit a serial link."""
        limits = [lk.bytes_per_s for lk in self.links if lk.bytes_per_s]
        if not limits:
            return
        budget = BANDWIDTH_SHARE * min(limits)
        need = self.stream_bytes_per_s()
        if need <= budget:
            return
        hb = need - sum(hz * self._frame_len(n) for n, hz in self.rates.items())
        factor = max(0.0, (budget - hb)) / max(need - hb, 1e-9)
        for n in self.rates:
            self.rates[n] *= factor
        note = (
            f"streams need {need:.0f} B/s but the slowest bandwidth-limited link carries "
            f"{min(limits):.0f} B/s: rates lowered by a factor {factor:.3f} to "
            + ", ".join(f"{n} {hz:.1f} Hz" for n, hz in self.rates.items() if hz > 0)
        )
        self.bandwidth_notes.append(note)
        self.log(note)

    def _due(self, name: str, hz: float, t_s: float) -> bool:
        # Stream n-th message is due at n / hz: compare interval indices, never accumulate.
        if hz <= 0:
            return False
        idx = math.floor(t_s * hz + 1e-6)
        last = self._last_index.get(name)
        if last is not None and idx <= last:
            return False
        self._last_index[name] = idx
        return True

    def set_state(self, state: int) -> None:
        """MAV_STATE_* for the heartbeat; a change is announced at once."""
        if state != self.state:
            self.state = state
            self.heartbeat()

    def heartbeat(self) -> None:
        base = mav.MAV_MODE_FLAG_HIL_ENABLED if self.config.hil else 0
        self._send(
            self.enc.heartbeat_encode(
                mav.MAV_TYPE_ROCKET, mav.MAV_AUTOPILOT_GENERIC, base, 0, self.state
            )
        )

    def on_sample(self, t_s: float, obs: Observation, rd: ImuSample, att: Attitude) -> None:
        """Emit whatever streams are due at simulated time `t_s` (s since boot)."""
        self.t_s = t_s
        self._sample = (obs, rd, att)
        idx = math.floor(t_s * HEARTBEAT_HZ + 1e-6)
        if idx > self._hb_index:
            self._hb_index = idx
            self.heartbeat()
        for spec in STREAMS:
            if self._due(spec.name, self.rates[spec.name], t_s):
                self._send_stream(spec.name)

    def _send_stream(self, name: str) -> None:
        if self._sample is None:
            return
        _obs, rd, att = self._sample
        e = self.enc
        ms = round(self.t_s * 1e3)
        us = round(self.t_s * 1e6)
        gx, gy, gz = rd.gyro_rad_s
        ax, ay, az = rd.accel_m_s2
        fields = HIGHRES_FIELDS
        if not rd.all_valid:  # a sensor dropout (sim.sensor_faults): those fields not updated
            fields = highres_imu_fields_updated(rd)
            gx, gy, gz = (v if ok else 0.0 for v, ok in zip(rd.gyro_rad_s, rd.gyro_valid,
                                                             strict=True))
            ax, ay, az = (v if ok else 0.0 for v, ok in zip(rd.accel_m_s2, rd.accel_valid,
                                                             strict=True))
            if name in ("HIGHRES_IMU", "HIL_SENSOR", "SCALED_IMU") and not fields:
                return  # nothing to report: the IMU is silent
        if name == "ATTITUDE":
            msg = e.attitude_encode(ms, att.roll_rad, att.pitch_rad, att.yaw_rad, gx, gy, gz)
        elif name == "ATTITUDE_QUATERNION":
            msg = e.attitude_quaternion_encode(ms, *att.q, gx, gy, gz)
        elif name == "HIGHRES_IMU":
            msg = e.highres_imu_encode(
                us, ax, ay, az, gx, gy, gz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, fields
            )
        elif name == "SCALED_IMU":
            raw = [g * 1e3 for g in (gx, gy, gz)] + [a / 9.80665 * 1e3 for a in (ax, ay, az)]
            if fields != HIGHRES_FIELDS or not all(math.isfinite(v) for v in raw):
                return  # int16 fields cannot say "missing" or NaN: skip the message
            clipped = [max(-INT16_MAX, min(INT16_MAX, round(v))) for v in raw]
            if not self._clip_reported and any(abs(v) > INT16_MAX for v in raw):
                self._clip_reported = True
                self.statustext(
                    "SCALED_IMU clipped at int16 (+-32.767 rad/s, +-32.767 g); "
                    "use HIGHRES_IMU", mav.MAV_SEVERITY_WARNING,
                )
            gxi, gyi, gzi, axi, ayi, azi = clipped
            msg = e.scaled_imu_encode(ms, axi, ayi, azi, gxi, gyi, gzi, 0, 0, 0)
        elif name == "SYSTEM_TIME":
            msg = e.system_time_encode(int((self._unix_at_boot + self.t_s) * 1e6), ms)
        elif name == "HIL_SENSOR":
            bits = fields | (HIL_SENSOR_RESET if self._hil_first else 0)
            self._hil_first = False
            msg = e.hil_sensor_encode(
                us, ax, ay, az, gx, gy, gz, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, bits
            )
        elif name == "HIL_STATE_QUATERNION":
            mg = [max(-INT16_MAX, min(INT16_MAX, round(a / 9.80665 * 1e3)))
                  if math.isfinite(a) else 0 for a in (ax, ay, az)]
            msg = e.hil_state_quaternion_encode(
                us, list(att.q), gx, gy, gz, 0, 0, 0, 0, 0, 0, 0, 0, *mg
            )
        else:  # pragma: no cover - STREAMS and this table are kept together
            return
        self._send(msg)

    def statustext(self, text: str, severity: int = mav.MAV_SEVERITY_INFO) -> None:
        """Send a STATUSTEXT (truncated to 50 chars) and log the full text."""
        self.log(text)
        self._send(self.enc.statustext_encode(severity, text[:50].encode()))

    def _send(self, msg) -> None:
        frame = msg.pack(self.enc)
        name = msg.get_type()
        self.counts[name] = self.counts.get(name, 0) + 1
        for link in self.links:
            link.send(frame)
        if self.on_frame is not None:
            self.on_frame(self.t_s, frame, name)

    # ----- input ------------------------------------------------------------------

    def _parser(self, key: tuple[int, object]):
        p = self._parsers.get(key)
        if p is None:
            p = mavlink2.MAVLink(None)  # parses MAVLink 1 and 2 alike
            p.robust_parsing = True
            if self.config.signing_key is not None:
                p.signing.secret_key = self.config.signing_key
                # pymavlink takes a new stream's first timestamp if it is at most a minute
                # behind this one: left at 0, a signed frame captured any time ago replays.
                p.signing.timestamp = signing_timestamp()
                # It also stores a timestamp per (link id, system, component) that any
                # signed frame with a good CRC names, before checking the signature.
                p.signing.stream_timestamps = _BoundedStamps()
                # Accept unsigned frames at parse level: reads are allowed unsigned,
                # writes are checked in `_handle` with get_signed().
                p.signing.allow_unsigned_callback = lambda _mav, _msgid: True
            self._parsers[key] = p
            if len(self._parsers) > MAX_PARSERS:
                self._parsers.popitem(last=False)
        else:
            self._parsers.move_to_end(key)
        return p

    def service(self) -> None:
        """Read every link, answer what arrived, and send pending parameter values."""
        for i, link in enumerate(self.links):
            for source, data in link.poll():
                parser = self._parser((i, source))
                try:
                    msgs = parser.parse_buffer(data) or []
                except Exception:  # robust parsing still raises on some corrupt input
                    self.parse_errors += 1
                    continue
                for m in msgs:
                    if m.get_type() == "BAD_DATA":
                        self.parse_errors += 1
                        continue
                    try:
                        self._handle(m)
                    except Exception as exc:  # a bad field value must not stop the vehicle
                        self.parse_errors += 1
                        self.log(f"ignored {m.get_type()}: {exc}")
        for _ in range(PARAMS_PER_SERVICE):
            if not self._pending_params:
                break
            # On a slow serial line, wait for room rather than lose the list's values.
            if not all(lk.can_send(PARAM_VALUE_BYTES) for lk in self.links):
                break
            self._send_param(self._pending_params.popleft())

    def _for_us(self, m) -> bool:
        ts = getattr(m, "target_system", 0)
        tc = getattr(m, "target_component", 0)
        return ts in (0, self.config.sysid) and tc in (0, self.config.compid)

    def _authorised(self, m) -> bool:
        return self.config.signing_key is None or m.get_signed()

    def _handle(self, m) -> None:
        t = m.get_type()
        if m.get_srcSystem() == self.config.sysid and m.get_srcComponent() == self.config.compid:
            return  # our own frames echoed back
        if t == "HEARTBEAT":
            if m.type == mav.MAV_TYPE_GCS:
                self.gcs_last_seen = time.monotonic()
            return
        if not self._for_us(m):
            return
        if t == "PARAM_REQUEST_LIST":
            # Restart the list; a flood of requests cannot grow the queue past one list.
            self._pending_params = deque(range(len(self.params)))
        elif t == "PARAM_REQUEST_READ":
            if m.param_index >= 0:
                if m.param_index < len(self.params):
                    self._send_param(m.param_index)
            else:
                i = self.param_index.get(_param_name(m.param_id))
                if i is not None:
                    self._send_param(i)
        elif t == "PARAM_SET":
            i = self.param_index.get(_param_name(m.param_id))
            if i is None:
                return  # unknown name: nothing to answer with
            if not self._authorised(m):
                self.refused += 1
                self.log(f"refused unsigned PARAM_SET {self.params[i].name}")
            elif not self._set_param(self.params[i], float(m.param_value)):
                self.refused += 1
                self.log(f"refused PARAM_SET {self.params[i].name} = {m.param_value}")
            self._send_param(i)  # always answered, with the value in force
        elif t == "COMMAND_LONG":
            self._command(m)
        elif t == "REQUEST_DATA_STREAM":
            if not self._authorised(m):
                self.refused += 1
                return
            names = DATA_STREAM_GROUPS.get(m.req_stream_id, ())
            for n in names:
                if STREAM_BY_NAME[n].hil_only and not self.config.hil:
                    continue
                self.set_rate(n, float(m.req_message_rate) if m.start_stop else 0.0)

    def _ack(self, command: int, result: int) -> None:
        self._send(self.enc.command_ack_encode(command, result))

    def _command(self, m) -> None:
        cmd = m.command
        if not self._authorised(m):
            self.refused += 1
            self.log(f"refused unsigned COMMAND_LONG {cmd}")
            self._ack(cmd, mav.MAV_RESULT_DENIED)
            return
        if cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            spec = STREAM_BY_ID.get(int(m.param1))
            if spec is None:
                self._ack(cmd, mav.MAV_RESULT_DENIED)
                return
            us = m.param2
            if us == 0:
                hz = self.defaults[spec.name]
            elif us < 0:
                hz = 0.0
            else:
                # Within the SR_* parameter's range: an interval of 1e-45 us would give a
                # rate that no REAL32 PARAM_VALUE can carry (OverflowError when listed).
                hz = min(1e6 / us, self.params[self.param_index[spec.param]].maximum)
            self.set_rate(spec.name, hz)
            self._ack(cmd, mav.MAV_RESULT_ACCEPTED)
        elif cmd == mav.MAV_CMD_GET_MESSAGE_INTERVAL:
            spec = STREAM_BY_ID.get(int(m.param1))
            if spec is None:
                self._ack(cmd, mav.MAV_RESULT_DENIED)
                return
            self._ack(cmd, mav.MAV_RESULT_ACCEPTED)
            hz = self.rates[spec.name]
            self._send(self.enc.message_interval_encode(spec.msgid, int(1e6 / hz) if hz else -1))
        elif cmd == mav.MAV_CMD_REQUEST_MESSAGE:
            msgid = int(m.param1)
            if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
                self._ack(cmd, mav.MAV_RESULT_ACCEPTED)
                self.heartbeat()
            elif msgid in STREAM_BY_ID and self._sample is not None:
                self._ack(cmd, mav.MAV_RESULT_ACCEPTED)
                self._send_stream(STREAM_BY_ID[msgid].name)
            else:
                self._ack(cmd, mav.MAV_RESULT_DENIED)
        else:
            self._ack(cmd, mav.MAV_RESULT_UNSUPPORTED)


def _param_name(raw: object) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).rstrip("\x00")


class _BoundedStamps(dict):
    """Signing stream timestamps, at most MAX_SIGNING_STREAMS per parser: a peer naming
    ever new streams in forged frames cannot grow them; the oldest stream is forgotten
    (its next frame must then be within a minute of the newest good timestamp)."""

    MAX_SIGNING_STREAMS = 64

    def __setitem__(self, key, value) -> None:
        if key not in self and len(self) >= self.MAX_SIGNING_STREAMS:
            del self[next(iter(self))]
        super().__setitem__(key, value)


def imu_trace_frames(t_s: Sequence[float], gyro_rad_s: Sequence[Sequence[float]],
                     accel_m_s2: Sequence[Sequence[float]] | None = None, *, sysid: int = 1,
                     compid: int = 1) -> list[tuple[float, bytes]]:
    """MAVLink 2 frames that put a recorded gyro trace on the wire as this vehicle would:
    one HIGHRES_IMU per sample (body rates rad/s, accelerations m/s^2 where recorded) and
    a HEARTBEAT (rocket, ACTIVE) every second, as (time s, frame bytes) in time order.
    A sample whose gyro is NaN (a dropout in the recording) is not sent; a NaN
    acceleration is sent as 0 with its fields_updated bits cleared (marked not valid)."""
    enc = mavlink2.MAVLink(None, srcSystem=sysid, srcComponent=compid)
    out: list[tuple[float, bytes]] = []
    t0 = float(t_s[0]) if len(t_s) else 0.0
    next_beat = t0
    for i, t in enumerate(t_s):
        t = float(t)
        if t >= next_beat:
            beat = enc.heartbeat_encode(mav.MAV_TYPE_ROCKET, mav.MAV_AUTOPILOT_GENERIC, 0, 0,
                                        mav.MAV_STATE_ACTIVE)
            out.append((t, bytes(beat.pack(enc))))
            next_beat += 1.0
        g = [float(v) for v in gyro_rad_s[i]]
        if any(math.isnan(v) for v in g):
            continue
        a = [float(v) for v in accel_m_s2[i]] if accel_m_s2 is not None else [math.nan] * 3
        fields = HIGHRES_FIELDS
        if any(math.isnan(v) for v in a):
            a, fields = [0.0, 0.0, 0.0], HIGHRES_FIELDS & ~0x7  # bits 0-2: x/y/z acc
        us = max(0, round((t - t0) * 1e6))
        msg = enc.highres_imu_encode(us, *a, *g, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, fields)
        out.append((t, bytes(msg.pack(enc))))
    return out

"""The emulator as a MAVLink vehicle: streams, parameters and commands over any links.

Uses the pymavlink dialect modules directly (never `mavutil`, which switches dialect
and protocol version through environment variables at import time). The concerns live
beside this module: `mavlink_streams` (what is sent periodically and when),
`mavlink_params` (the parameter table), `mavlink_requests` (commands and the requests
of a connecting ground station), `mavlink_ftp` (MAVFTP: the parameter file),
`mavlink_hil` (HIL messages), `mavlink_frames`
(encoders, sequence numbers, parsers, signing). This module routes messages between
them and the links.

Every link has its own encoder, so every frame on a link carries that link's next
sequence number; the recorder is a destination of its own (its frames form one
continuous sequence, so a playback of the recording is continuous too). Periodic
streams and events go to every link; the answer to a request goes to the link it came
from. Each (link, peer) gets its own parser, so partial frames from one peer cannot
corrupt another's.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict, deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v10 import common as mavlink1
from pymavlink.dialects.v20 import common as mavlink2

from telemetry import mavlink_requests as req
from telemetry.links import Link
from telemetry.mavlink_flight import GROUND_PHASES, home_position
from telemetry.mavlink_flight import heartbeat_mode as flight_mode
from telemetry.mavlink_frames import (
    BoundedStamps,
    Sequencer,
    imu_trace_frames,
    make_parser,
    signing_timestamp,
)
from telemetry.mavlink_ftp import FtpServer, pack_param_file
from telemetry.mavlink_params import (
    PARAM_VALUE_BYTES,
    PARAMS_PER_SERVICE,
    SCENARIO_PARAMS,
    LinkParams,
    ParamDef,
    ParamTable,
    param_name,
)
from telemetry.mavlink_streams import (
    DATA_STREAM_GROUPS,
    HEARTBEAT_HZ,
    HIGHRES_FIELDS,
    STREAM_BY_ID,
    STREAM_BY_NAME,
    STREAMS,
    StreamEncoder,
    StreamSchedule,
    StreamSpec,
    default_rates,
)

if TYPE_CHECKING:  # the models import scipy: the vehicle starts without them
    from sim.geodesy import LaunchSite
    from sim.instruments import ImuSample
    from sim.model import Observation
    from sim.sensor_faults import SensorFault
    from telemetry.attitude import Attitude
    from telemetry.flight_feed import FlightSample

mav = mavlink2  # constants are the same in both dialects

__all__ = [
    "DATA_STREAM_GROUPS", "HEARTBEAT_HZ", "HIGHRES_FIELDS", "MAX_PARSERS", "SCENARIO_PARAMS",
    "STREAMS", "STREAM_BY_ID", "STREAM_BY_NAME", "BoundedStamps", "LinkParams",
    "MavlinkVehicle", "ParamDef", "StreamSpec", "VehicleConfig", "default_rates",
    "imu_trace_frames", "mav", "param_name", "signing_timestamp",
]

MAX_PARSERS = 32  # bounded: a flood from many source ports evicts the oldest parsers
GYRO_BITS = mav.MAV_SYS_STATUS_SENSOR_3D_GYRO
ACCEL_BITS = mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
UINT16_MAX = 65535
FLIGHT_SENSOR_BITS = (mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                      | mav.MAV_SYS_STATUS_SENSOR_GPS)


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
    flight: bool = False  # a whole flight: position, GPS and air-data streams on


class MavlinkVehicle:
    """Answers ground stations and emits the streams on every link.

    on_param(field, value) -> bool applies a scenario parameter live (False = refused).
    on_frame(t_s, frame, name) sees every frame once, as recorded (the recorder's own
    sequence). log(text) reports events. sensor_faults: the run's sensor faults, whose
    windows clear SYS_STATUS health and are announced by STATUSTEXT. clock() gives Unix
    seconds for signing timestamps and SYSTEM_TIME (injectable: a seeded test must not
    depend on the wall clock).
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
        sensor_faults: Sequence[SensorFault] = (),
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.links = links
        self.config = config
        self.on_frame = on_frame
        self.log = log
        self.clock = clock
        dialect = mavlink2 if config.mavlink_version == 2 else mavlink1
        self.dialect = dialect
        # One encoder per link, one for the recorder (index len(links)).
        self.sequencer = Sequencer(len(links) + 1, config.mavlink_version, config.sysid,
                                   config.compid, signing_key=config.signing_key,
                                   link_id=config.signing_link_id, clock=clock)
        self.enc = self.sequencer.encoders[-1]  # builds messages (packing is per link)
        self._all = tuple(range(len(links) + 1))
        self.schedule = StreamSchedule(default_rates(config.hil, config.flight), self._frame_len,
                                       self._heartbeat_len())
        for name, hz in config.rates_hz:
            if name not in self.rates:
                raise ValueError(f"unknown stream {name!r} (known: {', '.join(self.rates)})")
            self.rates[name] = float(hz)
        self.table = ParamTable(STREAMS, scenario_values, self.rates, self.set_rate,
                                on_param=on_param, link_params=link_params, log=log)
        self.params = self.table.params
        self.param_index = self.table.index
        self.scenario_values = self.table.scenario_values
        self.ftp = FtpServer(lambda: pack_param_file(self.table.values()))
        self.state = mav.MAV_STATE_BOOT
        self.t_s = 0.0
        self._hb_index = -1
        self._sample: tuple[Observation, ImuSample, Attitude] | None = None
        self._parsers: OrderedDict[tuple[int, object], object] = OrderedDict()
        self._reply_to: tuple[int, ...] = self._all
        # Frames sent before a recorder is set (bounded), for set_recorder(); None when
        # on_frame is given here or set_recorder() was called.
        self._early: deque[tuple[float, bytes, str]] | None = (
            deque(maxlen=256) if on_frame is None else None)
        self._unix_at_boot = clock()
        self.streams = StreamEncoder(self.enc, self._unix_at_boot, self._status_message,
                                     lambda text: self.statustext(text,
                                                                  mav.MAV_SEVERITY_WARNING))
        self.sensor_faults = tuple(sensor_faults)
        self._faults_on: frozenset[int] = frozenset()
        self.gcs_last_seen: float | None = None
        self.gcs_seen_on: list[float | None] = [None] * len(links)  # monotonic s, per link
        self.counts: dict[str, int] = {}
        self.parse_errors = 0
        self.refused = 0
        self.bandwidth_notes: list[str] = []
        self._fit_bandwidth()

    # ----- parameters -------------------------------------------------------------

    @property
    def rates(self) -> dict[str, float]:
        """Current stream rates (Hz, 0 = off), by message name."""
        return self.schedule.rates

    @rates.setter
    def rates(self, value: dict[str, float]) -> None:
        # In place: the parameter table reads the same dict.
        new = dict(value)
        self.schedule.rates.clear()
        self.schedule.rates.update(new)

    @property
    def defaults(self) -> dict[str, float]:
        """The default stream rates (Hz) of this configuration."""
        return self.schedule.defaults

    def param_value(self, p: ParamDef) -> float:
        """Current value of a parameter as sent (float)."""
        return self.table.value(p)

    def _send_param(self, index: int, to: Iterable[int] | None = None) -> None:
        self._send(self.table.encode(self.enc, index), to)

    # ----- streams ----------------------------------------------------------------

    def set_rate(self, name: str, hz: float) -> None:
        """Set a stream's rate (Hz, 0 = off), effective from the next sample."""
        self.schedule.set_rate(name, hz, self.t_s)
        self._fit_bandwidth()
        self.schedule.set_rate(name, self.rates[name], self.t_s)

    def _frame_len(self, name: str) -> int:
        # Payload sizes with header and CRC (and signature when signing).
        msgtype = self.dialect.mavlink_map[STREAM_BY_NAME[name].msgid]
        extra = 12 if self.config.mavlink_version == 2 else 8
        if self.config.signing_key is not None:
            extra += 13
        return msgtype.unpacker.size + extra

    def _heartbeat_len(self) -> int:
        return self.dialect.mavlink_map[mav.MAVLINK_MSG_ID_HEARTBEAT].unpacker.size + 12

    def stream_bytes_per_s(self) -> float:
        """Bytes per second the configured streams and heartbeat need."""
        return self.schedule.bytes_per_s()

    def _fit_bandwidth(self) -> None:
        """Lower every stream rate in proportion when they do not fit a serial link."""
        note = self.schedule.fit([lk.bytes_per_s for lk in self.links if lk.bytes_per_s])
        if note is not None:
            self.bandwidth_notes.append(note)
            self.log(note)

    def set_state(self, state: int) -> None:
        """MAV_STATE_* for the heartbeat; a change is announced at once."""
        if state != self.state:
            self.state = state
            self.heartbeat()

    def heartbeat(self, to: Iterable[int] | None = None) -> None:
        base = mav.MAV_MODE_FLAG_HIL_ENABLED if self.config.hil else 0
        custom, state = 0, self.state
        fs = self.streams.flight
        if fs is not None:  # a whole flight: custom_mode is the flight phase (0-9)
            base |= mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
            if state == mav.MAV_STATE_ACTIVE:
                custom, state = flight_mode(int(fs.state.phase), mav.MAV_STATE_ACTIVE,
                                            mav.MAV_STATE_STANDBY)
            else:
                custom = int(fs.state.phase)
        self._send(
            self.enc.heartbeat_encode(
                mav.MAV_TYPE_ROCKET, mav.MAV_AUTOPILOT_GENERIC, base, custom, state
            ), to,
        )

    # ----- the whole flight (telemetry.mavlink_flight) ------------------------------

    def set_flight_home(self, site: LaunchSite) -> None:
        """The launch site is home: HOME_POSITION to every link now, to a ground station
        when its first heartbeat arrives, and on request (MAV_CMD_REQUEST_MESSAGE 242,
        MAV_CMD_GET_HOME_POSITION)."""
        self.streams.home = site
        self.send_home()

    def send_home(self, to: Iterable[int] | None = None) -> None:
        if self.streams.home is not None:
            self._send(home_position(self.enc, self.streams.home, round(self.t_s * 1e6)), to)

    def set_flight(self, fs: FlightSample) -> None:
        """The flight's state at the sample about to be sent; a new phase is announced
        by a heartbeat at once."""
        old = self.streams.flight
        self.streams.set_flight(fs)
        if old is None or old.state.phase != fs.state.phase:
            self.t_s = fs.state.t_s
            self.heartbeat()

    def on_sample(self, t_s: float, obs: Observation, rd: ImuSample, att: Attitude) -> None:
        """Emit whatever streams are due at simulated time `t_s` (s since boot)."""
        self.t_s = t_s
        self._sample = (obs, rd, att)
        if self.sensor_faults:
            self._fault_windows(t_s)
        idx = math.floor(t_s * HEARTBEAT_HZ + 1e-6)
        if idx > self._hb_index:
            self._hb_index = idx
            self.heartbeat()
        due = self.schedule.due
        for name in self.schedule.active():  # streams at rate 0 are never due
            if due(name, t_s):
                self._send_stream(name)

    def _send_stream(self, name: str, to: Iterable[int] | None = None) -> bool:
        if self._sample is None:
            if name not in ("SYS_STATUS", "EXTENDED_SYS_STATE", "SYSTEM_TIME"):
                return False
            msg = self.streams.encode(name, self.t_s, None, None)  # type: ignore[arg-type]
        else:
            _obs, rd, att = self._sample
            msg = self.streams.encode(name, self.t_s, rd, att)
        if msg is not None:
            self._send(msg, to)
        return True

    # ----- status -----------------------------------------------------------------

    def _fault_windows(self, t_s: float) -> None:
        on = frozenset(i for i, f in enumerate(self.sensor_faults) if f.touches(t_s))
        if on == self._faults_on:
            return
        for i in sorted(on - self._faults_on):
            self.statustext(f"sensor fault on: {self.sensor_faults[i].describe()}",
                            mav.MAV_SEVERITY_WARNING)
        for i in sorted(self._faults_on - on):
            self.statustext(f"sensor fault off: {self.sensor_faults[i].describe()}",
                            mav.MAV_SEVERITY_NOTICE)
        self._faults_on = on

    def sensor_health(self) -> int:
        """SYS_STATUS health bits: a sensor is unhealthy while a fault window on one of
        its channels is open, or while it reports no valid reading."""
        health = GYRO_BITS | ACCEL_BITS
        for i in self._faults_on:
            ch = self.sensor_faults[i].channel
            health &= ~(ACCEL_BITS if ch.startswith("accel") else GYRO_BITS)
        if self._sample is not None:
            rd = self._sample[1]
            if not (all(rd.gyro_valid) and rd.yaw_gyro_valid):
                health &= ~GYRO_BITS
            if not all(rd.accel_valid):
                health &= ~ACCEL_BITS
        return health

    def _status_message(self, name: str, _t_s: float, _rd: ImuSample | None):
        e = self.enc
        if name == "SYS_STATUS":
            present = GYRO_BITS | ACCEL_BITS
            health = self.sensor_health()
            fs = self.streams.flight
            if self.config.flight:  # a whole flight: magnetometer, barometer, GPS too
                present |= FLIGHT_SENSOR_BITS
                if fs is not None:  # barometer unhealthy while clipped, GPS without a fix
                    health |= (mav.MAV_SYS_STATUS_SENSOR_3D_MAG
                               | (0 if fs.baro.saturated
                                  else mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE)
                               | (mav.MAV_SYS_STATUS_SENSOR_GPS
                                  if fs.gps is not None and fs.gps.valid else 0))
            # Battery "not provided": voltage UINT16_MAX, current -1, remaining -1.
            return e.sys_status_encode(present, present, health, 0, UINT16_MAX,
                                       -1, -1, 0, 0, 0, 0, 0, 0)
        # A rocket after burnout is in the air (no VTOL state).
        landed = (mav.MAV_LANDED_STATE_IN_AIR if self.state == mav.MAV_STATE_ACTIVE
                  else mav.MAV_LANDED_STATE_UNDEFINED)
        fs = self.streams.flight
        if fs is not None and int(fs.state.phase) in GROUND_PHASES:  # pad, impact, end
            landed = mav.MAV_LANDED_STATE_ON_GROUND
        return e.extended_sys_state_encode(mav.MAV_VTOL_STATE_UNDEFINED, landed)

    def statustext(self, text: str, severity: int = mav.MAV_SEVERITY_INFO, *,
                   log: bool = True) -> None:
        """Send a STATUSTEXT (truncated to 50 chars) and log the full text (if `log`)."""
        if log:
            self.log(text)
        self._send(self.enc.statustext_encode(severity, text[:50].encode()))

    # ----- output -----------------------------------------------------------------

    def _send(self, msg, to: Iterable[int] | None = None) -> None:
        """Pack `msg` for each destination (all links and the recorder by default) with
        that destination's sequence number, and send it."""
        name = msg.get_type()
        self.counts[name] = self.counts.get(name, 0) + 1
        n = len(self.links)
        dests = self._all if to is None else to
        if self.on_frame is None and self._early is None:  # nothing records
            dests = [i for i in dests if i < n]
        for i, frame in self.sequencer.pack_for(msg, dests):
            if i < n:
                self.links[i].send(frame)
            elif self.on_frame is not None:
                self.on_frame(self.t_s, frame, name)
            elif self._early is not None:
                self._early.append((self.t_s, frame, name))

    def set_recorder(self, on_frame: Callable[[float, bytes, str], None] | None) -> None:
        """Who records the frames from now on (None: nobody). The frames sent before
        (the boot heartbeat goes out before the recording is open) are handed over
        first, so the recording holds every frame that went out."""
        early, self._early = self._early, None
        self.on_frame = on_frame
        if on_frame is not None and early:
            for t_s, frame, name in early:
                on_frame(t_s, frame, name)

    def _reply(self, msg) -> None:
        """Answer the request being handled: to its link (and to the recorder)."""
        self._send(msg, self._reply_to)

    # ----- input ------------------------------------------------------------------

    def _parser(self, key: tuple[int, object]):
        p = self._parsers.get(key)
        if p is None:
            p = make_parser(self.config.signing_key, self.clock)
            self._parsers[key] = p
            if len(self._parsers) > MAX_PARSERS:
                self._parsers.popitem(last=False)
        else:
            self._parsers.move_to_end(key)
        return p

    def service(self) -> None:
        """Read every link, answer what arrived, and send pending parameter values."""
        n = len(self.links)
        for i, link in enumerate(self.links):
            datagrams = getattr(link, "inner", link).datagrams
            for source, data in link.poll():
                parser = self._parser((i, source))
                if datagrams:
                    # A frame never spans datagrams: drop what a junk or truncated one left
                    # half-parsed (pymavlink's own reset of its input state, as in __init__).
                    parser.buf = bytearray()
                    parser.buf_index = 0
                    parser.expected_length = mavlink2.HEADER_LEN_V1 + 2
                    parser.have_prefix_error = False
                try:
                    msgs = parser.parse_buffer(data) or []
                except Exception:  # robust parsing still raises on some corrupt input
                    self.parse_errors += 1
                    continue
                self._reply_to = (i, n)
                try:
                    for m in msgs:
                        if m.get_type() == "BAD_DATA":
                            self.parse_errors += 1
                            continue
                        try:
                            self._handle(m, i)
                        except Exception as exc:  # a bad field value must not stop the vehicle
                            self.parse_errors += 1
                            self.log(f"ignored {m.get_type()}: {exc}")
                finally:
                    self._reply_to = self._all
        pending = self.table.pending
        for _ in range(PARAMS_PER_SERVICE):
            if not pending:
                break
            # On a slow serial line, wait for room rather than lose the list's values.
            if not all(lk.can_send(PARAM_VALUE_BYTES) for lk in self.links):
                break
            index, to = pending.popleft()
            self._send_param(index, to)

    def _for_us(self, m) -> bool:
        ts = getattr(m, "target_system", 0)
        tc = getattr(m, "target_component", 0)
        return ts in (0, self.config.sysid) and tc in (0, self.config.compid)

    def _authorised(self, m) -> bool:
        return self.config.signing_key is None or m.get_signed()

    def _handle(self, m, link_index: int) -> None:
        t = m.get_type()
        if m.get_srcSystem() == self.config.sysid and m.get_srcComponent() == self.config.compid:
            return  # our own frames echoed back
        if t == "HEARTBEAT":
            if m.type == mav.MAV_TYPE_GCS:
                first = self.gcs_seen_on[link_index] is None
                self.gcs_last_seen = time.monotonic()
                self.gcs_seen_on[link_index] = self.gcs_last_seen
                if first:  # a ground station connects: where home is
                    self.send_home(self._reply_to)
            return
        if not self._for_us(m):
            return
        if t == "PARAM_REQUEST_LIST":
            # Restart the list for this link; a flood of requests cannot grow the queue
            # past one list per link.
            to = self._reply_to
            rest = [(i, d) for i, d in self.table.pending if d != to]
            self.table.pending = deque(rest + [(i, to) for i in range(len(self.params))])
        elif t == "PARAM_REQUEST_READ":
            i = self.table.find(m)
            if i is not None:
                self._send_param(i, self._reply_to)
        elif t == "PARAM_SET":
            i = self.table.find(m)
            if i is None:
                return  # unknown name: nothing to answer with
            if not self._authorised(m):
                self.refused += 1
                self.log(f"refused unsigned PARAM_SET {self.params[i].name}")
            elif not self.table.set(self.params[i], float(m.param_value)):
                self.refused += 1
                self.log(f"refused PARAM_SET {self.params[i].name} = {m.param_value}")
            self._send_param(i)  # always answered, with the value in force, to every link
        elif t in ("COMMAND_LONG", "COMMAND_INT"):
            self._command(m)
        elif t == "REQUEST_DATA_STREAM":
            if not self._authorised(m):
                self.refused += 1
                return
            names = DATA_STREAM_GROUPS.get(m.req_stream_id, ())
            for n in names:
                if STREAM_BY_NAME[n].hil_only and not self.config.hil:
                    continue
                if STREAM_BY_NAME[n].flight_only and not self.config.flight:
                    continue
                self.set_rate(n, float(m.req_message_rate) if m.start_stop else 0.0)
        elif t == "MISSION_REQUEST_LIST":
            self._reply(self.enc.mission_count_encode(
                m.get_srcSystem(), m.get_srcComponent(), 0, getattr(m, "mission_type", 0)))
        elif t == "MISSION_CLEAR_ALL":
            self._reply(self.enc.mission_ack_encode(
                m.get_srcSystem(), m.get_srcComponent(), mav.MAV_MISSION_ACCEPTED,
                getattr(m, "mission_type", 0)))
        elif t == "MISSION_COUNT":  # an upload: this vehicle flies no mission
            self._reply(self.enc.mission_ack_encode(
                m.get_srcSystem(), m.get_srcComponent(), mav.MAV_MISSION_UNSUPPORTED,
                getattr(m, "mission_type", 0)))
        elif t == "TIMESYNC":
            if m.tc1 == 0:  # a request; tc1 != 0 is an answer to someone's request
                # Our clock: time since boot (simulated, as in every timestamp we send),
                # at least 1 ns so that the answer is never taken for a request.
                self._reply(self.enc.timesync_encode(max(1, round(self.t_s * 1e9)), m.ts1))
        elif t == "FILE_TRANSFER_PROTOCOL":
            peer = (link_index, m.get_srcSystem(), m.get_srcComponent())
            for payload in self.ftp.handle(peer, m.payload):
                self._reply(self.enc.file_transfer_protocol_encode(
                    0, m.get_srcSystem(), m.get_srcComponent(), payload))

    def _ack(self, m, result: int) -> None:
        self._reply(self.enc.command_ack_encode(m.command, result, 0, 0, m.get_srcSystem(),
                                                m.get_srcComponent()))

    def _command(self, m) -> None:
        cmd = m.command
        if not self._authorised(m):
            self.refused += 1
            self.log(f"refused unsigned {m.get_type()} {cmd}")
            self._ack(m, mav.MAV_RESULT_DENIED)
            return
        if cmd == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            spec = STREAM_BY_ID.get(int(m.param1))
            if spec is None:
                self._ack(m, mav.MAV_RESULT_DENIED)
                return
            us = m.param2
            if us == 0:
                hz = self.defaults[spec.name]
            elif us < 0:
                hz = 0.0
            else:
                # Within the SR_* parameter's range: an interval of 1e-45 us would give a
                # rate that no REAL32 PARAM_VALUE can carry (OverflowError when listed).
                hz = min(1e6 / us, self.table.maximum_of_stream(spec))
            self.set_rate(spec.name, hz)
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
        elif cmd == mav.MAV_CMD_GET_MESSAGE_INTERVAL:
            spec = STREAM_BY_ID.get(int(m.param1))
            if spec is None:
                self._ack(m, mav.MAV_RESULT_DENIED)
                return
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
            hz = self.rates[spec.name]
            self._reply(self.enc.message_interval_encode(spec.msgid,
                                                         int(1e6 / hz) if hz else -1))
        elif cmd == mav.MAV_CMD_REQUEST_MESSAGE:
            self._request_message(m, int(m.param1))
        elif cmd == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._request_message(m, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
        elif cmd == mav.MAV_CMD_REQUEST_PROTOCOL_VERSION:
            self._request_message(m, req.PROTOCOL_VERSION_ID)
        elif cmd == mav.MAV_CMD_GET_HOME_POSITION:  # deprecated, still sent by older tools
            self._request_message(m, mav.MAVLINK_MSG_ID_HOME_POSITION)
        else:
            self._ack(m, mav.MAV_RESULT_UNSUPPORTED)

    def _request_message(self, m, msgid: int) -> None:
        """MAV_CMD_REQUEST_MESSAGE: ACK, then the message, to the asking link."""
        if msgid == mav.MAVLINK_MSG_ID_HEARTBEAT:
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
            self.heartbeat(self._reply_to)
        elif msgid == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
            self._reply(req.autopilot_version(self.enc, self.config.sysid,
                                              self.config.mavlink_version))
        elif msgid == req.PROTOCOL_VERSION_ID:
            if self.config.mavlink_version != 2:
                # MAVLink 1 cannot carry message 300: the ground station stays on v1.
                self._ack(m, mav.MAV_RESULT_UNSUPPORTED)
                return
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
            self._reply(req.ProtocolVersionMessage())
        elif msgid == mav.MAVLINK_MSG_ID_HOME_POSITION and self.streams.home is not None:
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
            self.send_home(self._reply_to)
        elif msgid in STREAM_BY_ID and STREAM_BY_ID[msgid].flight_only and (
                self.streams.flight is None):
            self._ack(m, mav.MAV_RESULT_DENIED)  # no whole flight (yet): nothing to send
        elif msgid in STREAM_BY_ID and (self._sample is not None or STREAM_BY_ID[msgid].name
                                        in ("SYS_STATUS", "EXTENDED_SYS_STATE", "SYSTEM_TIME")):
            self._ack(m, mav.MAV_RESULT_ACCEPTED)
            self._send_stream(STREAM_BY_ID[msgid].name, self._reply_to)
        else:
            self._ack(m, mav.MAV_RESULT_DENIED)

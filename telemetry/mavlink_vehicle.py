"""The emulator as a MAVLink vehicle: streams, parameters and commands over any links.

Uses the pymavlink dialect modules directly (never `mavutil`, which switches dialect
and protocol version through environment variables at import time). The concerns live
beside this module: `mavlink_streams` (what is sent periodically and when),
`mavlink_params` (the parameter table), `mavlink_requests` (commands and the requests
of a connecting ground station), `mavlink_status` (sensor health, in the air or not),
`mavlink_ftp` (MAVFTP: the parameter file), `mavlink_hil` (HIL messages),
`mavlink_flight` (a whole flight's position, GPS and air data), `mavlink_frames`
(encoders, sequence numbers, parsers, signing). This module routes messages between
them and the links.

Every link has its own encoder, so every frame on a link carries that link's next
sequence number; the recorder is a destination of its own (its frames form one
continuous sequence, so a playback of the recording is continuous too). Periodic
streams and events go to every link; the answer to a request goes to the link it came
from. Each (link, peer) gets its own parser, so partial frames from one peer cannot
corrupt another's.

The run loop calls `on_sample` at every sample. Its common case, unsigned MAVLink 2
without a sensor dropout, sends ATTITUDE and HIGHRES_IMU from their packed fields
(`_send_fields`: no message object, the same frames and sequence numbers as `_send`);
everything else (other streams, replies, events, signing, MAVLink 1, dropouts) takes
`_send`.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v10 import common as mavlink1
from pymavlink.dialects.v20 import common as mavlink2

from telemetry.links import Link
from telemetry.mavlink_flight import heartbeat_mode as flight_mode
from telemetry.mavlink_flight import home_position
from telemetry.mavlink_frames import (
    MAX_PARSERS,
    BoundedStamps,
    PeerParsers,
    Sequencer,
    V2Frames,
    imu_trace_frames,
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
from telemetry.mavlink_requests import RequestAnswers
from telemetry.mavlink_status import SensorHealth, extended_sys_state, sys_status
from telemetry.mavlink_streams import (
    DATA_STREAM_GROUPS,
    FIELD_STREAMS,
    HEARTBEAT_HZ,
    HIGHRES_FIELDS,
    NO_SAMPLE_STREAMS,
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


class MavlinkVehicle(RequestAnswers):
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
        self._parsers = PeerParsers(config.signing_key, clock, MAX_PARSERS)
        self._reply_to: tuple[int, ...] = self._all
        # Frames sent before a recorder is set (bounded), for set_recorder(); None when
        # on_frame is given here or set_recorder() was called.
        self._early: deque[tuple[float, bytes, str]] | None = (
            deque(maxlen=256) if on_frame is None else None)
        self._unix_at_boot = clock()
        self.streams = StreamEncoder(self.enc, self._unix_at_boot, self._status_message,
                                     lambda text: self.statustext(text,
                                                                  mav.MAV_SEVERITY_WARNING))
        # The streams sent every sample, packed from their fields without a message object
        # (unsigned MAVLink 2: the same bytes); None: every frame by pymavlink's pack.
        self._fast: dict[str, V2Frames] | None = (
            {name: V2Frames(name, config.sysid, config.compid) for name in FIELD_STREAMS}
            if self.sequencer.fast else None)
        self.health = SensorHealth(sensor_faults)
        self.gcs_last_seen: float | None = None
        self.gcs_seen_on: list[float | None] = [None] * len(links)  # monotonic s, per link
        self.counts: dict[str, int] = {}
        self.parse_errors = 0
        self.refused = 0
        self.bandwidth_notes: list[str] = []
        self._fit_bandwidth()

    # ----- stream rates and parameters ---------------------------------------------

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

    def fields_ahead(self, t_s: float, rd: ImuSample, att: Attitude, every_hz: float
                     ) -> dict[str, bytes] | None:
        """The payload fields of the streams sent at `every_hz` or faster (every sample,
        or nearly), for a sample computed ahead of its deadline (telemetry.sample_prep,
        handed back to `on_sample`); None where there is nothing to compute ahead."""
        if self._fast is None:
            return None
        rates = self.schedule.rates
        names = [n for n in self._fast if rates.get(n, 0.0) >= every_hz]
        return self.streams.fields_ahead(names, t_s, rd, att) if names else None

    def on_sample(self, t_s: float, obs: Observation, rd: ImuSample, att: Attitude,
                  fields: dict[str, bytes] | None = None) -> None:
        """Emit whatever streams are due at simulated time `t_s` (s since boot).
        `fields`: payloads `fields_ahead` computed for this sample earlier."""
        self.t_s = t_s
        self._sample = (obs, rd, att)
        if self.health.faults:
            self._fault_windows(t_s)
        idx = math.floor(t_s * HEARTBEAT_HZ + 1e-6)
        if idx > self._hb_index:
            self._hb_index = idx
            self.heartbeat()
        due = self.schedule.due_now(t_s)  # streams at rate 0 are never due
        if not due:
            return
        # Without a dropout, the streams sent every sample skip the message objects.
        fast = self._fast if rd.all_valid else None
        for name in due:
            fmt = None if fast is None else fast.get(name)
            if fmt is not None:
                payload = None if fields is None else fields.get(name)
                self._send_fields(fmt, self.streams.fields(name, t_s, rd, att)
                                  if payload is None else payload)
            else:
                self._send_stream(name)

    def _send_stream(self, name: str, to: Iterable[int] | None = None) -> bool:
        if self._sample is None:
            if name not in NO_SAMPLE_STREAMS:
                return False
            msg = self.streams.encode(name, self.t_s, None, None)  # type: ignore[arg-type]
        else:
            _obs, rd, att = self._sample
            msg = self.streams.encode(name, self.t_s, rd, att)
        if msg is not None:
            self._send(msg, to)
        return True

    # ----- status -----------------------------------------------------------------

    @property
    def sensor_faults(self) -> tuple[SensorFault, ...]:
        """The run's sensor faults (telemetry.mavlink_status.SensorHealth's)."""
        return self.health.faults

    @sensor_faults.setter
    def sensor_faults(self, faults: Sequence[SensorFault]) -> None:
        # The run loop sets them once its instruments are built, before the first sample.
        self.health = SensorHealth(faults)

    def _fault_windows(self, t_s: float) -> None:
        for text, severity in self.health.update(t_s):
            self.statustext(text, severity)

    def sensor_health(self) -> int:
        """SYS_STATUS health bits (telemetry.mavlink_status) at the current sample."""
        return self.health.bits(None if self._sample is None else self._sample[1])

    def _status_message(self, name: str, _t_s: float, _rd: ImuSample | None):
        if name == "SYS_STATUS":
            return sys_status(self.enc, self.sensor_health(), self.config.flight,
                              self.streams.flight)
        return extended_sys_state(self.enc, self.state, self.streams.flight)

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

    def _send_fields(self, fmt: V2Frames, fields: bytes) -> None:
        """`_send` to every destination of a message packed as `fields` (unsigned MAVLink
        2 only: telemetry.mavlink_frames.V2Frames): the same frames, sequence numbers and
        counts, without a message object."""
        name = fmt.name
        counts = self.counts
        counts[name] = counts.get(name, 0) + 1
        links = self.links
        n = len(links)
        on_frame = self.on_frame
        early = self._early
        recording = on_frame is not None or early is not None
        frames = self.sequencer.pack_fields_for(fmt, fields, n + 1 if recording else n)
        for i in range(n):
            links[i].send(frames[i])
        if on_frame is not None:
            on_frame(self.t_s, frames[n], name)
        elif early is not None:
            early.append((self.t_s, frames[n], name))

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

    def service(self) -> None:
        """Read every link, answer what arrived, and send pending parameter values."""
        n = len(self.links)
        for i, link in enumerate(self.links):
            datagrams = getattr(link, "inner", link).datagrams
            for source, data in link.poll():
                msgs = self._parsers.parse((i, source), data, datagram=datagrams)
                if msgs is None:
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
            self.table.request_list(self._reply_to)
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
        else:
            self._answer_request(t, m, link_index)  # telemetry.mavlink_requests

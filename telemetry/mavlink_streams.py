"""The vehicle's periodic messages: which streams exist, their default rates, their
schedule on simulated time, and how one sample becomes each stream's message.

Streams are scheduled on simulated time (time since boot = simulated time, in every
timestamp), so `--speed 4` sends them four times as often per wall second, and
`--speed max` as fast as the simulation runs. A stream cannot be faster than the
sample rate: it is sent at most once per sample.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from telemetry import mavlink_flight as fl
from telemetry.mavlink_hil import G0_M_S2, INT16_MAX, hil_sensor, hil_state_quaternion

if TYPE_CHECKING:  # the models import scipy: not needed to put a frame on the wire
    from sim.geodesy import LaunchSite
    from sim.instruments import ImuSample
    from telemetry.attitude import Attitude
    from telemetry.flight_feed import FlightSample


@dataclass(frozen=True)
class StreamSpec:
    """One periodic message: its name, id, default rate (Hz) and rate parameter name."""

    name: str
    msgid: int
    default_hz: float
    param: str
    hil_only: bool = False
    flight_only: bool = False  # needs a whole flight (telemetry.mavlink_flight)


STREAMS: tuple[StreamSpec, ...] = (
    StreamSpec("SYSTEM_TIME", mav.MAVLINK_MSG_ID_SYSTEM_TIME, 1.0, "SR_SYSTEM_TIME"),
    StreamSpec("ATTITUDE", mav.MAVLINK_MSG_ID_ATTITUDE, 50.0, "SR_ATTITUDE"),
    StreamSpec("ATTITUDE_QUATERNION", mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION, 50.0, "SR_ATT_QUAT"),
    StreamSpec("HIGHRES_IMU", mav.MAVLINK_MSG_ID_HIGHRES_IMU, 100.0, "SR_HIGHRES_IMU"),
    StreamSpec("SCALED_IMU", mav.MAVLINK_MSG_ID_SCALED_IMU, 25.0, "SR_SCALED_IMU"),
    StreamSpec("SYS_STATUS", mav.MAVLINK_MSG_ID_SYS_STATUS, 1.0, "SR_SYS_STATUS"),
    StreamSpec("EXTENDED_SYS_STATE", mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 1.0, "SR_EXT_STATE"),
    StreamSpec("HIL_SENSOR", mav.MAVLINK_MSG_ID_HIL_SENSOR, 250.0, "SR_HIL_SENSOR", True),
    StreamSpec(
        "HIL_STATE_QUATERNION", mav.MAVLINK_MSG_ID_HIL_STATE_QUATERNION, 50.0, "SR_HIL_STATE_Q",
        True,
    ),
    # The whole flight (a scenario with flight = true): off without a trajectory.
    StreamSpec("GLOBAL_POSITION_INT", mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10.0,
               "SR_GLOBAL_POS", flight_only=True),
    StreamSpec("GPS_RAW_INT", mav.MAVLINK_MSG_ID_GPS_RAW_INT, 10.0, "SR_GPS_RAW",
               flight_only=True),
    StreamSpec("ALTITUDE", mav.MAVLINK_MSG_ID_ALTITUDE, 10.0, "SR_ALTITUDE", flight_only=True),
    StreamSpec("VFR_HUD", mav.MAVLINK_MSG_ID_VFR_HUD, 4.0, "SR_VFR_HUD", flight_only=True),
    StreamSpec("SCALED_PRESSURE", mav.MAVLINK_MSG_ID_SCALED_PRESSURE, 50.0, "SR_SCALED_PRESS",
               flight_only=True),
    StreamSpec("HIL_GPS", mav.MAVLINK_MSG_ID_HIL_GPS, 10.0, "SR_HIL_GPS", True, True),
)
FLIGHT_STREAMS = tuple(s.name for s in STREAMS if s.flight_only)
fl_names = frozenset(FLIGHT_STREAMS)
STREAM_BY_NAME = {s.name: s for s in STREAMS}
STREAM_BY_ID = {s.msgid: s for s in STREAMS}
HEARTBEAT_HZ = 1.0
# The streams that carry no sample: sent (and sent on request) before the first one.
NO_SAMPLE_STREAMS = ("SYS_STATUS", "EXTENDED_SYS_STATE", "SYSTEM_TIME")

# REQUEST_DATA_STREAM groups (deprecated protocol, still sent by older tools).
DATA_STREAM_GROUPS: dict[int, tuple[str, ...]] = {
    mav.MAV_DATA_STREAM_ALL: tuple(s.name for s in STREAMS),
    mav.MAV_DATA_STREAM_RAW_SENSORS: ("HIGHRES_IMU", "SCALED_IMU", "HIL_SENSOR",
                                      "SCALED_PRESSURE", "HIL_GPS"),
    mav.MAV_DATA_STREAM_EXTENDED_STATUS: ("SYSTEM_TIME", "SYS_STATUS", "EXTENDED_SYS_STATE",
                                          "GPS_RAW_INT"),
    mav.MAV_DATA_STREAM_POSITION: ("HIL_STATE_QUATERNION", "GLOBAL_POSITION_INT"),
    mav.MAV_DATA_STREAM_EXTRA1: ("ATTITUDE", "ATTITUDE_QUATERNION"),
    mav.MAV_DATA_STREAM_EXTRA2: ("VFR_HUD",),
    mav.MAV_DATA_STREAM_EXTRA3: ("ALTITUDE",),
}

HIGHRES_FIELDS = 0x3F  # xacc yacc zacc xgyro ygyro zgyro updated
# The streams StreamEncoder.fields packs without a message object (sent every sample).
FIELD_STREAMS = ("ATTITUDE", "HIGHRES_IMU")
BANDWIDTH_SHARE = 0.8  # of a serial line's byte rate the streams may use


def default_rates(hil: bool, flight: bool = False) -> dict[str, float]:
    """Default rate (Hz) of each stream; HIL messages are off unless `hil`, the flight's
    (position, GPS, air data) unless `flight`."""
    return {s.name: (s.default_hz if (hil or not s.hil_only) and (flight or not s.flight_only)
                     else 0.0) for s in STREAMS}


class StreamSchedule:
    """Stream rates (Hz, 0 = off) and which stream is due at a simulated time.

    The n-th message of a stream is due at n / hz: interval indices are compared, never
    accumulated, so a rate change or a late sample cannot drift the schedule.
    """

    def __init__(self, defaults: dict[str, float], frame_len: Callable[[str], int],
                 heartbeat_len: int) -> None:
        self.defaults = dict(defaults)
        self.rates = dict(defaults)
        self._frame_len = frame_len
        self._heartbeat_len = heartbeat_len
        self._last_index: dict[str, int] = {}
        self._snapshot: dict[str, float] = {}
        self._active: tuple[str, ...] = ()
        # Per active stream [name, hz, the interval index from which it is next due]:
        # rebuilt with the snapshot, so that a sample tests one product per stream.
        self._next: list[list] = []

    def active(self) -> tuple[str, ...]:
        """The streams with a rate above 0, in STREAMS order (what a sample checks)."""
        if self.rates != self._snapshot:  # a dict compare: the rates change rarely
            self._snapshot = dict(self.rates)
            self._active = tuple(s.name for s in STREAMS if self.rates.get(s.name, 0.0) > 0)
            last = self._last_index
            self._next = [[n, self.rates[n], -math.inf if last.get(n) is None else last[n] + 1]
                          for n in self._active]
        return self._active

    def due_now(self, t_s: float) -> list[str]:
        """The streams due at simulated time `t_s`, in STREAMS order (the run loop asks
        at every sample). The n-th message is due once floor(t_s * hz + 1e-6) reaches n
        (the 1e-6: a rounding of k / rate below k / hz must not hold it a sample): the
        index is compared with the last one sent, never accumulated."""
        self.active()
        out = []
        for entry in self._next:
            x = t_s * entry[1] + 1e-6
            if x >= entry[2]:  # floor(x) > last index, for an integer last index
                idx = math.floor(x)
                entry[2] = idx + 1
                name = entry[0]
                self._last_index[name] = idx
                out.append(name)
        return out

    def set_rate(self, name: str, hz: float, t_s: float) -> None:
        """Set a stream's rate from simulated time `t_s` on: the new schedule starts at
        its next multiple of the interval (no burst now)."""
        self.rates[name] = max(0.0, float(hz))
        self._last_index[name] = math.floor(t_s * self.rates[name] + 1e-6)
        self._snapshot = {}  # the next due_now rebuilds its table from _last_index

    def bytes_per_s(self) -> float:
        """Bytes per second the configured streams and heartbeat need."""
        return HEARTBEAT_HZ * self._heartbeat_len + sum(
            hz * self._frame_len(n) for n, hz in self.rates.items())

    def fit(self, limits: Sequence[float]) -> str | None:
        """Lower every stream rate in proportion when they do not fit the slowest of the
        bandwidth-limited links (bytes/s); returns a note saying so, or None."""
        if not limits:
            return None
        budget = BANDWIDTH_SHARE * min(limits)
        need = self.bytes_per_s()
        if need <= budget:
            return None
        hb = need - sum(hz * self._frame_len(n) for n, hz in self.rates.items())
        factor = max(0.0, (budget - hb)) / max(need - hb, 1e-9)
        for n in self.rates:
            self.rates[n] *= factor
        return (
            f"streams need {need:.0f} B/s but the slowest bandwidth-limited link carries "
            f"{min(limits):.0f} B/s: rates lowered by a factor {factor:.3f} to "
            + ", ".join(f"{n} {hz:.1f} Hz" for n, hz in self.rates.items() if hz > 0)
        )


class StreamEncoder:
    """Turns the current sample into each stream's message (None: nothing to send).

    Attitude: roll, pitch, yaw relative to the burnout flight path (see
    `telemetry.attitude`), not a NED attitude; rates and accelerations in the body frame
    (x along the rocket axis). `status(name, t_s, rd)` builds SYS_STATUS and
    EXTENDED_SYS_STATE; `warn(text)` reports a one-off problem (SCALED_IMU clipping).
    `flight` (the current `FlightSample`) and `home` (the launch site) feed the flight
    streams (`telemetry.mavlink_flight`); without them those streams send nothing.
    """

    def __init__(self, enc, unix_at_boot_s: float, status: Callable[..., object],
                 warn: Callable[[str], None]) -> None:
        self.enc = enc
        # The streams sent every sample: packed straight from their fields on MAVLink 2
        # (telemetry.mavlink_frames.FastMessage, the same bytes as pymavlink's).
        self._attitude = enc.attitude_encode
        self._highres_imu = enc.highres_imu_encode
        if isinstance(enc, mav.MAVLink):
            from telemetry.mavlink_frames import fast_message_type  # (it imports this module)

            self._attitude = fast_message_type("ATTITUDE")
            self._highres_imu = fast_message_type("HIGHRES_IMU")
        self.unix_at_boot_s = unix_at_boot_s
        self.status = status
        self.warn = warn
        self._clip_reported = False
        self._hil_first = True
        self.flight: FlightSample | None = None
        self.home: LaunchSite | None = None
        # A new barometer / magnetometer reading not yet carried by a HIL_SENSOR.
        self.baro_pending = False
        self.mag_pending = False
        self.highres_baro_pending = False
        # FIELD_STREAMS' payload structs (wire order = the constructor's for both).
        self._attitude_fields = mav.MAVLink_attitude_message.unpacker.pack
        self._highres_fields = mav.MAVLink_highres_imu_message.unpacker.pack

    def set_flight(self, fs: FlightSample) -> None:
        """The flight's state at the current sample."""
        self.flight = fs
        self.baro_pending |= fs.baro.updated
        self.highres_baro_pending |= fs.baro.updated
        self.mag_pending = True  # the magnetometer is read at every sample

    def encode_flight(self, name: str, t_s: float):
        """A flight stream's message (None without a flight)."""
        fs, e = self.flight, self.enc
        if fs is None:
            return None
        home_alt = self.home.altitude_m if self.home is not None else 0.0
        ms, us = round(t_s * 1e3), round(t_s * 1e6)
        if name == "GLOBAL_POSITION_INT":
            return fl.global_position_int(e, ms, fs, home_alt)
        if name == "GPS_RAW_INT":
            return fl.gps_raw_int(e, us, fs.gps)
        if name == "HIL_GPS":
            return fl.hil_gps(e, us, fs.gps)
        if name == "ALTITUDE":
            return fl.altitude(e, us, fs, home_alt)
        if name == "VFR_HUD":
            return fl.vfr_hud(e, fs)
        if name == "SCALED_PRESSURE":
            return fl.scaled_pressure(e, ms, fs)
        raise KeyError(name)  # pragma: no cover - STREAMS and this table are kept together

    def encode(self, name: str, t_s: float, rd: ImuSample, att: Attitude):
        e = self.enc
        ms = round(t_s * 1e3)
        us = round(t_s * 1e6)
        if name in ("SYS_STATUS", "EXTENDED_SYS_STATE"):
            return self.status(name, t_s, rd)
        if name == "SYSTEM_TIME":
            return e.system_time_encode(int((self.unix_at_boot_s + t_s) * 1e6), ms)
        if name in fl_names:
            return self.encode_flight(name, t_s)
        gyro = tuple(rd.gyro_rad_s)
        accel = tuple(rd.accel_m_s2)
        fields = HIGHRES_FIELDS
        if not rd.all_valid:  # a sensor dropout (sim.sensor_faults): those fields not updated
            fields = highres_imu_fields_updated(rd)
            gyro = tuple(v if ok else 0.0 for v, ok in zip(gyro, rd.gyro_valid, strict=True))
            accel = tuple(v if ok else 0.0 for v, ok in zip(accel, rd.accel_valid, strict=True))
            if name in ("HIGHRES_IMU", "HIL_SENSOR", "SCALED_IMU") and not fields:
                return None  # nothing to report: the IMU is silent
        gx, gy, gz = gyro
        if name == "ATTITUDE":
            return self._attitude(ms, att.roll_rad, att.pitch_rad, att.yaw_rad, gx, gy, gz)
        if name == "ATTITUDE_QUATERNION":
            return e.attitude_quaternion_encode(ms, *att.q, gx, gy, gz)
        if name == "HIGHRES_IMU":
            return self._highres_imu(*self._highres_values(us, gyro, accel, fields))
        if name == "SCALED_IMU":
            raw = [g * 1e3 for g in gyro] + [a / G0_M_S2 * 1e3 for a in accel]
            if fields != HIGHRES_FIELDS or not all(math.isfinite(v) for v in raw):
                return None  # int16 fields cannot say "missing" or NaN: skip the message
            clipped = [max(-INT16_MAX, min(INT16_MAX, round(v))) for v in raw]
            if not self._clip_reported and any(abs(v) > INT16_MAX for v in raw):
                self._clip_reported = True
                self.warn("SCALED_IMU clipped at int16 (+-32.767 rad/s, +-32.767 g); "
                          "use HIGHRES_IMU")
            gxi, gyi, gzi, axi, ayi, azi = clipped
            return e.scaled_imu_encode(ms, axi, ayi, azi, gxi, gyi, gzi, 0, 0, 0)
        if name == "HIL_SENSOR":
            first, self._hil_first = self._hil_first, False
            extra, bits = fl.hil_pressure_fields(self.flight, self.baro_pending,
                                                 self.mag_pending)
            self.baro_pending = self.mag_pending = False
            return hil_sensor(e, us, gyro, accel, fields | bits, first, extra)
        if name == "HIL_STATE_QUATERNION":
            return hil_state_quaternion(e, us, att.q, gyro, accel,
                                        fl.hil_state_position(self.flight))
        raise KeyError(name)  # pragma: no cover - STREAMS and this table are kept together

    def _highres_values(self, us: int, gyro: Sequence[float], accel: Sequence[float],
                        fields: int) -> tuple:
        """HIGHRES_IMU's field values, in order, to fields_updated (MAVLink 1's last;
        MAVLink 2 adds the IMU's id, 0 by default). In a whole flight it also carries the
        magnetometer and the barometer (bits 6-8 and 9-12, the barometer's on the first
        message after a conversion)."""
        extra, bits = fl.hil_pressure_fields(self.flight, self.highres_baro_pending,
                                             self.flight is not None)
        self.highres_baro_pending = False
        return (us, *accel, *gyro, *extra, fields | bits)

    def fields_ahead(self, names: Sequence[str], t_s: float, rd: ImuSample, att: Attitude
                     ) -> dict[str, bytes] | None:
        """`fields` of each of `names` for a sample whose deadline has not come
        (telemetry.sample_prep), where they depend on nothing but the sample: None in a
        whole flight (the barometer's flags change as it goes) or with a dropout."""
        if self.flight is not None or not rd.all_valid:
            return None
        return {name: self.fields(name, t_s, rd, att) for name in names}

    def fields(self, name: str, t_s: float, rd: ImuSample, att: Attitude) -> bytes:
        """A FIELD_STREAMS message's payload fields packed (the dialect's struct, wire
        order: telemetry.mavlink_frames.V2Frames), the values encode() gives it, for a
        sample without a dropout (`rd.all_valid`; encode() clears fields otherwise)."""
        g = rd.gyro_rad_s
        if name == "ATTITUDE":
            return self._attitude_fields(round(t_s * 1e3), att.roll_rad, att.pitch_rad,
                                         att.yaw_rad, g[0], g[1], g[2])
        if name == "HIGHRES_IMU":
            return self._highres_fields(*self._highres_values(  # and id 0 (MAVLink 2 only)
                round(t_s * 1e6), g, rd.accel_m_s2, HIGHRES_FIELDS), 0)
        raise KeyError(name)


def highres_imu_fields_updated(rd: ImuSample) -> int:
    """HIGHRES_IMU / HIL_SENSOR fields_updated bits 0-5 (x/y/z acc, x/y/z gyro): a bit
    set for each channel with a reading, cleared for each dropped one."""
    bits = 0
    for i, ok in enumerate((*rd.accel_valid, *rd.gyro_valid)):
        if ok:
            bits |= 1 << i
    return bits

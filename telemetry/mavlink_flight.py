"""The whole flight on MAVLink: position, altitude, air data, GPS, home, flight phase.

Built from a `telemetry.flight_feed.FlightSample` (the trajectory's truth, the
barometer and GPS models' readings). What each message carries:

- GLOBAL_POSITION_INT: the navigation solution a flight computer would report, here
  the trajectory's truth (position MSL, altitude above home, NED velocity). Its
  velocities are int16 cm/s: clipped at +-327.67 m/s (VFR_HUD and ALTITUDE carry the
  full speed and altitude as floats).
- GPS_RAW_INT / HIL_GPS: the GPS model's latest fix (`sim.sensors.gps`): fix type 0
  and unknown fields (UINT16_MAX, lat/lon 0) while the receiver has no fix (before
  its first epoch, and above the COCOM limits of the preset until it reacquires).
- ALTITUDE: altitude_monotonic is the barometric (pressure) altitude, altitude_amsl the
  truth's, local and relative above home; terrain and bottom clearance unknown (-1000,
  "values smaller than -1000 are unknown" is the spec's rule, so -1001).
- VFR_HUD: airspeed (air-relative), ground speed, heading, throttle (100 while a motor
  burns, else 0), altitude MSL, climb rate.
- SCALED_PRESSURE: the barometer model's reading (hPa, cdegC of the die); press_diff an
  ideal pitot's differential on the body axis (`flight_feed.pitot_differential_pa`).
- HIL_STATE_QUATERNION: besides the attitude (local NED) and the IMU, the truth's
  position (MSL), NED velocity, indicated (equivalent) and true airspeed.
- HOME_POSITION: the launch site.
- HEARTBEAT: custom_mode = the FlightPhase code (0-9, docs/flight.md) with
  MAV_MODE_FLAG_CUSTOM_MODE_ENABLED; system_status STANDBY on the pad and after
  impact or the end, ACTIVE in flight.
- HIL_SENSOR's pressure fields (abs_pressure hPa, diff_pressure hPa, pressure_alt m,
  temperature degC) and the magnetometer (gauss), with PX4's fields_updated bits
  (SimulatorMavlink.hpp SensorSource: MAG 6-8, BARO 9+11+12, DIFF_PRESS 10; PX4 takes a
  group only when all of its bits are set), each group set on the first HIL_SENSOR
  after a new reading of that sensor.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from sim.geodesy import LaunchSite
    from sim.sensors.gps import GpsFix
    from telemetry.flight_feed import FlightSample

INT16_MAX = 32767
UINT16_MAX = 65535
ALT_UNKNOWN_M = -1001.0  # ALTITUDE: "values smaller than -1000 should be interpreted as unknown"
GPS_SATELLITES_UNKNOWN = 255

FIELD_MAG = 0b111 << 6
FIELD_BARO = (1 << 9) | (1 << 11) | (1 << 12)
FIELD_DIFF_PRESS = 1 << 10

# FlightPhase code -> (name for STATUSTEXT, system status); codes as sim.trajectory.
PHASE_NAMES = ("pad", "first-stage boost", "coast", "second-stage boost", "burnout",
               "exo-atmospheric coast", "apogee", "descent", "impact", "end")
GROUND_PHASES = (0, 8, 9)  # PAD, IMPACT, END

# Flight events (sim.trajectory FlightEvent names) announced by STATUSTEXT.
EVENT_TEXT = {
    "liftoff": "liftoff",
    "separation": "stage {stage} separation",
    "ignition": "stage {stage} ignition",
    "burnout": "motor burnout",
    "atmosphere_exit": "exit from the atmosphere",
    "apogee": "apogee",
    "impact": "impact",
    "end": "end of the computed flight",
}


def deg_e7(deg: float) -> int:
    return round(deg * 1e7) if math.isfinite(deg) else 0


def clip_i16(v: float) -> int:
    return max(-INT16_MAX, min(INT16_MAX, round(v))) if math.isfinite(v) else 0


def clip_u16(v: float) -> int:
    return max(0, min(UINT16_MAX - 1, round(v))) if math.isfinite(v) else UINT16_MAX


def cdeg(rad: float) -> int:
    """Heading/course in centidegrees 0..35999 (UINT16_MAX unknown)."""
    if not math.isfinite(rad):
        return UINT16_MAX
    return round(math.degrees(rad) % 360.0 * 100.0) % 36000


def event_text(name: str, stage: int, t_s: float, alt_m: float) -> str:
    """STATUSTEXT of a flight event (under 50 characters)."""
    what = EVENT_TEXT.get(name, name).format(stage=stage)
    return f"{what} t={t_s:.2f}s alt={alt_m / 1e3:.1f}km"


def heartbeat_mode(phase: int, active_state: int, standby_state: int) -> tuple[int, int]:
    """(custom_mode, system_status) of a flight phase."""
    return phase, standby_state if phase in GROUND_PHASES else active_state


def global_position_int(e, ms: int, fs: FlightSample, home_alt_m: float):
    s = fs.state
    return e.global_position_int_encode(
        ms, deg_e7(s.lat_deg), deg_e7(s.lon_deg), round(s.alt_msl_m * 1e3),
        round((s.alt_msl_m - home_alt_m) * 1e3), clip_i16(s.vel_north_m_s * 100),
        clip_i16(s.vel_east_m_s * 100), clip_i16(-s.vel_up_m_s * 100),
        cdeg(math.atan2(s.vel_east_m_s, s.vel_north_m_s))
        if math.hypot(s.vel_east_m_s, s.vel_north_m_s) > 0.1 else UINT16_MAX)


RHO_SEA_LEVEL_KG_M3 = 1.225  # ISA sea-level density (ISO 2533): indicated = equivalent airspeed


def hil_state_position(fs: FlightSample | None) -> tuple[int, ...]:
    """HIL_STATE_QUATERNION's lat, lon (degE7), alt (mm MSL), vx, vy, vz (cm/s NED),
    ind_airspeed, true_airspeed (cm/s) of the flight's truth; zeros without a flight (the
    paper's burnout window has no trajectory). Indicated airspeed is the equivalent
    airspeed, true airspeed times sqrt(rho / rho_0)."""
    if fs is None:
        return (0,) * 8
    s = fs.state
    eas = s.airspeed_m_s * math.sqrt(max(s.density_kg_m3, 0.0) / RHO_SEA_LEVEL_KG_M3)
    return (deg_e7(s.lat_deg), deg_e7(s.lon_deg), round(s.alt_msl_m * 1e3),
            clip_i16(s.vel_north_m_s * 100), clip_i16(s.vel_east_m_s * 100),
            clip_i16(-s.vel_up_m_s * 100), clip_u16(eas * 100), clip_u16(s.airspeed_m_s * 100))


def _fix_fields(fix: GpsFix | None):
    if fix is None or not fix.valid:
        return (0, 0, 0, 0, UINT16_MAX, UINT16_MAX, UINT16_MAX, 0, 0, 0, UINT16_MAX,
                GPS_SATELLITES_UNKNOWN if fix is None else fix.satellites)
    return (fix.fix_type, deg_e7(fix.lat_deg), deg_e7(fix.lon_deg), round(fix.alt_msl_m * 1e3),
            clip_u16(fix.eph_m * 100), clip_u16(fix.epv_m * 100),
            clip_u16(fix.ground_speed_m_s * 100), clip_i16(fix.vel_north_m_s * 100),
            clip_i16(fix.vel_east_m_s * 100), clip_i16(fix.vel_down_m_s * 100),
            cdeg(fix.course_rad), fix.satellites)


def gps_raw_int(e, us: int, fix: GpsFix | None):
    ft, lat, lon, alt, eph, epv, vel, _vn, _ve, _vd, cog, sats = _fix_fields(fix)
    return e.gps_raw_int_encode(us, ft, lat, lon, alt, eph, epv, vel, cog, sats)


def hil_gps(e, us: int, fix: GpsFix | None):
    ft, lat, lon, alt, eph, epv, vel, vn, ve, vd, cog, sats = _fix_fields(fix)
    return e.hil_gps_encode(us, ft, lat, lon, alt, eph, epv, vel, vn, ve, vd, cog, sats)


def altitude(e, us: int, fs: FlightSample, home_alt_m: float):
    s = fs.state
    rel = s.alt_msl_m - home_alt_m
    return e.altitude_encode(us, fs.baro.altitude_m, s.alt_msl_m, rel, rel, ALT_UNKNOWN_M,
                             ALT_UNKNOWN_M)


def vfr_hud(e, fs: FlightSample):
    s = fs.state
    ground = math.hypot(s.vel_east_m_s, s.vel_north_m_s)
    heading = round(math.degrees(s.heading_rad) % 360.0) % 360
    return e.vfr_hud_encode(s.airspeed_m_s, ground, heading, 100 if s.thrust_n > 0 else 0,
                            s.alt_msl_m, s.vel_up_m_s)


def scaled_pressure(e, ms: int, fs: FlightSample):
    b = fs.baro
    return e.scaled_pressure_encode(ms, b.pressure_pa / 100.0, fs.diff_pressure_pa / 100.0,
                                    clip_i16(b.temperature_c * 100.0))


def home_position(e, site: LaunchSite, us: int):
    # Local position of home is the origin; q = identity (no approach vector). MAVLink 1
    # has no extension fields (time_usec is one): the v1 dialect's encoder lacks it.
    args = (deg_e7(site.latitude_deg), deg_e7(site.longitude_deg), round(site.altitude_m * 1e3),
            0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0)
    if "time_usec" in e.home_position_encode.__code__.co_varnames:
        return e.home_position_encode(*args, time_usec=us)
    return e.home_position_encode(*args)


def hil_pressure_fields(fs: FlightSample | None, baro_new: bool,
                        mag_new: bool) -> tuple[tuple[float, ...], int]:
    """HIL_SENSOR's (xmag, ymag, zmag, abs_pressure, diff_pressure, pressure_alt,
    temperature) and the fields_updated bits they add."""
    if fs is None:
        return (0.0,) * 7, 0
    b = fs.baro
    mag = tuple(v * 1e4 for v in fs.mag_t)  # T -> gauss
    bits = (FIELD_MAG if mag_new else 0) | (FIELD_BARO | FIELD_DIFF_PRESS if baro_new else 0)
    return (*mag, b.pressure_pa / 100.0, fs.diff_pressure_pa / 100.0, b.altitude_m,
            b.temperature_c), bits

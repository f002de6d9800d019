"""Hardware-in-the-loop messages: HIL_SENSOR (what a flight computer's IMU driver reads)
and HIL_STATE_QUATERNION (the ground truth), both in SI units in the body frame."""

from __future__ import annotations

import math

INT16_MAX = 32767
HIL_SENSOR_RESET = 1 << 31  # fields_updated bit 31: the simulation (re)started
G0_M_S2 = 9.80665  # standard gravity: the mg unit of the int16 fields


NO_MAG_BARO = (0.0,) * 7


def hil_sensor(enc, us: int, gyro_rad_s, accel_m_s2, fields: int, first: bool,
               mag_baro: tuple[float, ...] = NO_MAG_BARO):
    """HIL_SENSOR at `us` (us since boot); `first` sets the reset bit. `mag_baro`:
    xmag, ymag, zmag (gauss), abs_pressure, diff_pressure (hPa), pressure_alt (m),
    temperature (degC), zero without a whole flight (their fields_updated bits clear)."""
    bits = fields | (HIL_SENSOR_RESET if first else 0)
    return enc.hil_sensor_encode(us, *accel_m_s2, *gyro_rad_s, *mag_baro, bits)


def hil_state_quaternion(enc, us: int, q, gyro_rad_s, accel_m_s2,
                         position: tuple[int, ...] = (0,) * 8):
    """HIL_STATE_QUATERNION: attitude quaternion, body rates (rad/s), `position` (lat,
    lon degE7, alt mm, vx, vy, vz cm/s NED, indicated and true airspeed cm/s: a whole
    flight's truth, `mavlink_flight.hil_state_position`; zeros without a flight),
    accelerations in mg (int16, clipped; a NaN acceleration is sent as 0)."""
    mg = [max(-INT16_MAX, min(INT16_MAX, round(a / G0_M_S2 * 1e3))) if math.isfinite(a) else 0
          for a in accel_m_s2]
    return enc.hil_state_quaternion_encode(us, list(q), *gyro_rad_s, *position, *mg)

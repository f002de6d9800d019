"""The vehicle's health as SYS_STATUS and EXTENDED_SYS_STATE carry it: which sensors are
present and healthy (the run's sensor-fault windows, readings a dropout left invalid, a
whole flight's barometer and GPS), whether the rocket is in the air, and the STATUSTEXTs
announcing a fault window opening and closing.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mav

from telemetry.mavlink_flight import GROUND_PHASES

if TYPE_CHECKING:  # the models import scipy: the vehicle starts without them
    from sim.instruments import ImuSample
    from sim.sensor_faults import SensorFault
    from telemetry.flight_feed import FlightSample

GYRO_BITS = mav.MAV_SYS_STATUS_SENSOR_3D_GYRO
ACCEL_BITS = mav.MAV_SYS_STATUS_SENSOR_3D_ACCEL
UINT16_MAX = 65535
FLIGHT_SENSOR_BITS = (mav.MAV_SYS_STATUS_SENSOR_3D_MAG | mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                      | mav.MAV_SYS_STATUS_SENSOR_GPS)


class SensorHealth:
    """The run's sensor faults, which of their windows are open, and the health bits."""

    def __init__(self, sensor_faults: Sequence[SensorFault] = ()) -> None:
        self.faults = tuple(sensor_faults)
        self.open: frozenset[int] = frozenset()  # indices into `faults`

    def update(self, t_s: float) -> list[tuple[str, int]]:
        """Move to simulated time `t_s` (s): the (text, MAV_SEVERITY) of a STATUSTEXT for
        each window that opened (warning) or closed (notice) since the last call."""
        now = frozenset(i for i, f in enumerate(self.faults) if f.touches(t_s))
        if now == self.open:
            return []
        texts = [(f"sensor fault on: {self.faults[i].describe()}", mav.MAV_SEVERITY_WARNING)
                 for i in sorted(now - self.open)]
        texts += [(f"sensor fault off: {self.faults[i].describe()}", mav.MAV_SEVERITY_NOTICE)
                  for i in sorted(self.open - now)]
        self.open = now
        return texts

    def bits(self, rd: ImuSample | None) -> int:
        """SYS_STATUS health bits: a sensor is unhealthy while a fault window on one of
        its channels is open, or while it reports no valid reading (`rd`, if any)."""
        health = GYRO_BITS | ACCEL_BITS
        for i in self.open:
            ch = self.faults[i].channel
            health &= ~(ACCEL_BITS if ch.startswith("accel") else GYRO_BITS)
        if rd is not None:
            if not (all(rd.gyro_valid) and rd.yaw_gyro_valid):
                health &= ~GYRO_BITS
            if not all(rd.accel_valid):
                health &= ~ACCEL_BITS
        return health


def sys_status(enc, health: int, flight: bool, fs: FlightSample | None):
    """SYS_STATUS: the IMU's gyro and accelerometer, and in a whole flight (`flight`) the
    magnetometer, barometer and GPS too, healthy as `fs` says (barometer unhealthy while
    clipped, GPS without a fix). No battery."""
    present = GYRO_BITS | ACCEL_BITS
    if flight:
        present |= FLIGHT_SENSOR_BITS
        if fs is not None:
            health |= (mav.MAV_SYS_STATUS_SENSOR_3D_MAG
                       | (0 if fs.baro.saturated else mav.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE)
                       | (mav.MAV_SYS_STATUS_SENSOR_GPS
                          if fs.gps is not None and fs.gps.valid else 0))
    # Battery "not provided": voltage UINT16_MAX, current -1, remaining -1.
    return enc.sys_status_encode(present, present, health, 0, UINT16_MAX, -1, -1, 0, 0, 0, 0,
                                 0, 0)


def extended_sys_state(enc, state: int, fs: FlightSample | None):
    """EXTENDED_SYS_STATE: in the air while the vehicle is ACTIVE (`state`, MAV_STATE_*; a
    rocket after burnout, no VTOL state), on the ground in a flight's pad, impact and end
    phases, else undefined."""
    landed = (mav.MAV_LANDED_STATE_IN_AIR if state == mav.MAV_STATE_ACTIVE
              else mav.MAV_LANDED_STATE_UNDEFINED)
    if fs is not None and int(fs.state.phase) in GROUND_PHASES:
        landed = mav.MAV_LANDED_STATE_ON_GROUND
    return enc.extended_sys_state_encode(mav.MAV_VTOL_STATE_UNDEFINED, landed)

"""The one place where the model's samples become sensor readings, and the attitude reported.

`make_instruments(stepper, vehicle, scenario, preset)` wraps the Stepper so that
`first()` / `advance()` give (Observation, Readings) and `retune(model)` applies a
parameter change live. Without a preset the sensors are ideal: the gyro reads the
true angular rate at its station (rigid body rates plus the local bending rate), the
accelerometer the true specific force at its station (from the vehicle file), and the
yaw-gyro trace is the true yaw angle. With a preset (`--sensors mems-typical`) the
lead's `sim.instruments.InstrumentSuite` adds the sensor errors, every random draw
from one numpy Generator seeded with the scenario's seed. Both batch the readings
over the Stepper's samples ahead (one at a time costs about 0.1 ms).

Sensor faults (`sim.sensors.faults`, `make_instruments(..., faults=...)`) act on the
readings handed out, one sample at a time, after whichever sensors were built: outside
every fault window a sample costs one time comparison per fault and is handed out as
is. A dropout leaves NaN in the value and clears the channel's flag in
`Readings.gyro_valid` / `accel_valid` / `yaw_gyro_valid` (see docs/faults-sensors.md
for what an emitter does with them).

Attitude convention (MAVLink ATTITUDE and the MCAP /attitude channel): roll is the
roll angle wrapped to [-pi, pi], pitch and yaw are the aeroballistic pitch and yaw
angles r2, r3 of the observation. They are small angles relative to the burnout
flight path (the non-rolling aeroballistic frame), not a NED attitude. The
quaternion is built from the same Euler angles (ZYX order, as MAVLink defines it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from sim.instruments import (
    InstrumentedStepper,
    InstrumentSuite,
    gyro_truth,
    specific_force_at,
)
from sim.integrate import Stepper
from sim.model import AttitudeModel, Observation
from sim.scenario import Scenario
from sim.sensors.faults import SensorFault, SensorFaultInjector
from sim.vehicle import Vehicle

LOOKAHEAD = 32


@dataclass(frozen=True)
class Readings:
    """One sample's sensor outputs in the rolling body frame (x along the axis).

    gyro_rad_s: angular rate (x, y, z), rad/s. accel_m_s2: specific force (x, y, z),
    m/s^2, gravity excluded. yaw_gyro_rad: the yaw-gyro trace, the yaw angle a
    rate-integrating yaw gyro in the non-rolling frame reports, rad.

    gyro_valid, accel_valid (x, y, z) and yaw_gyro_valid: False where a sensor-fault
    dropout means there is no reading (its value is then NaN); True otherwise, including
    a NaN fault (the sensor did report, a NaN).
    """

    gyro_rad_s: tuple[float, float, float]
    accel_m_s2: tuple[float, float, float]
    yaw_gyro_rad: float
    gyro_valid: tuple[bool, bool, bool] = (True, True, True)
    accel_valid: tuple[bool, bool, bool] = (True, True, True)
    yaw_gyro_valid: bool = True

    @property
    def all_valid(self) -> bool:
        """Whether every channel has a reading (no dropout on this sample)."""
        return all(self.gyro_valid) and all(self.accel_valid) and self.yaw_gyro_valid

    def highres_imu_fields_updated(self) -> int:
        """HIGHRES_IMU / HIL_SENSOR fields_updated bits 0-5 (x/y/z acc, x/y/z gyro): a
        bit set for each channel with a reading, cleared for each dropped one."""
        bits = 0
        for i, ok in enumerate((*self.accel_valid, *self.gyro_valid)):
            if ok:
                bits |= 1 << i
        return bits


def ideal_readings(obs: Observation) -> Readings:
    """True body rates and mass-center specific force (rotated to body axes), yaw angle.

    The rigid, mass-center reading, without the instruments' stations: a reference
    for tests and for the naive benchmark loop.
    """
    phi = float(obs.roll_angle_rad)
    c, s = math.cos(phi), math.sin(phi)
    fy, fz = float(obs.specific_force_y_m_s2), float(obs.specific_force_z_m_s2)
    return Readings(
        (float(obs.body_rate_x_rad_s), float(obs.body_rate_y_rad_s),
         float(obs.body_rate_z_rad_s)),
        (float(obs.specific_force_x_m_s2), fy * c + fz * s, -fy * s + fz * c),
        float(obs.yaw_rad),
    )


class Instruments(Protocol):
    """A Stepper with sensors: samples and their readings, one at a time."""

    stepper: Stepper

    def first(self) -> tuple[Observation, Readings]: ...

    def advance(self) -> tuple[Observation, Readings]: ...

    def retune(self, model: AttitudeModel) -> None: ...


def _stack(samples: list[Observation]) -> Observation:
    return Observation(**{n: np.array([getattr(o, n) for o in samples], dtype=float)
                          for n in Observation.names()})


def _rows(gyro: np.ndarray, accel: np.ndarray, yaw: np.ndarray) -> list[Readings]:
    g, a, y = gyro.tolist(), accel.tolist(), np.asarray(yaw).tolist()
    return [Readings(tuple(g[i]), tuple(a[i]), y[i]) for i in range(len(y))]


class IdealInstruments:
    """Ideal sensors at the vehicle's instrument stations, batched over samples ahead."""

    def __init__(self, stepper: Stepper, accel_position_m: tuple[float, float, float]) -> None:
        self.stepper = stepper
        self.position = accel_position_m
        self._ahead: list[Readings] = []

    def _read(self, samples: list[Observation]) -> list[Readings]:
        o = _stack(samples)
        return _rows(gyro_truth(o), specific_force_at(o, self.position), o.yaw_rad)

    def first(self) -> tuple[Observation, Readings]:
        obs = self.stepper.observe()
        return obs, self._read([obs])[0]

    def advance(self) -> tuple[Observation, Readings]:
        if not self._ahead:
            self._ahead = self._read(self.stepper.peek(LOOKAHEAD))[::-1]
        obs = self.stepper.advance()
        return obs, self._ahead.pop()

    def retune(self, model: AttitudeModel) -> None:
        self.stepper.retune(model)  # drops the Stepper's samples ahead: drop ours too
        self._ahead.clear()


class SuiteInstruments:
    """The lead's InstrumentedStepper (sensor errors), converted to `Readings`."""

    def __init__(self, stepper: Stepper, suite: object) -> None:
        self.stepper = stepper
        self.inner = InstrumentedStepper(stepper, suite, lookahead=LOOKAHEAD)

    @staticmethod
    def _one(r) -> Readings:
        return _rows(r.gyro_rad_s, r.accel_m_s2, r.yaw_gyro_rad)[0]

    def first(self) -> tuple[Observation, Readings]:
        obs, r = self.inner.first()
        return obs, self._one(r)

    def advance(self) -> tuple[Observation, Readings]:
        obs, r = self.inner.advance()
        return obs, self._one(r)

    def retune(self, model: AttitudeModel) -> None:
        self.inner.retune(model)


class FaultedInstruments:
    """Any Instruments with sensor faults applied to the readings it hands out.

    One sample at a time, so a retune (which drops the samples computed ahead) needs
    nothing here: the faults' only state (what a `stuck` without a value holds) is
    taken from samples already handed out.
    """

    def __init__(self, inner: Instruments, faults: tuple[SensorFault, ...]) -> None:
        self.inner = inner
        self.stepper = inner.stepper
        self.faults = tuple(faults)
        self.injector = SensorFaultInjector(self.faults)
        self._skipped: Readings | None = None  # the last sample the fast path handed out

    def _apply(self, obs: Observation, rd: Readings) -> Readings:
        t = float(obs.t_s)
        if not self.injector.touches(t):
            self._skipped = rd
            return rd
        if self._skipped is not None:
            # The injector did not see it: tell it, for a `stuck` hold starting now.
            p = self._skipped
            self.injector.remember_previous(p.gyro_rad_s, p.accel_m_s2, p.yaw_gyro_rad)
            self._skipped = None
        x, valid = self.injector.apply_columns(
            (t,), [[*rd.gyro_rad_s, *rd.accel_m_s2, rd.yaw_gyro_rad]])
        r, v = x[0].tolist(), valid[0].tolist()
        return Readings((r[0], r[1], r[2]), (r[3], r[4], r[5]), r[6],
                        (v[0], v[1], v[2]), (v[3], v[4], v[5]), v[6])

    def first(self) -> tuple[Observation, Readings]:
        obs, rd = self.inner.first()
        return obs, self._apply(obs, rd)

    def advance(self) -> tuple[Observation, Readings]:
        obs, rd = self.inner.advance()
        return obs, self._apply(obs, rd)

    def retune(self, model: AttitudeModel) -> None:
        self.inner.retune(model)


def accel_position_m(vehicle: Vehicle) -> tuple[float, float, float]:
    """The accelerometer's position from the mass center, body frame (m)."""
    return (float(vehicle.cg_from_nose_m - vehicle.accel_station_m), 0.0, 0.0)


def make_instruments(stepper: Stepper, vehicle: Vehicle, scenario: Scenario,
                     preset: str | None, faults: tuple[SensorFault, ...] = ()) -> Instruments:
    """Sensors for a run: ideal (preset None) or a sensor preset seeded with scenario.seed,
    with `faults` applied to their readings (none: the sensors as they are).

    The scenario's own `sensor_faults` text is not read here: the caller parses it
    (`sim.sensors.faults.parse_sensor_faults`) and passes it in with any others.
    """
    inner: Instruments
    if preset is None:
        inner = IdealInstruments(stepper, accel_position_m(vehicle))
    else:
        suite = InstrumentSuite.from_preset(
            preset, scenario.rate_hz, np.random.default_rng(scenario.seed),
            accel_position_m=accel_position_m(vehicle),
            initial_roll_rad=scenario.roll_angle_rad, initial_yaw_rad=scenario.yaw_rad,
            origin="--sensors")
        inner = SuiteInstruments(stepper, suite)
    return FaultedInstruments(inner, faults) if faults else inner


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the ZYX rotation yaw, then pitch, then roll (rad)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@dataclass(frozen=True)
class Attitude:
    """Reported attitude (rad) and its quaternion (w, x, y, z); see the module docstring."""

    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    q: tuple[float, float, float, float]


def attitude_of(obs: Observation) -> Attitude:
    """The attitude MAVLink and MCAP report for an observation."""
    roll = wrap_pi(float(obs.roll_angle_rad))
    pitch, yaw = float(obs.pitch_rad), float(obs.yaw_rad)
    return Attitude(roll, pitch, yaw, euler_to_quaternion(roll, pitch, yaw))

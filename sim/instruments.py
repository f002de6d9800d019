"""What the instruments see: the model's motion turned into sensor inputs and readings.

The gyroscope senses the body rates in the rolling body frame (x forward along the
axis), plus the local bending rate at its station on an elastic vehicle. The
accelerometer at position r (body frame, m from the mass center) senses the specific
force there: the mass-center specific force of Eq. (2) plus the rigid-body terms
alpha x r + omega x (omega x r), plus the bending acceleration at its station. The
yaw-gyro trace is what a rate-integrating yaw gyro in the non-rolling frame reports, as
the paper's flight traces show: the measured body rates, turned back into the
non-rolling frame by the roll angle integrated from the measured roll rate, integrated
from the known attitude at burnout.
Sensor errors therefore show in it as drift, as they would in flight.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.errors import InputError
from sim.integrate import Stepper
from sim.model import AttitudeModel, Observation
from sim.sensors import Accelerometer, Gyroscope, PresetError, from_preset

Array = NDArray[np.float64]


def body_rates(o: Observation) -> Array:
    """Angular velocity of the rigid (mean) axes in the rolling body frame, (n, 3) rad/s."""
    return np.column_stack([o.body_rate_x_rad_s, o.body_rate_y_rad_s, o.body_rate_z_rad_s])


def _to_body(o: Observation, y: Array, z: Array) -> Array:
    """(0, y, z) in the aeroballistic frame, in the rolling body frame: (n, 3)."""
    c, s = np.cos(o.roll_angle_rad), np.sin(o.roll_angle_rad)
    return np.column_stack([np.zeros_like(y), y * c + z * s, -y * s + z * c])


def gyro_truth(o: Observation) -> Array:
    """What a gyro at the vehicle's gyro station turns at, body frame (n, 3) rad/s: the
    rigid body rates plus the local bending rate there (zero when rigid)."""
    return body_rates(o) + _to_body(o, o.elastic_pitch_rate_rad_s, o.elastic_yaw_rate_rad_s)


def body_angular_accel(o: Observation) -> Array:
    """Time derivative of `body_rates` (n, 3) rad/s^2.

    The body axes turn against the non-rolling ones at the roll rate p, so
    d/dt(w_by) = (w2' cos phi + w3' sin phi) + p w_bz and
    d/dt(w_bz) = (-w2' sin phi + w3' cos phi) - p w_by.
    """
    c, s = np.cos(o.roll_angle_rad), np.sin(o.roll_angle_rad)
    p = o.roll_rate_rad_s
    ay = o.pitch_accel_rad_s2 * c + o.yaw_accel_rad_s2 * s + p * o.body_rate_z_rad_s
    az = -o.pitch_accel_rad_s2 * s + o.yaw_accel_rad_s2 * c - p * o.body_rate_y_rad_s
    return np.column_stack([o.roll_accel_rad_s2, ay, az])


def specific_force_at(o: Observation, position_m: ArrayLike = (0.0, 0.0, 0.0)) -> Array:
    """Specific force (n, 3) m/s^2 in the body frame at `position_m` (body frame, from the
    mass center): f_cm + alpha x r + omega x (omega x r), plus the bending acceleration the
    model reports at its accelerometer station (zero when rigid). Gravity is not sensed."""
    f_cm = _to_body(o, o.specific_force_y_m_s2, o.specific_force_z_m_s2)
    f_cm[:, 0] = o.specific_force_x_m_s2
    r = np.broadcast_to(np.asarray(position_m, dtype=float), f_cm.shape)
    w = body_rates(o)
    rigid = f_cm + np.cross(body_angular_accel(o), r) + np.cross(w, np.cross(w, r))
    return rigid + _to_body(o, o.elastic_accel_y_m_s2, o.elastic_accel_z_m_s2)


@dataclass(frozen=True)
class Readings:
    """Instrument outputs on n samples.

    gyro (n, 3) rad/s, accel (n, 3) m/s^2 (body frame), yaw-gyro trace (n,) rad.
    """

    t_s: Array
    gyro_rad_s: Array
    accel_m_s2: Array
    yaw_gyro_rad: Array

    def columns(self) -> dict[str, Array]:
        """Named columns as the command line and the recorders write them."""
        out: dict[str, Array] = {}
        for i, axis in enumerate("xyz"):
            out[f"gyro_{axis}_rad_s"] = self.gyro_rad_s[:, i]
        for i, axis in enumerate("xyz"):
            out[f"accel_{axis}_m_s2"] = self.accel_m_s2[:, i]
        out["yaw_gyro_rad"] = self.yaw_gyro_rad
        return out

    def take(self, i: int) -> Readings:
        """Sample i as a one-sample Readings."""
        sl = slice(i, i + 1)
        return Readings(self.t_s[sl], self.gyro_rad_s[sl], self.accel_m_s2[sl],
                        self.yaw_gyro_rad[sl])


class InstrumentSuite:
    """A gyroscope and an accelerometer on the vehicle, plus the yaw-gyro trace.

    Streaming: successive `measure` calls continue where the last one stopped (sensor
    filters, random walks and the yaw integration carry over), so measuring a run in
    chunks gives the same numbers as measuring it whole.
    """

    def __init__(self, gyroscope: Gyroscope, accelerometer: Accelerometer, *,
                 accel_position_m: ArrayLike = (0.0, 0.0, 0.0), initial_roll_rad: float = 0.0,
                 initial_yaw_rad: float = 0.0, preset: str = "custom") -> None:
        if gyroscope.rate_hz != accelerometer.rate_hz:
            raise ValueError("gyroscope and accelerometer must sample at the same rate")
        self.gyroscope = gyroscope
        self.accelerometer = accelerometer
        self.accel_position_m = np.asarray(accel_position_m, dtype=float)
        self.preset = preset
        self.dt_s = 1.0 / gyroscope.rate_hz
        self._roll = float(initial_roll_rad)
        self._yaw = float(initial_yaw_rad)
        self._last: tuple[float, float] | None = None  # (roll rate, yaw rate) of the last sample

    @classmethod
    def from_preset(cls, name: str, rate_hz: float, rng: np.random.Generator, *,
                    accel_position_m: ArrayLike = (0.0, 0.0, 0.0),
                    initial_roll_rad: float = 0.0, initial_yaw_rad: float = 0.0,
                    origin: str = "--sensors") -> InstrumentSuite:
        """The preset's gyroscope and accelerometer sampled at `rate_hz`.

        Input problems (unknown preset, a band edge above the Nyquist frequency of
        `rate_hz`, ...) raise InputError naming `origin`.
        """
        try:
            imu = from_preset(name, rate_hz, rng)
        except PresetError as exc:
            raise InputError(f"{origin}: {exc}") from None
        except ValueError as exc:
            raise InputError(f"{origin} {name} at {rate_hz:g} Hz: {exc}") from None
        return cls(imu.gyroscope, imu.accelerometer, accel_position_m=accel_position_m,
                   initial_roll_rad=initial_roll_rad, initial_yaw_rad=initial_yaw_rad,
                   preset=name)

    def measure(self, o: Observation) -> Readings:
        """Readings for the samples of `o` (consecutive samples at the sensors' rate)."""
        accel_true = specific_force_at(o, self.accel_position_m)
        gyro = self.gyroscope.measure(o.t_s, gyro_truth(o), specific_force=accel_true)
        accel = self.accelerometer.measure(o.t_s, accel_true)
        return Readings(np.asarray(o.t_s, dtype=float), gyro, accel, self._yaw_trace(gyro))

    def _yaw_trace(self, gyro: Array) -> Array:
        # Trapezoidal integration of the measured roll rate (roll angle), then of the
        # measured yaw rate in the non-rolling frame. The first sample of a run is the
        # known initial attitude.
        n = gyro.shape[0]
        roll = np.empty(n)
        yaw = np.empty(n)
        for i in range(n):
            p_now = float(gyro[i, 0])
            if self._last is not None:
                self._roll += 0.5 * self.dt_s * (self._last[0] + p_now)
            c, s = np.cos(self._roll), np.sin(self._roll)
            yaw_rate = float(gyro[i, 1] * s + gyro[i, 2] * c)
            if self._last is not None:
                self._yaw += 0.5 * self.dt_s * (self._last[1] + yaw_rate)
            self._last = (p_now, yaw_rate)
            roll[i] = self._roll
            yaw[i] = self._yaw
        return yaw


class InstrumentedStepper:
    """A Stepper with instruments: `advance` returns the next (Observation, Readings).

    Readings are computed `lookahead` samples at a time from the Stepper's samples
    ahead (the sensors' chunked path costs some 20 times less per sample than one at a
    time). A retune drops what was computed ahead: the sensors are put back to their
    state at the start of the chunk and the samples already handed out are measured
    again (same numbers), so the stream is exactly what one-by-one stepping gives.
    """

    def __init__(self, stepper: Stepper, suite: InstrumentSuite, lookahead: int = 32) -> None:
        self.stepper = stepper
        self.suite = suite
        self.lookahead = lookahead
        self._ahead: list[Readings] = []
        self._handed: list[Observation] = []  # this chunk's samples already handed out
        self._snapshot = copy.deepcopy(suite)

    def first(self) -> tuple[Observation, Readings]:
        """The sample at t = 0; call once, before the first `advance`."""
        obs = self.stepper.observe()
        self._snapshot = copy.deepcopy(self.suite)
        self._handed = [obs]
        reading = self.suite.measure(_stack([obs]))
        return obs, reading

    def advance(self) -> tuple[Observation, Readings]:
        """The next sample and its readings."""
        if not self._ahead:
            self._snapshot = copy.deepcopy(self.suite)
            self._handed = []
            readings = self.suite.measure(_stack(self.stepper.peek(self.lookahead)))
            self._ahead = [readings.take(i) for i in range(self.lookahead - 1, -1, -1)]
        obs = self.stepper.advance()
        self._handed.append(obs)
        return obs, self._ahead.pop()

    def retune(self, model: AttitudeModel) -> None:
        """Apply new model parameters from the next sample on."""
        self.stepper.retune(model)
        self.suite = self._snapshot
        self._snapshot = copy.deepcopy(self.suite)
        if self._handed:
            self.suite.measure(_stack(self._handed))
        self._ahead.clear()
        self._handed = []


def _stack(samples: list[Observation]) -> Observation:
    return Observation(**{n: np.array([getattr(s, n) for s in samples])
                          for n in Observation.names()})

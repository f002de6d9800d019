"""The instrument pipeline: the model's motion turned into what the vehicle's sensors report.

Every path that produces sensor readings (`burnout simulate`, `burnout run`, `burnout
replay --scenario`) builds them here, with one call::

    instruments = build_instruments(vehicle, scenario, preset, seed)
    readings = instruments.measure(observation)            # a whole run, or
    stream = InstrumentedStepper(stepper, instruments)     # sample by sample

so the lever arm, the seed, the initial attitude and the scenario's sensor faults are
applied the same way everywhere, and a run measured whole, in chunks or one sample at a
time gives the same numbers bit for bit.

Physics. The gyroscope senses the body rates in the rolling body frame (x forward along
the axis), plus the local bending rate at its station on an elastic vehicle. The
accelerometer at position r (body frame, m from the mass center; `accel_position_m`)
senses the specific force there: the mass-center specific force of Eq. (2) plus the
rigid-body terms alpha x r + omega x (omega x r), plus the bending acceleration at its
station. The yaw-gyro trace is what a rate-integrating yaw gyro in the non-rolling frame
reports, as the paper's flight traces show: the measured body rates, turned back into the
non-rolling frame by the roll angle integrated from the measured roll rate, integrated
from the known attitude at burnout. Sensor errors therefore show in it as drift, as they
would in flight. Ideal instruments (no preset) read the truth at their stations and the
true yaw angle.

Sensor faults (`sim.sensor_faults`) act after the sensors, on the readings: the
scenario's ``sensor_faults`` first, then any extra ones the caller gives (so that an
extra ``stuck`` wins). A dropout leaves NaN in the value and clears the channel in
`Readings.valid`.
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.errors import InputError
from sim.integrate import Stepper
from sim.model import AttitudeModel, Observation
from sim.phases import run_phases
from sim.scenario import Scenario
from sim.sensor_faults import COLUMNS, SensorFault, SensorFaultInjector, parse_sensor_faults
from sim.sensors import IMU, Accelerometer, Gyroscope, PresetError, from_preset
from sim.sensors.base import SensorState
from sim.vehicle import Vehicle

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]
LOOKAHEAD = 32  # samples measured at once on the real-time path
# Readings turned into plain-float samples per phase of a stepper's chunk (sim.lookahead):
# about 1 us each.
STAGE_PIECE = 64
# What a consumer of an InstrumentedStepper computes ahead for each sample of a chunk, in
# the chunk's phases (the real-time loop's slack) rather than at the sample's deadline:
# (the chunk's Observation of (n,) arrays, its n readings oldest first) -> a generator
# that yields between its phases and returns one result per sample, oldest first.
Annotate = Callable[[Observation, "list[ImuSample]"], Generator[None, None, list]]


# ----------------------------------------------------------------------------- kinematics


def accel_position_m(vehicle: Vehicle) -> tuple[float, float, float]:
    """The accelerometer's position from the mass center, body frame (m): on the axis,
    forward of the mass center by the vehicle file's stations."""
    return (float(vehicle.cg_from_nose_m - vehicle.accel_station_m), 0.0, 0.0)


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


def _cross(a: Array, b: Array) -> Array:
    """a x b row by row, (n, 3): the arithmetic of `np.cross` (each component one product
    minus another, as it computes them), without its broadcasting and axis moves, which
    cost three times the products on a real-time chunk."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    np.subtract(a1 * b2, a2 * b1, out=out[:, 0])
    np.subtract(a2 * b0, a0 * b2, out=out[:, 1])
    np.subtract(a0 * b1, a1 * b0, out=out[:, 2])
    return out


def specific_force_at(o: Observation, position_m: ArrayLike = (0.0, 0.0, 0.0)) -> Array:
    """Specific force (n, 3) m/s^2 in the body frame at `position_m` (body frame, from the
    mass center): f_cm + alpha x r + omega x (omega x r), plus the bending acceleration the
    model reports at its accelerometer station (zero when rigid). Gravity is not sensed."""
    f_cm = _to_body(o, o.specific_force_y_m_s2, o.specific_force_z_m_s2)
    f_cm[:, 0] = o.specific_force_x_m_s2
    r = np.broadcast_to(np.asarray(position_m, dtype=float), f_cm.shape)
    w = body_rates(o)
    rigid = f_cm + _cross(body_angular_accel(o), r) + _cross(w, _cross(w, r))
    return rigid + _to_body(o, o.elastic_accel_y_m_s2, o.elastic_accel_z_m_s2)


def stack(samples: list[Observation]) -> Observation:
    """Consecutive one-sample Observations as one Observation of (n,) arrays."""
    return Observation(**{n: np.array([getattr(s, n) for s in samples], dtype=float)
                          for n in Observation.names()})


# ----------------------------------------------------------------------------- readings


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One sample of `Readings` as plain floats, for a consumer that handles one sample
    at a time (the run loop, the wire): gyro (x, y, z) rad/s and accel (x, y, z) m/s^2 in
    the rolling body frame, the yaw-gyro trace in rad, and each channel's validity (False
    where a dropout means there is no reading; the value is then NaN)."""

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


@dataclass(frozen=True)
class Readings:
    """What the instruments report on n samples: times t_s (n,) s, gyro (n, 3) rad/s and
    accel (n, 3) m/s^2 in the rolling body frame, the yaw-gyro trace (n,) rad, and the
    validity mask `valid` (n, 7) in `sim.sensor_faults.COLUMNS` order (gyro x, y, z,
    accel x, y, z, yaw gyro): False where a sensor-fault dropout removed the reading (its
    value is NaN too). A NaN fault is valid: the sensor did report, a NaN.
    """

    t_s: Array
    gyro_rad_s: Array
    accel_m_s2: Array
    yaw_gyro_rad: Array
    valid: Mask

    @classmethod
    def from_matrix(cls, t_s: ArrayLike, x: ArrayLike, valid: ArrayLike | None = None) -> Readings:
        """Readings from the (n, 7) matrix in `COLUMNS` order (validity: all, if None)."""
        m = np.asarray(x, dtype=float).reshape(-1, len(COLUMNS))
        v = (np.ones(m.shape, dtype=bool) if valid is None
             else np.asarray(valid, dtype=bool).reshape(m.shape))
        return cls(np.atleast_1d(np.asarray(t_s, dtype=float)), m[:, 0:3], m[:, 3:6], m[:, 6], v)

    def matrix(self) -> Array:
        """The readings as an (n, 7) matrix in `COLUMNS` order."""
        return np.column_stack([self.gyro_rad_s, self.accel_m_s2, self.yaw_gyro_rad])

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def columns(self) -> dict[str, Array]:
        """Named columns as the command line and the recorders write them (no validity:
        in a CSV a dropped reading is NaN, like a NaN fault)."""
        out: dict[str, Array] = {}
        for i, axis in enumerate("xyz"):
            out[f"gyro_{axis}_rad_s"] = self.gyro_rad_s[:, i]
        for i, axis in enumerate("xyz"):
            out[f"accel_{axis}_m_s2"] = self.accel_m_s2[:, i]
        out["yaw_gyro_rad"] = self.yaw_gyro_rad
        return out

    def samples(self) -> list[ImuSample]:
        """The n samples one by one, as plain floats."""
        x, v = self.matrix().tolist(), self.valid.tolist()
        return [ImuSample((r[0], r[1], r[2]), (r[3], r[4], r[5]), r[6],
                          (m[0], m[1], m[2]), (m[3], m[4], m[5]), m[6])
                for r, m in zip(x, v, strict=True)]


# ----------------------------------------------------------------------------- instruments


class InstrumentSuite:
    """A gyroscope and an accelerometer on the vehicle, the yaw-gyro trace, sensor faults.

    `gyroscope` and `accelerometer` None are ideal sensors (the truth at their stations,
    the true yaw angle for the trace); both or neither. Streaming: successive `measure`
    calls continue where the last one stopped (sensor filters, random walks, the yaw
    integration and the faults' held values carry over), so measuring a run in chunks
    gives the same numbers as measuring it whole. `state()` snapshots that state and
    `restore` puts it back (`copy.deepcopy` of the suite would too, some 20 times slower:
    most of it copying the sensors' random Generators).
    """

    def __init__(self, gyroscope: Gyroscope | None = None,
                 accelerometer: Accelerometer | None = None, *,
                 accel_position_m: ArrayLike = (0.0, 0.0, 0.0), initial_roll_rad: float = 0.0,
                 initial_yaw_rad: float = 0.0, faults: tuple[SensorFault, ...] = (),
                 preset: str | None = None) -> None:
        if (gyroscope is None) != (accelerometer is None):
            raise ValueError("give both a gyroscope and an accelerometer, or neither (ideal)")
        if gyroscope is not None and accelerometer is not None and (
                gyroscope.rate_hz != accelerometer.rate_hz):
            raise ValueError("gyroscope and accelerometer must sample at the same rate")
        self.gyroscope = gyroscope
        self.accelerometer = accelerometer
        self.accel_position_m = np.asarray(accel_position_m, dtype=float)
        self.preset = preset
        self.faults = tuple(faults)
        self._injector = SensorFaultInjector(self.faults) if self.faults else None
        self._roll = float(initial_roll_rad)
        self._yaw = float(initial_yaw_rad)
        self._last: tuple[float, float] | None = None  # (roll rate, yaw rate) of the last sample

    @classmethod
    def from_preset(cls, name: str, rate_hz: float, rng: np.random.Generator, *,
                    accel_position_m: ArrayLike = (0.0, 0.0, 0.0),
                    initial_roll_rad: float = 0.0, initial_yaw_rad: float = 0.0,
                    faults: tuple[SensorFault, ...] = ()) -> InstrumentSuite:
        """The preset's gyroscope and accelerometer sampled at `rate_hz`.

        Input problems (unknown preset, a band edge above the Nyquist frequency of
        `rate_hz`, ...) raise InputError with origin ``"preset"`` (the argument).
        """
        try:
            imu: IMU = from_preset(name, rate_hz, rng)
        except PresetError as exc:
            raise InputError(str(exc), origin="preset") from None
        except ValueError as exc:
            raise InputError(f"{name} at {rate_hz:g} Hz: {exc}", origin="preset") from None
        return cls(imu.gyroscope, imu.accelerometer, accel_position_m=accel_position_m,
                   initial_roll_rad=initial_roll_rad, initial_yaw_rad=initial_yaw_rad,
                   faults=faults, preset=name)

    @property
    def ideal(self) -> bool:
        """Whether the sensors are ideal (no preset)."""
        return self.gyroscope is None

    def state(self) -> SuiteState:
        """The streaming state now (sensors, yaw integration, faults), for `restore`."""
        return SuiteState(
            None if self.gyroscope is None else self.gyroscope.state(),
            None if self.accelerometer is None else self.accelerometer.state(),
            self._roll, self._yaw, self._last,
            None if self._injector is None else self._injector.state())

    def restore(self, state: SuiteState) -> None:
        """Put the suite back to `state` (from `state()` on this suite): the next `measure`
        gives what it gave after `state()` was taken, every random draw included."""
        if self.gyroscope is not None and state.gyroscope is not None:
            self.gyroscope.restore(state.gyroscope)
        if self.accelerometer is not None and state.accelerometer is not None:
            self.accelerometer.restore(state.accelerometer)
        self._roll, self._yaw, self._last = state.roll_rad, state.yaw_rad, state.last
        if self._injector is not None and state.faults is not None:
            self._injector.restore(state.faults)

    def measure(self, o: Observation) -> Readings:
        """Readings for the samples of `o` (consecutive samples at the sensors' rate)."""
        return run_phases(self.measure_phases(o))

    def measure_phases(self, o: Observation) -> Generator[None, None, Readings]:
        """`measure` in phases (sim.phases): with sensors, the true values at the
        stations, then each sensor's three (`measure_phases`: element, band, the rest),
        the gyroscope's last with the accelerometer's first, the accelerometer's last
        with the yaw trace and the faults: six phases of some 20-60 us on a real-time
        chunk of 128 samples on the project's VM, where the whole call was 0.65 ms;
        ideal sensors in one. Each sensor draws from its own random streams, so the
        readings are `measure`'s whatever runs between phases."""
        t = np.atleast_1d(np.asarray(o.t_s, dtype=float))
        accel_true = specific_force_at(o, self.accel_position_m)
        if self.gyroscope is None or self.accelerometer is None:
            gyro, accel = gyro_truth(o), accel_true
            yaw = np.atleast_1d(np.asarray(o.yaw_rad, dtype=float))
        else:
            gyro_true = gyro_truth(o)
            yield
            # The sensors' phases, the accelerometer's first beside the gyroscope's
            # last (the shortest two); each sensor has its own random streams.
            gyro_phases = self.gyroscope.measure_phases(t, gyro_true,
                                                        specific_force=accel_true)
            next(gyro_phases)
            yield
            next(gyro_phases)
            yield
            gyro = run_phases(gyro_phases)
            accel_phases = self.accelerometer.measure_phases(t, accel_true)
            next(accel_phases)
            yield
            next(accel_phases)
            yield
            accel = run_phases(accel_phases)
            yaw = self._yaw_trace(gyro)
        x = np.column_stack([gyro, accel, yaw])
        if self._injector is None:
            return Readings.from_matrix(t, x)
        x, valid = self._injector.apply_columns(t, x)
        return Readings.from_matrix(t, x, valid)

    def _yaw_trace(self, gyro: Array) -> Array:
        # Trapezoidal integration of the measured roll rate (roll angle), then of the
        # measured yaw rate in the non-rolling frame. The first sample of a run is the
        # known initial attitude. Each recurrence x_k = x_(k-1) + h (r_(k-1) + r_k) is a
        # cumulative sum (np.cumsum adds one term at a time, in order), so the numbers
        # are those of the sample-by-sample loop, whatever the chunks.
        n = gyro.shape[0]
        if n == 0:
            return np.empty(0)
        h = 0.5 * (1.0 / self.gyroscope.rate_hz)  # type: ignore[union-attr]
        roll_rate = gyro[:, 0]
        roll = self._integrate(self._roll, roll_rate, None if self._last is None
                               else self._last[0], h)
        yaw_rate = gyro[:, 1] * np.sin(roll) + gyro[:, 2] * np.cos(roll)
        yaw = self._integrate(self._yaw, yaw_rate, None if self._last is None
                              else self._last[1], h)
        self._roll, self._yaw = float(roll[-1]), float(yaw[-1])
        self._last = (float(roll_rate[-1]), float(yaw_rate[-1]))
        return yaw

    @staticmethod
    def _integrate(start: float, rate: Array, last_rate: float | None, h: float) -> Array:
        """The trapezoid's running integral at each sample of `rate` (n,) from `start`
        at the sample before (the rate there `last_rate`); with no sample before (None),
        `start` is the value at the first sample."""
        if last_rate is None:
            terms = np.empty(rate.shape[0])
            terms[0] = start
            np.multiply(h, rate[:-1] + rate[1:], out=terms[1:])
            return np.cumsum(terms)
        terms = np.empty(rate.shape[0] + 1)
        terms[0] = start
        terms[1] = last_rate
        terms[2:] = rate[:-1]
        terms[1:] += rate
        terms[1:] *= h
        return np.cumsum(terms)[1:]


@dataclass(frozen=True)
class SuiteState:
    """An `InstrumentSuite`'s streaming state (`state()`, `restore`): each sensor's (None
    when ideal), the yaw trace's roll and yaw angles (rad) and the last sample's (roll
    rate, yaw rate) in rad/s (None before the first), the faults' (None without)."""

    gyroscope: SensorState | None
    accelerometer: SensorState | None
    roll_rad: float
    yaw_rad: float
    last: tuple[float, float] | None
    faults: tuple[dict[int, Array], Array | None] | None


def build_instruments(vehicle: Vehicle, scenario: Scenario, preset: str | None,
                      seed: int | None = None,
                      extra_faults: str | tuple[SensorFault, ...] = ()) -> InstrumentSuite:
    """The vehicle's instruments for a run of `scenario`: the one constructor.

    `preset` None gives ideal sensors; else the sensor preset (a packaged name or a preset
    file) sampled at the scenario's rate, every random draw from one Generator seeded
    with `seed` (default: the scenario's seed). The accelerometer sits where the vehicle
    file puts it (`accel_position_m`); the yaw-gyro trace starts at the scenario's
    initial roll and yaw. The scenario's `sensor_faults` are applied, then
    `extra_faults` (spec text, InputError origin ``"extra_faults"``, or parsed faults).
    """
    faults = parse_sensor_faults(scenario.sensor_faults, f"scenario '{scenario.name}'",
                                 "sensor_faults")
    if isinstance(extra_faults, str):
        faults += parse_sensor_faults(extra_faults, "extra_faults")
    else:
        faults += tuple(extra_faults)
    position = accel_position_m(vehicle)
    if preset is None:
        return InstrumentSuite(accel_position_m=position, faults=faults)
    rng = np.random.default_rng(scenario.seed if seed is None else seed)
    return InstrumentSuite.from_preset(preset, scenario.rate_hz, rng, accel_position_m=position,
                                   initial_roll_rad=scenario.roll_angle_rad,
                                   initial_yaw_rad=scenario.yaw_rad, faults=faults)


# ----------------------------------------------------------------------------- streaming


class InstrumentedStepper:
    """A Stepper with instruments: `first` / `advance` give the next (Observation,
    ImuSample), `retune(model)` applies new model parameters from the next sample on.

    Readings are computed a chunk at a time (the sensors' chunked path costs some 20
    times less per sample than one at a time). On a stepper with a per-chunk stage
    (sim.lookahead: `Stepper`, `TwoBodyStepper`) they are measured as the stepper's
    stage, right after each chunk of samples is computed: in phases in the real-time
    loop's slack, when it prefetches. Other steppers (a precomputed flight) are measured
    `lookahead` samples at a time from `peek`. A retune drops what was computed ahead:
    the instruments are put back to their state at the start of the current chunk and
    the samples already handed out are measured again (same numbers), so the stream is
    exactly what one-by-one stepping, or one `measure` of the whole run, gives.
    """

    def __init__(self, stepper: Stepper, instruments: InstrumentSuite,
                 lookahead: int = LOOKAHEAD, annotate: Annotate | None = None) -> None:
        self.stepper = stepper
        self.instruments = instruments
        self.lookahead = lookahead
        # What the consumer computes ahead for each sample (see `Annotate`); its result for
        # the sample `advance` just gave, None where there is none (`first`, no stage).
        self._annotate = annotate
        self.annotation: object = None
        self._ahead: list[ImuSample] = []
        self._handed: list[Observation] = []  # this chunk's samples already handed out
        self._snapshot = instruments.state()
        # The instruments' state before each chunk the stage measured, by the chunk's first
        # sample index (handed over when that sample is reached).
        self._snapshots: dict[int, SuiteState] = {}
        self._staged = hasattr(stepper, "set_stage")
        if self._staged:
            stepper.set_stage(self._measure_chunk)

    def _measure_chunk(self, first_index: int, o: Observation
                       ) -> Generator[None, None, list]:
        """The stepper's stage: the readings of one chunk of samples (oldest first), in
        phases: the instruments' snapshot, the whole chunk's `measure` in its phases
        (`InstrumentSuite.measure_phases`: by instrument, not by samples, as most of a
        sensor's call is its fixed cost), then the samples as plain floats
        `STAGE_PIECE` at a time (the same values)."""
        self._snapshots[first_index] = self.instruments.state()
        yield
        # Contiguous float arrays, as `stack` builds them: the same arithmetic.
        readings = yield from self.instruments.measure_phases(Observation(
            *[np.ascontiguousarray(getattr(o, f), dtype=float) for f in Observation.names()]))
        out: list[ImuSample] = []
        for lo in range(0, len(readings), STAGE_PIECE):
            yield
            hi = lo + STAGE_PIECE
            out += Readings(readings.t_s[lo:hi], readings.gyro_rad_s[lo:hi],
                            readings.accel_m_s2[lo:hi], readings.yaw_gyro_rad[lo:hi],
                            readings.valid[lo:hi]).samples()
        if self._annotate is None:
            return out
        notes = yield from self._annotate(o, out)
        return list(zip(out, notes, strict=True))

    def first(self) -> tuple[Observation, ImuSample]:
        """The sample at t = 0; call once, before the first `advance`."""
        obs = self.stepper.observe()
        self._snapshot = self.instruments.state()
        self._handed = [obs]
        self.annotation = None
        return obs, self.instruments.measure(stack([obs])).samples()[0]

    def prime(self) -> None:
        """Compute the first chunk now (after `first`, before a real-time start), so that
        sample 1's deadline does not pay it."""
        self.stepper.peek(1)
        if not self._staged:
            self._measure_ahead()

    def _measure_ahead(self) -> None:
        """Measure the next chunk now, if none is measured (the path without a stage)."""
        if not self._staged and not self._ahead:
            self._snapshot = self.instruments.state()
            self._handed = []
            readings = self.instruments.measure(stack(self.stepper.peek(self.lookahead)))
            self._ahead = readings.samples()[::-1]

    def work(self, time_left: Callable[[], float]) -> bool:
        """Compute the next chunk's phases in the caller's slack (sim.lookahead
        `LookAheadBuffer.work`: `time_left()` is the slack in s); True if a phase ran.
        A no-op on a stepper without a per-chunk stage."""
        return bool(self._staged and self.stepper.work(time_left))

    def advance(self) -> tuple[Observation, ImuSample]:
        """The next sample and its readings."""
        if self._staged:
            obs = self.stepper.advance()
            snapshot = self._snapshots.pop(self.stepper.index, None)
            if snapshot is not None:  # the first sample of a chunk
                self._snapshot = snapshot
                self._handed = []
            self._handed.append(obs)
            if self._annotate is None:
                return obs, self.stepper.extra  # type: ignore[return-value]
            pair: tuple[ImuSample, object] = self.stepper.extra  # type: ignore[assignment]
            rd, self.annotation = pair
            return obs, rd
        self._measure_ahead()
        obs = self.stepper.advance()
        self._handed.append(obs)
        return obs, self._ahead.pop()

    def retune(self, model: AttitudeModel) -> None:
        """Apply new model parameters from the next sample on."""
        self.stepper.retune(model)  # drops what is ahead (and waits for the worker)
        self._snapshots.clear()
        self.instruments.restore(self._snapshot)  # the snapshot stays this state's
        if self._handed:
            self.instruments.measure(stack(self._handed))
        self._ahead.clear()
        self._handed = []

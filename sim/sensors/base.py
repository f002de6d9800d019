"""The signal chain shared by the gyroscope and the accelerometer.

Order of operations, per sample, as in a real part:

1. ``diag(1 + scale_factor_error) @ (I + M) @ true``: the sensing axes are not the
   body axes (misalignment) and each channel's gain is off (scale factor); the gain
   acts on what the misaligned axis picks up, so scale comes after misalignment.
2. ``+ constant_bias + random-walk bias``: offsets of the sensing element.
3. ``+ G @ specific_force`` (gyroscope only): g-sensitivity of the element.
4. band filter: the element's and front end's transfer function. It acts on
   everything the element produces, so a high-passed (AC-coupled) sensor loses its DC
   offset and slow drift exactly as a piezoelectric accelerometer does.
5. ``+ white noise``: electronic noise added after the band, so the configured
   density is the density at the output over the whole Nyquist band, which is how
   datasheets quote it and what an Allan-deviation test of the output measures.
6. saturation: clip to +-measurement_range (the converter's full scale).
7. quantisation: round to the nearest multiple of resolution, never past full scale.

A sensor is a streaming object: `measure` and `step` both advance the same state
(filter memory, random-walk bias, random streams), so ``measure`` over a record equals
``step`` sample by sample from a fresh sensor built with the same seed, and successive
``measure`` calls on consecutive chunks equal one call on the whole record.
"""

from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass
from typing import ClassVar, Self

import numpy as np

from sim.phases import run_phases
from sim.sensors.filters import BandFilter
from sim.sensors.noise import NoiseModel, NoiseState
from sim.sensors.spec import SensorSpec


@dataclass(frozen=True)
class SensorState:
    """An `InertialSensor`'s streaming state: the band filter's memory (None before the
    first sample or without a band) and the noise model's state."""

    filter: np.ndarray | None
    noise: NoiseState


class InertialSensor:
    """Base class: a three-axis sensor sampled at ``rate_hz`` with the errors of a spec.

    Args:
        spec: the sensor's parameters (SI units).
        rate_hz: output data rate in Hz; inputs must be sampled at this rate.
        rng: numpy Generator for every random draw; required if the spec has noise
            or random walk.
    """

    kind = "sensor"
    spec_type: ClassVar[type[SensorSpec]] = SensorSpec  # what `from_spec` accepts

    def __init__(
        self, spec: SensorSpec, rate_hz: float, rng: np.random.Generator | None = None
    ) -> None:
        rate_hz = float(rate_hz)
        if not (np.isfinite(rate_hz) and rate_hz > 0.0):
            raise ValueError(f"{self.kind}: rate_hz must be a positive frequency, got {rate_hz}")
        self.spec = spec
        self.rate_hz = rate_hz
        self.dt_s = 1.0 / rate_hz
        self._input = spec.input_matrix()
        self._bias = spec.vector("constant_bias")
        self._range = spec.vector("measurement_range")
        self._resolution = spec.vector("resolution")
        # Largest output code: full scale rounded down to a whole step (the 1e-9 keeps an
        # exact multiple, e.g. 2000 deg/s over 32768 steps, from losing its top code).
        step = np.where(self._resolution > 0.0, self._resolution, 1.0)
        self._step = step  # the quantiser's divisor: the resolution, 1 where there is none
        self._quantised = bool(np.any(self._resolution > 0.0))
        self._full_scale_code = np.floor(self._range / step + 1e-9)
        self.filter = BandFilter(spec.band_hz, rate_hz, spec.filter_order)
        self.noise = NoiseModel(spec.vector("noise_density"), spec.vector("random_walk"),
                                rate_hz, rng, owner=self.kind)
        self._configure()

    def _configure(self) -> None:
        """Hook for subclass-specific precomputation (runs at the end of __init__)."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(rate_hz={self.rate_hz!r}, spec={self.spec!r})"

    # Public streaming interface ---------------------------------------------------------

    def reset(self) -> None:
        """Return to the state just after construction (same seed, same output again)."""
        self.filter.reset()
        self.noise.reset()

    def state(self) -> SensorState:
        """The sensor's streaming state now (filter memory, random streams, walk bias):
        `restore` it to measure the same samples again with the same numbers."""
        return SensorState(self.filter.state(), self.noise.state())

    def restore(self, state: SensorState) -> None:
        """Put the sensor back to `state` (from `state()`)."""
        self.filter.restore(state.filter)
        self.noise.restore(state.noise)

    def _check_times(self, t_s: np.ndarray, n: int) -> None:
        t = np.asarray(t_s, dtype=float)
        if t.shape != (n,):
            raise ValueError(f"{self.kind}: t_s must have shape ({n},), got {t.shape}")
        if n >= 2:
            tol = 1e-6 * self.dt_s + 8.0 * np.finfo(float).eps * float(np.max(np.abs(t)))
            if np.any(np.abs(np.diff(t) - self.dt_s) > tol):
                raise ValueError(
                    f"{self.kind}: t_s must be uniformly spaced at 1/rate_hz = {self.dt_s} s"
                )

    @staticmethod
    def _block(values: np.ndarray, name: str, kind: str) -> np.ndarray:
        x = np.asarray(values, dtype=float)
        if x.ndim != 2 or x.shape[1] != 3:
            raise ValueError(f"{kind}: {name} must have shape (n, 3), got {x.shape}")
        return x

    def _record(self, t_s: np.ndarray, true_values: np.ndarray) -> np.ndarray:
        """`measure`'s input checked: true values (n, 3) sampled at t_s (n,), 1/rate_hz apart."""
        x = self._block(true_values, "true_values", self.kind)
        self._check_times(t_s, x.shape[0])
        return x

    def _vector(self, value: np.ndarray, name: str) -> np.ndarray:
        """`step`'s input checked: one three-axis value, shape (3,)."""
        x = np.asarray(value, dtype=float)
        if x.shape != (3,):
            raise ValueError(f"{self.kind}: {name} must have shape (3,), got {x.shape}")
        return x

    # The chain (module doc) on a block of shape (n, 3) ----------------------------------

    def _sensing_element(self, x: np.ndarray, **extra: np.ndarray | None) -> np.ndarray:
        """Steps 1-2 (subclasses add their own element errors, e.g. g-sensitivity)."""
        n = x.shape[0]
        return x @ self._input.T + self._bias + self.noise.walk(n)

    def _process(self, x: np.ndarray, **extra: np.ndarray | None) -> np.ndarray:
        return run_phases(self._process_phases(x, **extra))

    def _process_phases(
        self, x: np.ndarray, **extra: np.ndarray | None
    ) -> Generator[None, None, np.ndarray]:
        """The chain on a block in three phases (a yield after the element, one after
        the band), of about the same cost, for a real-time loop that runs one phase
        between two deadlines (sim.phases); each random stream is drawn in the same
        order, so the numbers are `_process`'s."""
        n = x.shape[0]
        y = self._sensing_element(x, **extra)
        yield
        y = self.filter.process(y)
        yield
        y = y + self.noise.white(n)
        y = np.clip(y, -self._range, self._range)
        return self._quantise(y)

    def _quantise(self, y: np.ndarray) -> np.ndarray:
        res = self._resolution
        if not self._quantised:
            return y
        safe = self._step
        codes = np.clip(np.round(y / safe), -self._full_scale_code, self._full_scale_code)
        return np.where(res > 0.0, codes * safe, y)

    # Construction helpers shared by the subclasses --------------------------------------

    def _init_from_keywords(
        self, rate_hz: float, rng: np.random.Generator | None, *,
        random_walk: float | tuple[float, float, float],
        bias_instability: float | tuple[float, float, float] | None,
        band_hz: tuple[float | None, float | None] | None, bandwidth: float | None,
        **fields: object,
    ) -> None:
        """A subclass constructor's keywords (the aliases folded by `resolve_aliases`, the
        other `spec_type` fields as given) made into its spec, and the sensor started."""
        random_walk, band = resolve_aliases(
            self.kind, random_walk, bias_instability, band_hz, bandwidth
        )
        spec = self.spec_type(random_walk=random_walk, band_hz=band, **fields)  # type: ignore[arg-type]
        InertialSensor.__init__(self, spec, rate_hz, rng)

    @classmethod
    def from_spec(
        cls, spec: SensorSpec, rate_hz: float, rng: np.random.Generator | None = None
    ) -> Self:
        """Build the sensor from a spec of its `spec_type` (e.g. one read from a preset)."""
        if not isinstance(spec, cls.spec_type):
            name = cls.spec_type.__name__
            article = "an" if name[0] in "AEIOU" else "a"
            raise TypeError(
                f"{cls.kind}.from_spec needs {article} {name}, got {type(spec).__name__}"
            )
        obj = cls.__new__(cls)
        InertialSensor.__init__(obj, spec, rate_hz, rng)
        return obj


def resolve_aliases(
    kind: str,
    random_walk: float | tuple[float, float, float],
    bias_instability: float | tuple[float, float, float] | None,
    band_hz: tuple[float | None, float | None] | None,
    bandwidth: float | None,
) -> tuple[float | tuple[float, float, float], tuple[float | None, float | None]]:
    """Fold the keyword aliases into the spec's fields.

    ``bias_instability`` is accepted as another name for ``random_walk`` (this model's
    only slow bias error is a random walk, in units/sqrt(s)); ``bandwidth`` is shorthand
    for a low-pass ``band_hz=(None, bandwidth)``. Giving both names of a pair is an error.
    """
    if bias_instability is not None:
        if np.any(np.asarray(random_walk, dtype=float) != 0.0):
            raise ValueError(f"{kind}: give random_walk or bias_instability, not both")
        random_walk = bias_instability
    band: tuple[float | None, float | None] = (None, None) if band_hz is None else band_hz
    if bandwidth is not None:
        if tuple(band) != (None, None):
            raise ValueError(f"{kind}: give band_hz or bandwidth, not both")
        band = (None, float(bandwidth))
    return random_walk, band

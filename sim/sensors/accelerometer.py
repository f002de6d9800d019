"""Three-axis accelerometer: specific force in, imperfect reading out (m/s^2)."""

from __future__ import annotations

import math
from collections.abc import Generator

import numpy as np

from sim.phases import run_phases
from sim.sensors.base import InertialSensor
from sim.sensors.spec import DEFAULT_FILTER_ORDER, AccelSpec, Matrix, Vector


class Accelerometer(InertialSensor):
    """An accelerometer sampled at ``rate_hz`` (signal chain: see `sim.sensors.base`).

    It measures specific force, the non-gravitational acceleration in body axes (m/s^2):
    at rest on the pad it reads +9.81 m/s^2 along the up axis, in free fall zero.

    Args:
        rate_hz: output data rate, Hz. Inputs to `measure` must be sampled at it.
        band_hz: (low, high) -3 dB edges in Hz, None for an absent edge;
            ``(50.0, None)`` passes nothing below 50 Hz (an AC-coupled vibration
            accelerometer), ``(None, 200.0)`` is a low-pass.
        noise_density: white noise N, m/s^2/sqrt(Hz); per-sample sigma is
            ``N * sqrt(rate_hz)`` and the Allan deviation ``N / sqrt(tau)``.
        measurement_range: full scale, m/s^2 (output clipped to +-range).
        resolution: output step, m/s^2 (0 = no quantisation).
        random_walk: bias random walk K, m/s^2/sqrt(s) (bias variance ``K^2 t``).
            ``bias_instability`` is an alias for it.
        constant_bias: fixed offset, m/s^2 (scalar or x, y, z).
        scale_factor_error: fractional gain error (0.01 = +1 %), scalar or per axis.
        misalignment: three small angles in rad (sensor frame rotated from body frame)
            or a zero-diagonal 3x3 cross-coupling matrix; see `SensorSpec`.
        bandwidth: shorthand for ``band_hz=(None, bandwidth)``.
        filter_order: Butterworth order per band edge.
        rng: numpy Generator; required when noise_density or random_walk is nonzero.
    """

    kind = "Accelerometer"
    spec_type = AccelSpec
    spec: AccelSpec

    def __init__(
        self,
        rate_hz: float,
        band_hz: tuple[float | None, float | None] | None = (None, None),
        *,
        noise_density: Vector = 0.0,
        measurement_range: Vector = math.inf,
        resolution: Vector = 0.0,
        random_walk: Vector = 0.0,
        bias_instability: Vector | None = None,
        constant_bias: Vector = (0.0, 0.0, 0.0),
        scale_factor_error: Vector = 0.0,
        misalignment: Vector | Matrix = (0.0, 0.0, 0.0),
        bandwidth: float | None = None,
        filter_order: int = DEFAULT_FILTER_ORDER,
        rng: np.random.Generator | None = None,
    ) -> None:
        self._init_from_keywords(
            rate_hz, rng, random_walk=random_walk, bias_instability=bias_instability,
            band_hz=band_hz, bandwidth=bandwidth, measurement_range=measurement_range,
            resolution=resolution, noise_density=noise_density, constant_bias=constant_bias,
            scale_factor_error=scale_factor_error, misalignment=misalignment,
            filter_order=filter_order,
        )

    def measure(self, t_s: np.ndarray, true_values: np.ndarray) -> np.ndarray:
        """Readings for a uniformly sampled record, continuing the sensor's state.

        Args:
            t_s: sample times, s, shape (n,), spaced 1/rate_hz.
            true_values: true specific force in body axes, m/s^2, shape (n, 3).

        Returns:
            Accelerometer output, m/s^2, shape (n, 3).
        """
        return run_phases(self.measure_phases(t_s, true_values))

    def measure_phases(
        self, t_s: np.ndarray, true_values: np.ndarray
    ) -> Generator[None, None, np.ndarray]:
        """`measure` in three phases (a generator that yields twice and returns the
        readings; see `InertialSensor._process_phases`); the input is checked now."""
        return self._process_phases(self._record(t_s, true_values))

    def step(self, true_value: np.ndarray) -> np.ndarray:
        """One reading: true specific force (3,) in m/s^2 -> output (3,) in m/s^2."""
        return self._process(self._vector(true_value, "true_value")[None, :])[0]

"""Three-axis rate gyroscope: body angular rate in, imperfect rate reading out (rad/s)."""

from __future__ import annotations

import math
from collections.abc import Generator

import numpy as np

from sim.phases import run_phases
from sim.sensors.base import InertialSensor
from sim.sensors.spec import DEFAULT_FILTER_ORDER, GyroSpec, Matrix, Vector


class Gyroscope(InertialSensor):
    """A rate gyroscope sampled at ``rate_hz`` (signal chain: see `sim.sensors.base`).

    Args:
        rate_hz: output data rate, Hz. Inputs to `measure` must be sampled at it.
        measurement_range: full scale, rad/s (output clipped to +-range).
        resolution: output step, rad/s (0 = no quantisation).
        noise_density: white rate noise N, rad/s/sqrt(Hz); per-sample sigma is
            ``N * sqrt(rate_hz)`` and the Allan deviation ``N / sqrt(tau)``.
        random_walk: rate random walk K of the bias, rad/s/sqrt(s) (bias variance
            ``K^2 t``). ``bias_instability`` is an alias for it.
        constant_bias: fixed rate offset, rad/s (scalar or x, y, z).
        scale_factor_error: fractional gain error (0.01 = +1 %), scalar or per axis.
        misalignment: three small angles in rad (sensor frame rotated from body frame)
            or a zero-diagonal 3x3 cross-coupling matrix; see `SensorSpec`.
        g_sensitivity: rad/s per m/s^2 of specific force (scalar, diagonal or 3x3).
            When nonzero, `measure`/`step` need ``specific_force``.
        band_hz: (low, high) -3 dB edges in Hz, None for an absent edge.
        bandwidth: shorthand for ``band_hz=(None, bandwidth)``.
        filter_order: Butterworth order per band edge.
        rng: numpy Generator; required when noise_density or random_walk is nonzero.

    Example:
        >>> gyro = Gyroscope(1000.0, noise_density=1e-4, rng=np.random.default_rng(1))
        >>> gyro.step(np.array([0.0, 0.0, 1.0])).shape
        (3,)
    """

    kind = "Gyroscope"
    spec_type = GyroSpec
    spec: GyroSpec

    def __init__(
        self,
        rate_hz: float,
        *,
        measurement_range: Vector = math.inf,
        resolution: Vector = 0.0,
        noise_density: Vector = 0.0,
        random_walk: Vector = 0.0,
        bias_instability: Vector | None = None,
        constant_bias: Vector = (0.0, 0.0, 0.0),
        scale_factor_error: Vector = 0.0,
        misalignment: Vector | Matrix = (0.0, 0.0, 0.0),
        g_sensitivity: Vector | Matrix = 0.0,
        band_hz: tuple[float | None, float | None] | None = (None, None),
        bandwidth: float | None = None,
        filter_order: int = DEFAULT_FILTER_ORDER,
        rng: np.random.Generator | None = None,
    ) -> None:
        self._init_from_keywords(
            rate_hz, rng, random_walk=random_walk, bias_instability=bias_instability,
            band_hz=band_hz, bandwidth=bandwidth, measurement_range=measurement_range,
            resolution=resolution, noise_density=noise_density, constant_bias=constant_bias,
            scale_factor_error=scale_factor_error, misalignment=misalignment,
            filter_order=filter_order, g_sensitivity=g_sensitivity,
        )

    # -----------------------------------------------------------------------------------

    def _check_specific_force(self, f: np.ndarray | None, n: int) -> np.ndarray | None:
        if not np.any(self._g_matrix != 0.0):
            return None
        if f is None:
            raise ValueError(
                "Gyroscope: g_sensitivity is nonzero, so specific_force (m/s^2) is required"
            )
        f = np.asarray(f, dtype=float)
        if f.shape != (n, 3):
            raise ValueError(f"Gyroscope: specific_force must have shape ({n}, 3), got {f.shape}")
        return f

    def _configure(self) -> None:
        self._g_matrix = self.spec.g_sensitivity_matrix()

    def _sensing_element(self, x: np.ndarray, **extra: np.ndarray | None) -> np.ndarray:
        y = super()._sensing_element(x)
        f = extra.get("specific_force")
        if f is not None:
            y = y + f @ self._g_matrix.T
        return y

    def measure(
        self,
        t_s: np.ndarray,
        true_values: np.ndarray,
        *,
        specific_force: np.ndarray | None = None,
    ) -> np.ndarray:
        """Readings for a uniformly sampled record, continuing the sensor's state.

        Args:
            t_s: sample times, s, shape (n,), spaced 1/rate_hz.
            true_values: true body angular rate, rad/s, shape (n, 3).
            specific_force: specific force at the gyro, m/s^2, shape (n, 3); needed
                only when g_sensitivity is nonzero.

        Returns:
            Gyro output, rad/s, shape (n, 3).
        """
        return run_phases(self.measure_phases(t_s, true_values, specific_force=specific_force))

    def measure_phases(
        self,
        t_s: np.ndarray,
        true_values: np.ndarray,
        *,
        specific_force: np.ndarray | None = None,
    ) -> Generator[None, None, np.ndarray]:
        """`measure` in three phases (a generator that yields twice and returns the
        readings; see `InertialSensor._process_phases`); the input is checked now."""
        x = self._record(t_s, true_values)
        f = self._check_specific_force(specific_force, x.shape[0])
        return self._process_phases(x, specific_force=f)

    def step(
        self, true_value: np.ndarray, *, specific_force: np.ndarray | None = None
    ) -> np.ndarray:
        """One reading: true rate (3,) in rad/s -> output (3,) in rad/s.

        Args:
            true_value: true body angular rate, rad/s, shape (3,).
            specific_force: specific force, m/s^2, shape (3,) (if g_sensitivity != 0).
        """
        x = self._vector(true_value, "true_value")
        f = None if specific_force is None else self._vector(specific_force, "specific_force")
        f = self._check_specific_force(None if f is None else f[None, :], 1)
        return self._process(x[None, :], specific_force=f)[0]

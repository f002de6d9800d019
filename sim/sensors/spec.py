"""Datasheet-style parameter sets for the inertial sensors, as frozen dataclasses.

A spec holds what a datasheet (or a preset file) says about one instrument; the
sensor classes in `sim.sensors.gyroscope` and `sim.sensors.accelerometer` are built
from it. Every value is SI. Per-axis quantities accept a scalar (same on all three
axes) or three values (x, y, z); lists and arrays are stored as tuples so that a spec
stays hashable and comparable.

Units, for a gyroscope / an accelerometer:

============================  ==========================  ==============================
field                         gyroscope                   accelerometer
============================  ==========================  ==============================
measurement_range             rad/s (clip at +-value)     m/s^2 (clip at +-value)
resolution                    rad/s per step (0 = none)   m/s^2 per step (0 = none)
noise_density                 rad/s/sqrt(Hz)              m/s^2/sqrt(Hz)
random_walk                   rad/s/sqrt(s)               m/s^2/sqrt(s)
constant_bias                 rad/s                       m/s^2
scale_factor_error            1 (fraction: 0.01 = +1 %)   1
misalignment                  rad (small angles)          rad
g_sensitivity                 rad/s per m/s^2             (none)
band_hz                       Hz, (low, high) edges       Hz
filter_order                  Butterworth order per edge  same
============================  ==========================  ==============================
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Any, Self

import numpy as np

# Butterworth order used for every band edge unless a spec says otherwise. Ten poles per
# edge put a tone at 0.54 of a high-pass corner more than 50 dB down (27 Hz against a
# 50 Hz corner: -54 dB at 1 kHz or 2 kHz sampling) while a tone at 2.4x the corner
# (120 Hz) loses under 1e-6 dB, so "nothing below 50 Hz" holds with >10 dB margin on
# the 40 dB requirement. Eight poles would give only -43 dB, too close to call.
DEFAULT_FILTER_ORDER = 10

Vector = float | tuple[float, float, float]
Matrix = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]


def _per_axis(
    name: str, value: Any, *, nonnegative: bool = False, positive: bool = False
) -> Vector:
    """Normalise a scalar or 3-vector parameter, checking its sign."""
    arr = np.asarray(value, dtype=float)
    if arr.shape not in ((), (3,)):
        raise ValueError(f"{name}: expected a scalar or 3 values (x, y, z), got shape {arr.shape}")
    if np.any(np.isnan(arr)):
        raise ValueError(f"{name}: NaN is not allowed")
    if positive and np.any(arr <= 0.0):
        raise ValueError(f"{name}: expected > 0, got {value!r}")
    if nonnegative and np.any(arr < 0.0):
        raise ValueError(f"{name}: expected >= 0, got {value!r}")
    if not positive and np.any(np.isinf(arr)):
        raise ValueError(f"{name}: expected a finite value, got {value!r}")
    if arr.shape == ():
        return float(arr)
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _vector_or_matrix(name: str, value: Any) -> Vector | Matrix:
    """Normalise a scalar, 3-vector or 3x3 parameter (finite)."""
    arr = np.asarray(value, dtype=float)
    if arr.shape not in ((), (3,), (3, 3)):
        raise ValueError(f"{name}: expected a scalar, 3 values or a 3x3 matrix, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected finite values, got {value!r}")
    if arr.shape == ():
        return float(arr)
    if arr.shape == (3,):
        return (float(arr[0]), float(arr[1]), float(arr[2]))
    return tuple(tuple(float(v) for v in row) for row in arr)  # type: ignore[return-value]


def skew(v: Sequence[float] | np.ndarray) -> np.ndarray:
    """Cross-product matrix: ``skew(a) @ b == numpy.cross(a, b)``."""
    x, y, z = (float(c) for c in v)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def _band(value: Any) -> tuple[float | None, float | None]:
    if value is None:
        return (None, None)
    try:
        low, high = value
    except (TypeError, ValueError):
        raise ValueError(
            f"band_hz: expected (low, high) with None for no edge, got {value!r}"
        ) from None
    out: list[float | None] = []
    for label, edge in (("low", low), ("high", high)):
        if edge is None:
            out.append(None)
            continue
        edge = float(edge)
        if not (math.isfinite(edge) and edge > 0.0):
            raise ValueError(
                f"band_hz: {label} edge must be a positive frequency in Hz, got {edge!r}"
            )
        out.append(edge)
    if out[0] is not None and out[1] is not None and not out[0] < out[1]:
        raise ValueError(f"band_hz: low edge {out[0]} Hz must be below high edge {out[1]} Hz")
    return (out[0], out[1])


@dataclass(frozen=True)
class SensorSpec:
    """Imperfections common to gyroscopes and accelerometers (SI units, see module doc).

    Attributes:
        measurement_range: full-scale value; the output is clipped to +-range
            (rad/s or m/s^2; ``inf`` = never saturates).
        resolution: quantisation step of the output (rad/s or m/s^2; 0 = continuous).
        noise_density: white-noise density N (rad/s/sqrt(Hz) or m/s^2/sqrt(Hz)). Per-sample
            standard deviation is ``N * sqrt(rate_hz)``, so the Allan deviation of the
            output at averaging time tau is ``N / sqrt(tau)`` (IEEE Std 952 angle/velocity
            random walk coefficient; equals the square root of the two-sided PSD, the
            one-sided PSD being ``2 N^2``).
        random_walk: bias (rate) random-walk coefficient K (rad/s/sqrt(s) or
            m/s^2/sqrt(s)): the bias changes by ``K * sqrt(dt) * w`` per sample with w
            standard normal, so its variance grows as ``K^2 t`` and its Allan deviation
            rises as ``K * sqrt(tau / 3)``.
        constant_bias: fixed offset added to the output (rad/s or m/s^2).
        scale_factor_error: fractional gain error per axis (0.01 = reads 1 % high).
        misalignment: either three small angles (theta_x, theta_y, theta_z) in rad by
            which the sensor frame is rotated from the body frame (so the sensor reads
            ``(I - skew(theta)) @ v``), or a 3x3 cross-coupling matrix M with zero diagonal
            (the sensor reads ``(I + M) @ v``).
        band_hz: (low, high) -3 dB edges of the sensor's pass band in Hz; ``None`` means
            no edge: ``(50, None)`` is high-pass, ``(None, 200)`` low-pass,
            ``(None, None)`` no filter.
        filter_order: Butterworth order of each band edge (a band-pass has twice as many
            poles).
    """

    measurement_range: Vector = math.inf
    resolution: Vector = 0.0
    noise_density: Vector = 0.0
    random_walk: Vector = 0.0
    constant_bias: Vector = (0.0, 0.0, 0.0)
    scale_factor_error: Vector = 0.0
    misalignment: Vector | Matrix = (0.0, 0.0, 0.0)
    band_hz: tuple[float | None, float | None] = (None, None)
    filter_order: int = DEFAULT_FILTER_ORDER

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: normalise in place once, at construction
        set_(self, "measurement_range",
             _per_axis("measurement_range", self.measurement_range, positive=True))
        set_(self, "resolution", _per_axis("resolution", self.resolution, nonnegative=True))
        set_(self, "noise_density",
             _per_axis("noise_density", self.noise_density, nonnegative=True))
        set_(self, "random_walk", _per_axis("random_walk", self.random_walk, nonnegative=True))
        set_(self, "constant_bias", _per_axis("constant_bias", self.constant_bias))
        set_(self, "scale_factor_error",
             _per_axis("scale_factor_error", self.scale_factor_error))
        mis = _vector_or_matrix("misalignment", self.misalignment)
        if isinstance(mis, float):
            raise ValueError("misalignment: expected 3 angles or a 3x3 matrix, got a scalar")
        if isinstance(mis[0], tuple) and any(mis[i][i] != 0.0 for i in range(3)):
            raise ValueError(
                "misalignment: the 3x3 matrix must have a zero diagonal "
                "(put gain errors in scale_factor_error)"
            )
        set_(self, "misalignment", mis)
        set_(self, "band_hz", _band(self.band_hz))
        order = self.filter_order
        if isinstance(order, bool) or int(order) != order or int(order) < 1:
            raise ValueError(f"filter_order: expected an integer >= 1, got {order!r}")
        set_(self, "filter_order", int(order))

    # Array views used by the sensor pipeline -------------------------------------------

    def vector(self, name: str) -> np.ndarray:
        """A per-axis field broadcast to shape (3,)."""
        return np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (3,)).copy()

    def misalignment_matrix(self) -> np.ndarray:
        """``I + M``: maps the body-frame input to the (unscaled) sensor axes."""
        mis = np.asarray(self.misalignment, dtype=float)
        if mis.shape == (3,):
            return np.eye(3) - skew(mis)
        return np.eye(3) + mis

    def input_matrix(self) -> np.ndarray:
        """``diag(1 + scale_factor_error) @ (I + M)``: the whole linear input stage."""
        return np.diag(1.0 + self.vector("scale_factor_error")) @ self.misalignment_matrix()

    @property
    def is_stochastic(self) -> bool:
        """True when the sensor needs random draws (noise or random walk nonzero)."""
        return bool(np.any(self.vector("noise_density") > 0.0)
                    or np.any(self.vector("random_walk") > 0.0))

    def without_noise(self) -> Self:
        """The same spec with white noise and random walk off (deterministic errors kept)."""
        return replace(self, noise_density=0.0, random_walk=0.0)

    def as_dict(self) -> dict[str, Any]:
        """Field name -> value, in declaration order."""
        return {f.name: getattr(self, f.name) for f in fields(self)}


@dataclass(frozen=True)
class AccelSpec(SensorSpec):
    """Accelerometer parameters: those of `SensorSpec`, with m/s^2-based units.

    The accelerometer measures specific force (the non-gravitational acceleration,
    m/s^2, body axes): at rest on the pad it reads +9.81 m/s^2 along the up axis.
    """


@dataclass(frozen=True)
class GyroSpec(SensorSpec):
    """Gyroscope parameters: those of `SensorSpec` (rad/s-based units) plus g-sensitivity.

    Attributes:
        g_sensitivity: rate error per unit specific force, rad/s per m/s^2. A scalar G
            means each axis responds to the specific force along itself
            (``G * I``); three values are a diagonal; a 3x3 matrix is the full coupling.
    """

    g_sensitivity: Vector | Matrix = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "g_sensitivity",
                           _vector_or_matrix("g_sensitivity", self.g_sensitivity))

    def g_sensitivity_matrix(self) -> np.ndarray:
        """The 3x3 matrix G with ``rate_error = G @ specific_force``."""
        g = np.asarray(self.g_sensitivity, dtype=float)
        if g.shape == ():
            return g * np.eye(3)
        if g.shape == (3,):
            return np.diag(g)
        return g.copy()

"""A three-axis magnetometer in the rolling body.

Field model: the site's geomagnetic field vector (NED, given by the caller; the default
is an approximate value for the default site, Wallops, not a computed geomagnetic
model), constant in direction, its strength falling as (R / (R + h))^3 with altitude
h: the radial falloff of a dipole, which over a few hundred km is the largest change
(about 15 % at 350 km); the change of direction over the range is neglected.

Chain: the field in the body frame (from the body axes the caller gives), plus the
hard-iron offset, plus white noise, clipped to the range, rounded to the resolution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.sensors.flight_presets import load_flight_preset

Array = NDArray[np.float64]

# Approximate geomagnetic field at Wallops Island (37.84 N, 75.48 W), NED in tesla:
# total about 51 uT, inclination about 65 deg, declination about -11 deg (WMM-class
# values, rounded; not computed here).
DEFAULT_FIELD_NED_T = (21.3e-6, -4.15e-6, 46.7e-6)
EARTH_RADIUS_M = 6_371_000.0


@dataclass(frozen=True)
class MagnetometerSpec:
    """SI: tesla."""

    rate_hz: float
    noise_t: float
    resolution_t: float
    range_t: float
    hard_iron_t: tuple[float, float, float]

    @classmethod
    def from_preset(cls, name: str) -> MagnetometerSpec:
        v = load_flight_preset(name, "magnetometer").values
        return cls(v["rate_hz"], v["noise"], v["resolution"], v["range"], v["hard_iron_bias"])


def field_enu(altitude_m: ArrayLike, field_ned_t: ArrayLike = DEFAULT_FIELD_NED_T) -> Array:
    """The model field (n, 3) ENU in tesla at altitudes (m above the site's sea level)."""
    h = np.atleast_1d(np.asarray(altitude_m, dtype=float))
    n, e, d = np.asarray(field_ned_t, dtype=float)
    scale = (EARTH_RADIUS_M / (EARTH_RADIUS_M + h)) ** 3
    return np.column_stack([e * scale, n * scale, -d * scale])


class Magnetometer:
    """Readings (n, 3) tesla in the body frame; draws from `rng`."""

    def __init__(self, spec: MagnetometerSpec, rng: np.random.Generator) -> None:
        self.spec, self.rng = spec, rng

    @classmethod
    def from_preset(cls, name: str, rng: np.random.Generator) -> Magnetometer:
        return cls(MagnetometerSpec.from_preset(name), rng)

    def measure(self, body_axes_enu: ArrayLike, field_enu_t: ArrayLike) -> Array:
        """`body_axes_enu` (n, 3, 3): rows the body x, y, z axes in ENU; `field_enu_t`
        (n, 3) the true field. Returns the readings (n, 3) T."""
        axes = np.asarray(body_axes_enu, dtype=float)
        b = np.einsum("nij,nj->ni", axes, np.asarray(field_enu_t, dtype=float))
        s = self.spec
        y = b + np.asarray(s.hard_iron_t) + s.noise_t * self.rng.standard_normal(b.shape)
        y = np.clip(y, -s.range_t, s.range_t)
        if s.resolution_t > 0:
            y = np.round(y / s.resolution_t) * s.resolution_t
        return y

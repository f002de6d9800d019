"""The ICAO standard atmosphere (from the `ambiance` package), with a stated extension above it.

`ambiance` implements the ICAO Standard Atmosphere (Doc 7488/3, 1993) for geometric
altitudes from -5 km to 81 km. A sounding rocket flies far above that, so above
81 km this module continues the top layer isothermally: the temperature (and so the
speed of sound) is held at its 81 km value and pressure and density fall exponentially
with the local scale height H = R T / g(h), which is the hydrostatic equation solved
for a constant temperature. At 100 km that gives a density within about 25 % of the
U.S. Standard Atmosphere 1976 (5.60e-7 kg/m^3); what matters for a rocket there is
that the drag and the aerodynamic moments are negligible, and they are.
Below -5 km the atmosphere is undefined and asking for it is an error.

The table is built once per process from `ambiance` on a 25 m grid of geopotential
altitude, where the standard's temperature is exactly piecewise linear with its layer
bases on grid points, and interpolated there (temperature linearly, pressure and
density linearly in their logarithm): the interpolation error is below 1e-6 relative
(the curvature of ln p over 25 m), and a scalar look-up costs microseconds, which the
trajectory integrator needs.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.units import G0_M_S2

Array = NDArray[np.float64]

GAS_CONSTANT_J_KG_K = 287.05287  # ICAO dry-air specific gas constant, as ambiance uses
GAMMA_AIR = 1.4
EARTH_RADIUS_GEOPOTENTIAL_M = 6_356_766.0  # the ICAO radius for geopotential altitude
_H_MIN, _H_MAX = -5000.0, 80000.0  # geopotential range of the ICAO table (m)
_R = EARTH_RADIUS_GEOPOTENTIAL_M
MIN_ALTITUDE_M = _R * _H_MIN / (_R - _H_MIN)  # geometric, about -4996 m
TABLE_TOP_M = _R * _H_MAX / (_R - _H_MAX)  # geometric, about 81020 m
_GRID_STEP_M = 25.0


@dataclass(frozen=True)
class AtmosphereState:
    """Air at a set of altitudes: arrays of the altitudes' shape. SI units."""

    altitude_m: Array
    temperature_k: Array
    pressure_pa: Array
    density_kg_m3: Array
    speed_of_sound_m_s: Array


@dataclass(frozen=True)
class _Table:
    h_m: Array  # geopotential altitude of the grid
    t_k: Array
    log_p: Array
    log_rho: Array
    top_t_k: float
    top_scale_height_m: float
    t_list: list[float]
    log_rho_list: list[float]


@functools.cache
def _table() -> _Table:
    from ambiance import Atmosphere  # third-party format kept at this edge

    hp = np.arange(_H_MIN, _H_MAX + 0.5 * _GRID_STEP_M, _GRID_STEP_M)
    h = _R * hp / (_R - hp)
    a = Atmosphere(np.clip(h, MIN_ALTITUDE_M, TABLE_TOP_M))
    t = np.asarray(a.temperature, dtype=float)
    g_top = G0_M_S2 * (EARTH_RADIUS_GEOPOTENTIAL_M / (EARTH_RADIUS_GEOPOTENTIAL_M
                                                      + TABLE_TOP_M)) ** 2
    return _Table(hp, t, np.log(np.asarray(a.pressure, dtype=float)),
                  np.log(np.asarray(a.density, dtype=float)), float(t[-1]),
                  GAS_CONSTANT_J_KG_K * float(t[-1]) / g_top, t.tolist(),
                  np.log(np.asarray(a.density, dtype=float)).tolist())


def _check(h: Array) -> None:
    if np.any(h < MIN_ALTITUDE_M) or not np.all(np.isfinite(h)):
        bad = h[(h < MIN_ALTITUDE_M) | ~np.isfinite(h)].flat[0]
        raise ValueError(f"atmosphere: altitude {bad} m is below the ICAO table's "
                         f"{MIN_ALTITUDE_M:g} m or not finite")


def atmosphere(altitude_m: ArrayLike) -> AtmosphereState:
    """Temperature, pressure, density and speed of sound at geometric altitudes (m MSL)."""
    h = np.asarray(altitude_m, dtype=float)
    _check(h)
    tab = _table()
    hc = np.minimum(h, TABLE_TOP_M)
    hc = _R * hc / (_R + hc)  # geopotential: the table's abscissa
    above = np.maximum(h - TABLE_TOP_M, 0.0) / tab.top_scale_height_m
    t = np.interp(hc, tab.h_m, tab.t_k)
    p = np.exp(np.interp(hc, tab.h_m, tab.log_p) - above)
    rho = np.exp(np.interp(hc, tab.h_m, tab.log_rho) - above)
    a = np.sqrt(GAMMA_AIR * GAS_CONSTANT_J_KG_K * t)
    return AtmosphereState(h, t, p, rho, a)


def density_and_sound_speed(altitude_m: float) -> tuple[float, float]:
    """(density kg/m^3, speed of sound m/s) at one altitude: the integrator's fast path."""
    tab = _table()
    if altitude_m < MIN_ALTITUDE_M or altitude_m != altitude_m:
        _check(np.array([altitude_m]))
    hc = min(altitude_m, TABLE_TOP_M)
    pos = (_R * hc / (_R + hc) - _H_MIN) / _GRID_STEP_M
    i = min(int(pos), len(tab.t_list) - 2)
    f = pos - i
    lr, tk = tab.log_rho_list, tab.t_list
    log_rho = lr[i] + f * (lr[i + 1] - lr[i])
    if altitude_m > TABLE_TOP_M:
        log_rho -= (altitude_m - TABLE_TOP_M) / tab.top_scale_height_m
    t = tk[i] + f * (tk[i + 1] - tk[i])
    return math.exp(log_rho), math.sqrt(GAMMA_AIR * GAS_CONSTANT_J_KG_K * t)


def density_and_sound_speed_array(altitude_m: Array) -> tuple[Array, Array]:
    """(density kg/m^3, speed of sound m/s) at an array of altitudes: the vectorised form
    of `density_and_sound_speed` (the same table and extension, the same numbers), for
    the batched trajectory (`sim.trajectory_batch`), which calls it thousands of times
    on arrays of a few hundred runs: only the two quantities it needs."""
    tab = _table()
    h = np.asarray(altitude_m, dtype=float)
    if not np.all(h >= MIN_ALTITUDE_M):
        _check(h)
    hc = np.minimum(h, TABLE_TOP_M)
    pos = (_R * hc / (_R + hc) - _H_MIN) / _GRID_STEP_M
    i = np.minimum(pos.astype(np.intp), tab.t_k.size - 2)
    f = pos - i
    lr, tk = tab.log_rho, tab.t_k
    log_rho = lr[i] + f * (lr[i + 1] - lr[i]) - np.maximum(h - TABLE_TOP_M, 0.0) / \
        tab.top_scale_height_m
    t = tk[i] + f * (tk[i + 1] - tk[i])
    return np.exp(log_rho), np.sqrt((GAMMA_AIR * GAS_CONSTANT_J_KG_K) * t)


def pressure_altitude_m(pressure_pa: ArrayLike) -> Array:
    """The altitude (m) at which the standard atmosphere has `pressure_pa`: what a
    barometric altimeter reports. The inverse of `atmosphere(...).pressure_pa`, on the
    same table and extension (ln p is monotonic in altitude)."""
    p = np.asarray(pressure_pa, dtype=float)
    if np.any(~(p > 0)):
        raise ValueError("pressure_altitude_m: pressures must be positive")
    tab = _table()
    lp = np.log(p)
    hp = np.interp(-lp, -tab.log_p, tab.h_m)  # -ln p ascends with altitude
    inside = _R * hp / (_R - hp)
    above = TABLE_TOP_M + (tab.log_p[-1] - lp) * tab.top_scale_height_m
    return np.where(lp < tab.log_p[-1], above, inside)

"""A barometric pressure sensor: static pressure at the instrument through the vent's lag.

Chain, in the order a real part applies it: the bay's static vent lags the outside
pressure (first order, time constant `lag_s`; exact discretisation), the element adds
white noise, the converter clips to its range and rounds to its resolution. The
reading updates at the sensor's rate and is held in between (what a flight computer
polling faster reads). The temperature channel is the die's, i.e. the avionics bay's
(held constant), not the outside air's. The altitude it implies is the ICAO pressure
altitude of the reading (`sim.atmosphere.pressure_altitude_m`), what a barometric
altimeter reports. Streaming: successive `measure` calls continue the lag, the update
clock and the random stream.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.atmosphere import pressure_altitude_m
from sim.sensors.flight_presets import load_flight_preset

Array = NDArray[np.float64]


@dataclass(frozen=True)
class BarometerSpec:
    """SI: Pa, s, K. `rate_hz` the output data rate."""

    rate_hz: float
    noise_pa: float
    resolution_pa: float
    range_min_pa: float
    range_max_pa: float
    lag_s: float
    bay_temperature_k: float
    temperature_noise_k: float

    @classmethod
    def from_preset(cls, name: str) -> BarometerSpec:
        v = load_flight_preset(name, "barometer").values
        return cls(v["rate_hz"], v["noise"], v["resolution"], v["range_min"], v["range_max"],
                   v["lag_time_constant"], v["bay_temperature"], v["temperature_noise"])


@dataclass(frozen=True)
class BaroSample:
    """One reading: pressure (Pa), the die temperature (deg C), the pressure altitude it
    implies (m), whether it is a fresh conversion (`updated`) and clipped (`saturated`)."""

    t_s: float
    pressure_pa: float
    temperature_c: float
    altitude_m: float
    updated: bool
    saturated: bool


@dataclass(frozen=True)
class BaroReadings:
    """Readings on n input samples (arrays of BaroSample's fields)."""

    t_s: Array
    pressure_pa: Array
    temperature_c: Array
    altitude_m: Array
    updated: NDArray[np.bool_]
    saturated: NDArray[np.bool_]

    def take(self, i: int) -> BaroSample:
        return BaroSample(float(self.t_s[i]), float(self.pressure_pa[i]),
                          float(self.temperature_c[i]), float(self.altitude_m[i]),
                          bool(self.updated[i]), bool(self.saturated[i]))

    def columns(self) -> dict[str, Array]:
        return {"baro_pressure_pa": self.pressure_pa, "baro_temperature_c": self.temperature_c,
                "baro_altitude_m": self.altitude_m,
                "baro_updated": self.updated.astype(float)}


class Barometer:
    """A barometer sampled by a caller at any uniform input rate; draws from `rng`."""

    def __init__(self, spec: BarometerSpec, rng: np.random.Generator) -> None:
        self.spec = spec
        self.rng = rng
        self._lagged: float | None = None
        self._last_t: float | None = None
        self._next_update_s: float | None = None
        self._held: tuple[float, float, bool] = (math.nan, math.nan, False)

    @classmethod
    def from_preset(cls, name: str, rng: np.random.Generator) -> Barometer:
        return cls(BarometerSpec.from_preset(name), rng)

    def measure(self, t_s: ArrayLike, pressure_pa: ArrayLike) -> BaroReadings:
        """Readings at times `t_s` (s, ascending) of the true static pressure (Pa)."""
        t = np.asarray(t_s, dtype=float)
        p = np.asarray(pressure_pa, dtype=float)
        s = self.spec
        n = t.size
        period = 1.0 / s.rate_hz
        # The vent lag and the conversion clock are recurrences: one pass on Python
        # floats (the same IEEE arithmetic as numpy scalars, a tenth of the cost over a
        # whole flight's samples); the conversions then vectorised, their draws taken
        # in the order a sample-by-sample loop takes them (noise, temperature, ...).
        lagged_out = [0.0] * n
        updates: list[int] = []
        lagged, last_t, next_up = self._lagged, self._last_t, self._next_update_s
        for i, (ti, pi) in enumerate(zip(t.tolist(), p.tolist(), strict=True)):
            if lagged is None or last_t is None:
                lagged = pi
                next_up = ti
            elif s.lag_s > 0:
                lagged += (1.0 - math.exp(-(ti - last_t) / s.lag_s)) * (pi - lagged)
            else:
                lagged = pi
            last_t = ti
            lagged_out[i] = lagged
            assert next_up is not None
            if ti >= next_up - 1e-9:
                updates.append(i)
                next_up += period * max(1, math.floor((ti - next_up) / period + 1e-9) + 1)
        self._lagged, self._last_t, self._next_update_s = lagged, last_t, next_up
        upd = np.zeros(n, dtype=bool)
        idx = np.asarray(updates, dtype=int)
        upd[idx] = True
        draws = self.rng.standard_normal(2 * idx.size)
        raw = np.asarray(lagged_out)[idx] + s.noise_pa * draws[0::2]
        clipped = np.minimum(np.maximum(raw, s.range_min_pa), s.range_max_pa)
        sat_u = raw != clipped
        if s.resolution_pa > 0:
            clipped = np.rint(clipped / s.resolution_pa) * s.resolution_pa
        temp = s.bay_temperature_k - 273.15 + s.temperature_noise_k * draws[1::2]
        # Held between conversions: each sample takes the latest conversion's values
        # (before the first one of this call, the previous call's held reading).
        which = np.cumsum(upd) - 1
        held_p = np.concatenate([[self._held[0]], clipped])
        held_t = np.concatenate([[self._held[1]], temp])
        held_s = np.concatenate([[self._held[2]], sat_u])
        out_p = held_p[which + 1]
        out_t = held_t[which + 1]
        sat = held_s[which + 1].astype(bool)
        if n:
            self._held = (float(out_p[-1]), float(out_t[-1]), bool(sat[-1]))
        alt = pressure_altitude_m(np.maximum(out_p, 1e-3))
        return BaroReadings(t, out_p, out_t, alt, upd, sat)

"""A whole flight for the real-time loop: computed once before the run starts, then
looked up per sample.

`burnout run flight` (a scenario with ``flight = true``) flies the trajectory and the
attitude model over the whole flight with `sim.flight.simulate_flight` (well under a
second) and the flight instruments (barometer, GPS, magnetometer) with
`sim.flight_instruments.measure_flight`, before the pacer starts. The loop then hands
out sample k of that precomputed flight: `FlightStepper` stands in for the attitude
`Stepper` (the IMU instruments measure its observations as they do the Stepper's), and
`FlightFeed.at(k)` gives the trajectory state, the barometer reading, the latest GPS fix
and the flight events passed since the previous sample.

Times are run times (s since the start of the pad hold = time since boot on the wire).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from telemetry.attitude import ned_attitudes

if TYPE_CHECKING:
    from sim.flight import FlightSolution
    from sim.flight_instruments import FlightReadings
    from sim.model import Observation
    from sim.sensors.barometer import BaroSample
    from sim.sensors.gps import GpsFix
    from sim.trajectory import FlightEvent, FlightState

GAMMA_AIR = 1.4  # ratio of specific heats of air (ideal-gas pitot relations below)


@dataclass(frozen=True)
class FlightSample:
    """What the flight is at one sample: the truth (`state`), the barometer reading, the
    latest GPS fix (None before the first epoch; `gps_new` when it is new at this
    sample), the magnetometer (T, body frame) and the events since the previous sample."""

    state: FlightState
    baro: BaroSample
    gps: GpsFix | None
    gps_new: bool
    mag_t: tuple[float, float, float]
    events: tuple[FlightEvent, ...]
    diff_pressure_pa: float


def pitot_differential_pa(pressure_pa: float, mach: float) -> float:
    """An ideal pitot's total minus static pressure (Pa) on the body axis (the trajectory
    flies at zero angle of attack): isentropic below Mach 1, behind the normal shock
    (Rayleigh pitot formula) above; ideal-gas air, gamma 1.4 (e.g. Anderson, Modern
    Compressible Flow, Eqs. 3.30 and 8.80)."""
    g = GAMMA_AIR
    m2 = mach * mach
    if mach <= 1.0:
        ratio = (1.0 + 0.5 * (g - 1.0) * m2) ** (g / (g - 1.0))
    else:
        ratio = (((g + 1.0) ** 2 * m2 / (4.0 * g * m2 - 2.0 * (g - 1.0))) ** (g / (g - 1.0))
                 * (1.0 - g + 2.0 * g * m2) / (g + 1.0))
    return pressure_pa * (ratio - 1.0)


class FlightFeed:
    """Per-sample lookup into a precomputed flight (`run`) and its instruments."""

    def __init__(self, run: FlightSolution, readings: FlightReadings) -> None:
        self.run = run
        self.readings = readings
        self.site = run.trajectory.conditions.site
        t = np.asarray(run.track.t_s, dtype=float)
        self.t_s = t
        g = readings.gps
        self._gps_index = np.searchsorted(g.t_s, t, side="right") - 1
        self._events = sorted(run.trajectory.events, key=lambda e: e.t_s)
        # The wire's attitude of a whole flight is the body's in local NED (MAVLink's
        # ATTITUDE frame), computed once for the run: telemetry.attitude.
        self.attitudes = ned_attitudes(run.body_axes_enu)

    def __len__(self) -> int:
        return int(self.t_s.size)

    def at(self, k: int) -> FlightSample:
        """Sample k (0-based) of the flight."""
        state = self.run.track.take(k)
        baro = self.readings.barometer.take(k)
        gi = int(self._gps_index[k])
        fix = self.readings.gps.take(gi) if gi >= 0 else None
        new = gi >= 0 and (k == 0 or int(self._gps_index[k - 1]) != gi)
        t_prev = -math.inf if k == 0 else float(self.t_s[k - 1])
        t_now = float(self.t_s[k])
        events = tuple(e for e in self._events if t_prev < e.t_s <= t_now + 1e-9)
        mag = self.readings.magnetometer_t[k]
        return FlightSample(state, baro, fix, new, (float(mag[0]), float(mag[1]), float(mag[2])),
                            events, pitot_differential_pa(state.pressure_pa, state.mach))


class FlightStepper:
    """The attitude of a precomputed flight, handed out as `sim.integrate.Stepper` does
    (`observe`, `advance`, `peek`, `t_s`, `close`), for `sim.instruments`'s
    InstrumentedStepper. A whole flight cannot be retuned live (its trajectory and
    attitude are computed before the run): `retune` raises ValueError."""

    def __init__(self, observation: Observation) -> None:
        self.observation = observation
        self.index = 0
        self.model = None

    def __len__(self) -> int:
        return int(np.asarray(self.observation.t_s).size)

    @property
    def t_s(self) -> float:
        return float(self.observation.t_s[self.index])

    def observe(self) -> Observation:
        return self.observation.take(self.index)

    def peek(self, n: int) -> list[Observation]:
        last = len(self) - 1
        return [self.observation.take(min(self.index + 1 + i, last)) for i in range(n)]

    def advance(self) -> Observation:
        self.index = min(self.index + 1, len(self) - 1)
        return self.observation.take(self.index)

    def retune(self, model: object) -> None:
        raise ValueError("a whole flight is computed before the run: no live retune")

    def close(self) -> None:
        pass


def build_flight(scenario, vehicle, seed: int) -> tuple[FlightSolution, FlightFeed]:
    """Fly `scenario` (flight = true) with `vehicle` and measure the flight instruments
    (every draw from a Generator seeded with [seed, 14], as `burnout simulate` does)."""
    from sim.flight import simulate_flight
    from sim.flight_instruments import measure_flight

    run = simulate_flight(scenario, vehicle)
    readings = measure_flight(run, np.random.default_rng([seed, 14]))
    return run, FlightFeed(run, readings)

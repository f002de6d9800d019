"""One call from a scenario to a run: load its vehicle, build the model, integrate."""

from __future__ import annotations

from sim.integrate import AttitudeSolution, integrate
from sim.model import ElasticCoupling, build_model
from sim.scenario import Scenario, load_scenario
from sim.vehicle import Vehicle, load_vehicle


def simulate(
    scenario: Scenario | str,
    *,
    vehicle: Vehicle | None = None,
    elastic: ElasticCoupling | None = None,
    method: str = "exact",
) -> AttitudeSolution:
    """Run `scenario` (a Scenario or a packaged name/path) for its duration at its rate.

    The vehicle defaults to the one the scenario names; `method` is `sim.integrate.
    integrate`'s ("exact": the real-time path's numbers bit for bit; "structured":
    faster, equal to rounding).
    """
    sc = load_scenario(scenario) if isinstance(scenario, str) else scenario
    veh = vehicle if vehicle is not None else load_vehicle(sc.vehicle)
    return integrate(build_model(veh, sc, elastic), sc.duration_s, sc.rate_hz, method=method)

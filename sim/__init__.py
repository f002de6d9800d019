"""Attitude dynamics of a sounding rocket after motor burnout (the paper's integrated method).

`sim` is the numeric core: vehicle and scenario data, the point-mass trajectory, the
equations of motion, the integrators, the structural and sensor models. It knows nothing
of the wire or of log files. SI units throughout (the vehicle files' imperial inputs are
converted once, where they are read).

The public API, in the order a user meets it::

    from sim import load_scenario, load_vehicle, simulate, build_instruments, exo_cone_of

    sc = load_scenario("case5")                  # a packaged scenario or a .toml path
    run = simulate(sc)                           # AttitudeSolution: .observation, .t_s
    readings = build_instruments(load_vehicle(sc.vehicle), sc, "mems-typical").measure(
        run.observation)                         # gyro, accel, validity mask, faults applied

The names below are imported on first use, so `import sim` (and `sim.errors`) stays
free of scipy for the command line's quick start.
"""

from __future__ import annotations

from sim.lazy_api import lazy_api

# public name -> the module that defines it
_EXPORTS = {
    "InputError": "sim.errors",
    "Scenario": "sim.scenario",
    "load_scenario": "sim.scenario",
    "packaged_scenario_names": "sim.scenario",
    "Vehicle": "sim.vehicle",
    "load_vehicle": "sim.vehicle",
    "packaged_vehicle_names": "sim.vehicle",
    "build_model": "sim.model",
    "Observation": "sim.model",
    "simulate": "sim.simulation",
    "Stepper": "sim.integrate",
    "build_instruments": "sim.instruments",
    "Readings": "sim.instruments",
    "ImuSample": "sim.instruments",
    "exo_cone": "sim.coning",
    "exo_cone_of": "sim.coning",
    "ExoCone": "sim.coning",
    "simulate_flight": "sim.flight",
    "FlightSolution": "sim.flight",
    "FlightRun": "sim.flight",  # deprecated name of FlightSolution
}

__all__, __getattr__, __dir__ = lazy_api(__name__, _EXPORTS)

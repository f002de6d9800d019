"""Recorded flight logs against simulation: readers for CSV (CATS, Altus Metrum), MAVLink
tlogs, DataFlash, ULog and MCAP, alignment on events or by cross-correlation, metrics,
and a Rerun overlay.

The public API::

    from replay import load_recording, simulate_scenario, compare_flight

    recorded = load_recording("flight.ulg")          # a Trace; timestamps checked
    simulated = simulate_scenario("case5")           # the same instruments as burnout run
    flight = compare_flight("flight", recorded, simulated, how="auto")
    print(flight.metrics)                            # per-axis RMS, peaks, frequencies

Every reader says which topic, instance and columns it chose, and warns (one line each)
about implausible data. Names are imported on first use.
"""

from __future__ import annotations

from sim.lazy_api import lazy_api

_EXPORTS = {
    "load_recording": "replay.load",
    "load_simulation": "replay.load",
    "simulate_scenario": "replay.load",
    "remap_axes": "replay.load",
    "compare_flight": "replay.session",
    "flights_table": "replay.session",
    "Flight": "replay.session",
    "dominant_frequency": "replay.metrics",
    "coning_envelope": "replay.metrics",
    "write_rrd": "replay.overlay",
    "OverlayData": "replay.overlay",
}

__all__, __getattr__, __dir__ = lazy_api(__name__, _EXPORTS)

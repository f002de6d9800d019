"""The wire side of burnout: a MAVLink vehicle and plain UDP, paced to the wall clock, and
the MCAP recording and live viewers of what was sent.

The public API::

    from sim import load_scenario
    from telemetry import RunConfig, run, read_messages

    summary = run(RunConfig(load_scenario("case5"), speed=None, mcap="case5.mcap"))
    frames = read_messages("case5.mcap", topics=["/imu/gyro"])   # (topic, log_time, msg)

`RunConfig` holds everything a run needs (endpoints such as ``udpout:127.0.0.1:14550``,
stream rates, faults, sensors, live viewers); `run` steps, paces, sends and records until
the end of the scenario or a stop event, and returns a `RunSummary`. Names are imported
on first use, so importing the package costs nothing until then.
"""

from __future__ import annotations

from sim.lazy_api import lazy_api

_EXPORTS = {
    "RunConfig": "telemetry.run_config",
    "RunSummary": "telemetry.run_config",
    "Runner": "telemetry.runner",
    "run": "telemetry.runner",
    "McapRecorder": "telemetry.mcap_recorder",
    "read_messages": "telemetry.mcap_reader",
    "read_summary": "telemetry.mcap_reader",
    "recover": "telemetry.mcap_reader",
    "MavlinkVehicle": "telemetry.mavlink_vehicle",
    "open_link": "telemetry.links",
    "parse_endpoint": "telemetry.links",
    "Trace": "telemetry.trace",
}

__all__, __getattr__, __dir__ = lazy_api(__name__, _EXPORTS)

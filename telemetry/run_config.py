"""What a run is given and what it reports: `RunConfig` (everything `burnout run` needs),
`RunConfigError` (a bad field, named as the library names it), `RunSummary` and its
lines for stderr, the default recording path and the software versions recorded.

Apart from the loop (telemetry.runner) so that the command line can build and check a
configuration, and describe a summary, without importing the loop's dependencies.
"""

from __future__ import annotations

import platform
from array import array
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import metadata as importlib_metadata
from pathlib import Path
from typing import TYPE_CHECKING, Any

from sim.errors import InputError
from sim.scenario import Scenario, read_scenario_file
from telemetry.fault_spec import SCENARIO_KEYS, FaultAssignment, scenario_link_faults
from telemetry.links import DEFAULT_MAVLINK
from telemetry.pacing import PacerStats

if TYPE_CHECKING:
    from telemetry.mcap_recorder import RecorderStats


class RunConfigError(InputError):
    """A bad value of a RunConfig field: the field's name is the error's `origin` (the
    library argument that carried it), `detail` says what was expected. The command line
    maps the field to its flag (burnout/commands/run.py, `InputError.renamed`); the
    library knows no flags."""

    def __init__(self, field: str, text: str) -> None:
        super().__init__(text, origin=field)


@dataclass(frozen=True)
class RunConfig:
    """Everything a run needs. Times in s, rates in Hz; speed None = as fast as possible."""

    scenario: Scenario
    vehicle_file: str | None = None
    speed: float | None = 1.0
    mavlink: tuple[str, ...] = (DEFAULT_MAVLINK,)
    mavlink_version: int = 2
    sysid: int = 1
    hil: bool = False
    stream_rates: tuple[tuple[str, float], ...] = ()
    signing_key: bytes | None = None
    udp: str | None = None
    udp_format: str = "binary"  # or "json"
    mcap: str | None = None  # path; None = no recording
    sensors: str | None = None
    linger_s: float = 0.0  # keep answering (in STANDBY) after the end
    status: str = "auto"  # "auto" (tty line or periodic lines), "lines", "off"
    record_lateness: bool = False
    prefetch: bool = True  # compute the next chunk in phases in the loop's slack
    # SCHED_FIFO priority (1-99) of the loop's thread during a paced run; None: the
    # default policy (with its short slice: telemetry.scheduler).
    realtime_priority: int | None = None
    faults: tuple[FaultAssignment, ...] = ()  # link faults (--faults); replace the next
    # The scenario file's link faults (its `link_faults` key: `RunConfig.from_scenario_file`
    # or telemetry.fault_spec.scenario_link_faults), used when `faults` is empty.
    scenario_link_faults: tuple[FaultAssignment, ...] = ()
    sensor_faults: str = ""  # added after the scenario's sensor_faults (--sensor-faults)
    scenario_origin: str = ""  # where the scenario came from, for error messages
    # Live viewing (telemetry.live); off by default, and then the loop does not pay for it.
    foxglove: str | None = None  # Foxglove WebSocket server "HOST:PORT" ("" = 127.0.0.1:8765)
    rerun: bool = False  # spawn a Rerun viewer and stream gyro/attitude to it
    rerun_connect: str | None = None  # or stream to this Rerun gRPC URL

    @classmethod
    def from_scenario_file(cls, name_or_path: str | Path, **fields: Any) -> RunConfig:
        """The config of a packaged scenario (by name) or scenario file, with the file's
        link faults (its `link_faults` key) and its name for messages; `fields` are the
        other RunConfig fields. Raises InputError naming the file and field."""
        doc = read_scenario_file(name_or_path, claim=SCENARIO_KEYS)
        fields.setdefault("scenario_origin", str(name_or_path))
        return cls(doc.scenario,
                   scenario_link_faults=scenario_link_faults(doc.claimed,
                                                             fields["scenario_origin"]),
                   **fields)


@dataclass
class RunSummary:
    """What happened. `lateness_s` is per sample when RunConfig.record_lateness."""

    samples: int
    pacer: PacerStats
    interrupted: bool
    sim_time_s: float
    frames: dict[str, int]
    parse_errors: int
    refused: int
    udp_sent: int
    mcap: RecorderStats | None
    notes: list[str] = field(default_factory=list)
    lateness_s: array | None = None
    faults: dict[str, dict[str, int]] = field(default_factory=dict)  # endpoint -> kind -> n


def default_mcap_path(scenario: Scenario, now: datetime | None = None) -> str:
    """runs/YYYYMMDD-HHMMSS-<scenario>.mcap (UTC)."""
    now = now or datetime.now(UTC)
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in scenario.name)
    return str(Path("runs") / f"{now:%Y%m%d-%H%M%S}-{safe}.mcap")


def software_versions() -> dict[str, str]:
    """Versions of the package and the libraries the recording depends on."""
    out = {"python": platform.python_version()}
    for dist in ("burnout", "numpy", "scipy", "pymavlink", "mcap", "foxglove-sdk"):
        try:
            out[dist] = importlib_metadata.version(dist)
        except importlib_metadata.PackageNotFoundError:
            out[dist] = "unknown"
    return out


def describe(summary: RunSummary) -> list[str]:
    """Final summary lines for stderr."""
    p = summary.pacer
    lines = [
        f"{'interrupted' if summary.interrupted else 'done'}: {summary.samples} samples, "
        f"simulated {summary.sim_time_s:.3f} s in {p.elapsed_s:.3f} s wall, "
        f"{p.late} late (max {p.max_lateness_s * 1e3:.2f} ms)",
        "MAVLink frames sent: " + (", ".join(f"{k} {v}" for k, v in sorted(summary.frames.items()))
                                   or "none"),
    ]
    if summary.parse_errors:
        lines.append(f"MAVLink input ignored: {summary.parse_errors} bad frames")
    if summary.udp_sent:
        lines.append(f"plain UDP datagrams sent: {summary.udp_sent}")
    if summary.mcap is not None:
        m = summary.mcap
        lines.append(f"MCAP: {m.path} ({sum(m.messages.values())} messages)")
    lines += summary.notes
    return lines



def check_realtime(config: RunConfig) -> None:
    """`realtime_priority`: 1-99, for a paced run only (a loop that never sleeps at
    SCHED_FIFO would take its CPU from everything else), and one the OS grants (tried in
    a thread of its own). Raises RunConfigError naming the field."""
    prio = config.realtime_priority
    if prio is None:
        return
    if not 1 <= prio <= 99:
        raise RunConfigError("realtime_priority", f"expected 1..99, got {prio}")
    if config.speed is None:
        raise RunConfigError("realtime_priority",
                             "a real-time priority is for a paced run, not as fast as "
                             "possible (speed max): that loop never sleeps")
    from telemetry.scheduler import realtime_refusal

    why = realtime_refusal(prio)
    if why is not None:
        raise RunConfigError("realtime_priority", why)


def recording_metadata(config: RunConfig, vehicle_model, links) -> dict[str, dict[str, str]]:
    """The MCAP metadata records of a run: scenario, vehicle, faults, sensors, software,
    run (telemetry.mcap_recorder writes them after the header)."""
    import dataclasses
    import json

    from sim.instruments import accel_position_m
    from telemetry.faults import FaultyLink

    c, sc = config, config.scenario
    return {
        "scenario": {"name": sc.name, "figure": sc.figure,
                     "json": json.dumps(dataclasses.asdict(sc), sort_keys=True)},
        "vehicle": {"name": vehicle_model.name, "file": str(vehicle_model.source_file)},
        "faults": {"seed": str(sc.seed),
                   **{lk.endpoint.url: lk.faults.text() or "none"
                      for lk in links if isinstance(lk, FaultyLink)}},
        "sensors": {"preset": c.sensors or "ideal", "seed": str(sc.seed),
                    "faults": "; ".join(t for t in (sc.sensor_faults, c.sensor_faults)
                                        if t.strip()),
                    "accel_position_m": json.dumps(accel_position_m(vehicle_model))},
        "software": software_versions(),
        "run": {"rate_hz": repr(sc.rate_hz), "duration_s": repr(sc.duration_s),
                "speed": "max" if c.speed is None else repr(c.speed),
                "mavlink": " ".join(c.mavlink), "mavlink_version": str(c.mavlink_version),
                "udp": c.udp or "", "hil": str(c.hil), "sysid": str(c.sysid),
                "started_utc": datetime.now(UTC).isoformat(timespec="seconds"),
                **({} if c.realtime_priority is None
                   else {"realtime_priority": str(c.realtime_priority)})},
    }

"""What the run loop says about itself: the status line's link states, the start line's
hints on how to watch a link, flight-event texts, plain-UDP dropout flags and the notes
of the run's summary."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import TYPE_CHECKING

from telemetry import udp_plain
from telemetry.links import parse_endpoint

if TYPE_CHECKING:
    from telemetry.flight_feed import FlightSample

GCS_TIMEOUT_S = 5.0


def link_state(links: Sequence, gcs_seen_on: Sequence[float | None]) -> str:
    """Each link's state for the status line: connection, ground-station heartbeat (seen
    within GCS_TIMEOUT_S, monotonic time), frames the OS refused."""
    parts = []
    now = time.monotonic()
    for lk, seen in zip(links, gcs_seen_on, strict=True):
        gcs = ("GCS heartbeat" if seen is not None and now - seen < GCS_TIMEOUT_S
               else "GCS lost" if seen is not None else "no GCS yet")
        refused = getattr(lk, "inner", lk).refused_frames
        parts.append(f"{lk.state} ({gcs}, {refused} refused by the OS)")
    return "; ".join(parts) or "no MAVLink"


def watch_hint(url: str) -> str:
    """How a ground station connects to the link `url`: the MAVProxy command line and
    the QGroundControl setting (its default UDP link listens on 14550)."""
    try:
        ep = parse_endpoint(url)
    except ValueError:
        return ""
    hp = f"{ep.host}:{ep.port}"
    # --streamrate -1: keep the vehicle's stream rates (MAVProxy's default 4 Hz replaces
    # them, README "Ground stations").
    mp = "mavproxy.py --streamrate -1 --master="
    if ep.kind == "udpout":
        qgc = ("QGroundControl listens on UDP 14550 by default" if ep.port == 14550
               else f"QGroundControl: a UDP comm link listening on port {ep.port}")
        return f"{mp}udpin:{hp} or {qgc}"
    if ep.kind == "udpin":
        return f"{mp}udpout:{hp} or QGroundControl: a UDP comm link with server {hp}"
    if ep.kind == "tcpin":
        return f"{mp}tcp:{hp} or QGroundControl: a TCP comm link to {hp}"
    if ep.kind == "tcp":
        return f"{mp}tcpin:{hp} (a ground station must listen there)"
    return f"the ground station on the other end of {ep.host} at {ep.port} baud"


def flight_event_text(event, fs: FlightSample) -> str:
    """The STATUSTEXT of a flight event (liftoff, staging, burnout, apogee...)."""
    from telemetry.mavlink_flight import event_text

    return event_text(event.name, event.stage, event.t_s, fs.state.alt_msl_m)


def udp_dropout_flags(rd) -> int:
    """Plain-UDP flag bits of the channels a sensor dropout silenced on this sample."""
    return ((0 if all(rd.gyro_valid) else udp_plain.FLAG_GYRO_DROPOUT)
            | (0 if all(rd.accel_valid) else udp_plain.FLAG_ACCEL_DROPOUT)
            | (0 if rd.yaw_gyro_valid else udp_plain.FLAG_YAW_GYRO_DROPOUT))


def end_notes(vehicle, links: Sequence, mcap_stats, live) -> tuple[list[str], dict]:
    """The summary's notes (bandwidth, frames dropped on full links, samples not recorded
    or not sent live, failures, faults injected) and the faults injected per link."""
    from telemetry.faults import FaultyLink

    notes = list(vehicle.bandwidth_notes)
    dropped = {lk.endpoint.url: lk.dropped_frames for lk in links if lk.dropped_frames}
    if dropped and any(lk.bytes_per_s for lk in links):
        notes.append(f"frames dropped on full links: {dropped}")
    if mcap_stats is not None and mcap_stats.dropped:
        why = "after the writer failed" if mcap_stats.error else "writer queue full"
        notes.append(f"MCAP: {mcap_stats.dropped} samples not recorded ({why})")
    if mcap_stats is not None and mcap_stats.error:
        notes.append(f"MCAP writer failed: {mcap_stats.error}")
    if live is not None and live.dropped:
        notes.append(f"live viewers: {live.dropped} samples not sent (behind)")
    if live is not None:
        notes += [f"live viewer failed: {e}" for e in live.errors]
    faults = {lk.endpoint.url: dict(sorted(lk.counts.by_kind.items()))
              for lk in links if isinstance(lk, FaultyLink) and lk.counts.by_kind}
    for url, kinds in faults.items():
        notes.append(f"faults injected on {url}: "
                     + ", ".join(f"{k} {n}" for k, n in kinds.items()))
    return notes, faults

"""Byte transports for the telemetry links, named by URL.

    udpout:HOST:PORT   send to HOST:PORT; replies to our source port are read
    udpin:HOST:PORT    bind HOST:PORT; answer whoever talks first
    tcpin:HOST:PORT    listen on HOST:PORT; serve several clients at once
    tcp:HOST:PORT      connect to a server (retried once a second until it answers)
    serial:DEV:BAUD    a serial device (pyserial), paced to BAUD/10 bytes per second

Every socket is non-blocking: `send` never waits and `poll` returns what has arrived.
Queues are bounded: a TCP client that does not read, or a serial line that is full,
loses whole frames (counted in `dropped_frames`), never the process's memory. Hosts
default to 127.0.0.1. No MAVLink here: the links carry bytes.
"""

from __future__ import annotations

from collections.abc import Sequence

from telemetry.links.base import (
    DEFAULT_MAVLINK,
    LINK_KINDS,
    Endpoint,
    Link,
    local_address_for,
    parse_endpoint,
)
from telemetry.links.serial_port import SERIAL_BITS_PER_BYTE, SerialLink
from telemetry.links.tcp import MAX_TCP_CLIENTS, TCP_QUEUE_BYTES, TcpInLink, TcpLink
from telemetry.links.udp import UdpInLink, UdpOutLink

__all__ = [
    "DEFAULT_MAVLINK", "LINK_KINDS", "MAX_TCP_CLIENTS", "SERIAL_BITS_PER_BYTE",
    "TCP_QUEUE_BYTES", "Endpoint",
    "Link", "SerialLink", "TcpInLink", "TcpLink", "UdpInLink", "UdpOutLink",
    "local_address_for", "open_link", "parse_endpoint", "wake_fds",
]


def open_link(endpoint: Endpoint) -> Link:
    """Open the transport an endpoint names. Raises ValueError if it cannot."""
    cls = {
        "udpout": UdpOutLink,
        "udpin": UdpInLink,
        "tcpin": TcpInLink,
        "tcp": TcpLink,
        "serial": SerialLink,
    }[endpoint.kind]
    try:
        return cls(endpoint)
    except OSError as exc:
        raise ValueError(f"cannot open {endpoint.url}: {exc.strerror or exc}") from None


def wake_fds(links: Sequence[Link]) -> list[int] | None:
    """Every link's descriptors to watch for input (`Link.wake_fds`; a wrapped link's,
    as `telemetry.faults.FaultyLink`, are its inner link's); None if one of the links
    must be polled at every sample."""
    fds: list[int] = []
    for lk in links:
        own = getattr(lk, "inner", lk).wake_fds()
        if own is None:
            return None
        fds += own
    return fds

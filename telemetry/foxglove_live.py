"""Live Foxglove viewing: the run's channels served over the Foxglove WebSocket protocol.

`burnout run --foxglove [HOST:PORT]` starts foxglove-sdk's server (`foxglove.start_server`,
subprotocol foxglove.websocket.v1) on 127.0.0.1:8765 unless told otherwise, in its own
`foxglove.Context` (nothing global), and advertises the same channels, schemas and JSON
messages as the MCAP recording (`telemetry.channels`): open Foxglove, "Open connection",
ws://127.0.0.1:8765. Messages are dated with the wall-clock emission time, like the
recording's log times. A channel nobody subscribed to is not encoded at all.
"""

from __future__ import annotations

from sim.errors import InputError
from telemetry.channels import Encoder, WallClock, schemas

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


def parse_hostport(text: str | None) -> tuple[str, int]:
    """'HOST:PORT', ':PORT', 'PORT' or 'HOST' (None or '': the default, loopback)."""
    if not text:
        return DEFAULT_HOST, DEFAULT_PORT
    host, sep, port = text.rpartition(":")
    if not sep:
        if text.isdigit():
            host, port = "", text
        else:
            host, port = text, str(DEFAULT_PORT)
    try:
        n = int(port)
    except ValueError:
        raise InputError(f"expected HOST:PORT, got {text!r}", origin="foxglove") from None
    if not 0 <= n <= 65535:
        raise InputError(f"port {n} out of range 0..65535", origin="foxglove")
    return host.strip("[]") or DEFAULT_HOST, n


class FoxgloveLive:
    """A live sink (`telemetry.live.LiveSink`) serving the run's channels to Foxglove."""

    def __init__(self, names: tuple[str, ...], host: str = DEFAULT_HOST,
                 port: int = DEFAULT_PORT) -> None:
        import foxglove

        self.encoder = Encoder(names)
        self.context = foxglove.Context()
        self.channels = {
            topic: foxglove.Channel(topic, schema=schema, context=self.context)
            for topic, (_name, schema) in schemas(names).items()
        }
        try:
            self.server = foxglove.start_server(name="burnout", host=host, port=port,
                                                context=self.context)
        except Exception as exc:  # the port is taken, or the host is not ours
            raise InputError(f"cannot serve on {host}:{port}: {exc}", origin="foxglove") from None
        self.host = host
        self.port = self.server.port

    def describe(self) -> str:
        return f"Foxglove: ws://{self.host}:{self.port}"

    def write(self, items: list[tuple], clock: WallClock) -> None:
        """Log one batch of packed samples on the channels somebody subscribed to."""
        live = {t: ch for t, ch in self.channels.items() if ch.has_sinks()}
        if not live:
            return
        ns = clock.ns
        for item in items:
            for topic, t_s, _seq, data in self.encoder.encode(item, clock):
                ch = live.get(topic)
                if ch is not None:
                    ch.log(data, log_time=ns(t_s))

    def close(self) -> None:
        self.server.stop()

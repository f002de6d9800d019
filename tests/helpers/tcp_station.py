"""A pymavlink ground station on a TCP link to a `burnout run` in this process: every
message of a run as fast as possible, none lost (the kernel buffers what the station has
not read yet, where a UDP socket would drop it).

The run starts once the station's heartbeat has arrived and the station reads until the
end-of-run STATUSTEXT: synchronisation by events; the time-outs only bound a hung run.
"""

from __future__ import annotations

import socket
import threading
import time

from pymavlink.dialects.v20 import common as m2

from sim.scenario import Scenario
from telemetry.runner import RunConfig, Runner


def free_tcp_port() -> int:
    """A loopback TCP port free at the time of asking."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def collect(sock: socket.socket, out: list, done: threading.Event, timeout_s: float) -> None:
    """Parse every frame arriving on the TCP stream `sock` into `out` until the end-of-run
    STATUSTEXT (then set `done`), the stream closes, or `timeout_s` passes."""
    mav = m2.MAVLink(None)
    mav.robust_parsing = True
    sock.settimeout(0.5)
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        try:
            data = sock.recv(65536)
        except TimeoutError:
            continue
        if not data:
            return
        for m in mav.parse_buffer(data) or []:
            out.append(m)
            if m.get_type() == "STATUSTEXT" and m.text.startswith("end of run"):
                done.set()
                return


def run_to_tcp_station(scenario: Scenario, stream_rates: tuple[tuple[str, float], ...],
                       timeout_s: float, **config):
    """`scenario` run as fast as possible (`speed=None`) with `stream_rates` to a station
    on a tcpin link (`config`: more RunConfig fields, e.g. mcap): (the run's summary,
    every message the station got, in order)."""
    port = free_tcp_port()
    runner = Runner(RunConfig(scenario, mavlink=(f"tcpin:127.0.0.1:{port}",), speed=None,
                              status="off", stream_rates=stream_rates, **config))
    sock = socket.create_connection(("127.0.0.1", port), timeout=timeout_s)
    try:
        gcs = m2.MAVLink(None, srcSystem=255, srcComponent=190)
        sock.sendall(gcs.heartbeat_encode(m2.MAV_TYPE_GCS, m2.MAV_AUTOPILOT_INVALID, 0, 0,
                                          0).pack(gcs))
        end = time.monotonic() + timeout_s
        while runner.vehicle.gcs_seen_on[0] is None and time.monotonic() < end:
            runner.vehicle.service()
            time.sleep(0.01)  # polling the socket, not synchronising: the heartbeat decides
        assert runner.vehicle.gcs_seen_on[0] is not None, "the station's heartbeat never arrived"
        msgs: list = []
        done = threading.Event()
        reader = threading.Thread(target=collect, args=(sock, msgs, done, 4 * timeout_s),
                                  daemon=True)
        reader.start()
        summary = runner.run()
        reader.join(4 * timeout_s)
    finally:
        sock.close()
    assert done.is_set(), "the end-of-run STATUSTEXT never arrived"
    return summary, msgs

"""Link fault specs: the text of `--faults` and of a scenario file's `link_faults` key,
parsed into `LinkFaults` (what to inject on one link) and assigned to the run's endpoints.

Link faults are the wire's configuration, so telemetry reads them: `sim.Scenario` has no
such field, and a scenario file's ``link_faults`` is claimed here (`SCENARIO_KEYS`,
`scenario_link_faults`) when the file is read (`sim.scenario.read_scenario_file`).

The grammar and the meaning of each fault are in `telemetry.faults`, which applies them.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass

from sim.errors import InputError

JITTER_KINDS = ("normal", "uniform", "exponential")
# The key of a scenario file that holds its link faults ('[ENDPOINT@]SPEC; ...'), and the
# keys of a scenario file that telemetry reads (claimed when the file is read).
SCENARIO_FIELD = "link_faults"
SCENARIO_KEYS = (SCENARIO_FIELD,)
DEFAULT_REORDER_WINDOW = 3
DEFAULT_RADIO_BUFFER_BYTES = 2048  # SiK radios buffer about 2 kB on the serial side


@dataclass(frozen=True)
class LinkFaults:
    """A link fault spec. Probabilities in [0, 1], times in s, baud in bit/s (0 = no cap).

    `outages` are [start_s, end_s) windows of link time.
    """

    loss: float = 0.0
    burst_rate: float = 0.0
    burst_len: float = 0.0  # mean burst length, frames (>= 1 when burst_rate > 0)
    latency_s: float = 0.0
    jitter_s: float = 0.0
    jitter_kind: str = "normal"
    dup: float = 0.0
    reorder: float = 0.0
    reorder_window: int = DEFAULT_REORDER_WINDOW
    ber: float = 0.0
    outages: tuple[tuple[float, float], ...] = ()
    baud: float = 0.0
    buffer_bytes: int = DEFAULT_RADIO_BUFFER_BYTES

    @property
    def active(self) -> bool:
        """Whether anything is injected at all."""
        return self != LinkFaults()

    def text(self) -> str:
        """The spec as text that `parse_link_faults` reads back to an equal spec."""
        parts = []
        if self.loss:
            parts.append(f"loss={self.loss!r}")
        if self.burst_rate:
            parts.append(f"burst={self.burst_rate!r}:{self.burst_len!r}")
        if self.latency_s:
            parts.append(f"latency={self.latency_s!r}s")
        if self.jitter_s:
            parts.append(f"jitter={self.jitter_s!r}s:{self.jitter_kind}")
        if self.dup:
            parts.append(f"dup={self.dup!r}")
        if self.reorder:
            parts.append(f"reorder={self.reorder!r}:{self.reorder_window}")
        if self.ber:
            parts.append(f"ber={self.ber!r}")
        parts += [f"outage={a!r}-{b!r}" for a, b in self.outages]
        if self.baud:
            parts.append(f"baud={self.baud!r}")
            if self.buffer_bytes != DEFAULT_RADIO_BUFFER_BYTES:
                parts.append(f"buffer={self.buffer_bytes}")
        return ",".join(parts)


# ----- parsing ------------------------------------------------------------------

_DURATION = re.compile(r"^\s*([-+0-9.eE]+)\s*(ms|s|us)?\s*$")


class FaultSpecError(ValueError):
    """A malformed fault spec; the message names the item and what was expected."""


def _float(item: str, text: str, what: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise FaultSpecError(f"{item!r}: expected {what}, got {text!r}") from None
    if not math.isfinite(v):
        raise FaultSpecError(f"{item!r}: expected {what}, got {text!r}")
    return v


def _prob(item: str, text: str) -> float:
    v = _float(item, text, "a probability in [0, 1]")
    if not 0.0 <= v <= 1.0:
        raise FaultSpecError(f"{item!r}: expected a probability in [0, 1], got {text!r}")
    return v


def _duration_s(item: str, text: str) -> float:
    m = _DURATION.match(text)
    if not m:
        raise FaultSpecError(f"{item!r}: expected a duration such as 50ms or 0.05s, got {text!r}")
    v = _float(item, m.group(1), "a duration such as 50ms or 0.05s")
    unit = m.group(2) or "s"
    v *= {"s": 1.0, "ms": 1e-3, "us": 1e-6}[unit]
    if v < 0:
        raise FaultSpecError(f"{item!r}: expected a duration >= 0, got {text!r}")
    return v


def parse_link_faults(text: str) -> LinkFaults:
    """'loss=0.1,latency=50ms' -> LinkFaults. Raises FaultSpecError (one line)."""
    kw: dict[str, object] = {}
    outages: list[tuple[float, float]] = []
    for raw in text.split(","):
        item = raw.strip()
        if not item:
            continue
        key, sep, value = item.partition("=")
        key, value = key.strip().lower(), value.strip()
        if not sep or not value:
            raise FaultSpecError(f"{item!r}: expected KEY=VALUE")
        if key in kw and key != "outage":
            raise FaultSpecError(f"{item!r}: {key} given twice")
        if key == "loss":
            kw["loss"] = _prob(item, value)
        elif key == "burst":
            rate, sep2, length = value.partition(":")
            if not sep2:
                raise FaultSpecError(f"{item!r}: expected burst=RATE:MEAN_LENGTH (e.g. 0.1:8)")
            r = _prob(item, rate)
            n = _float(item, length, "a mean burst length in frames >= 1")
            if n < 1.0:
                raise FaultSpecError(f"{item!r}: expected a mean burst length >= 1 frame")
            if r >= 1.0:
                raise FaultSpecError(f"{item!r}: expected a burst loss rate below 1")
            kw["burst"] = None
            kw["burst_rate"], kw["burst_len"] = r, n
        elif key == "latency":
            kw["latency_s"] = _duration_s(item, value)
        elif key == "jitter":
            amount, _, kind = value.partition(":")
            kind = kind.strip().lower() or "normal"
            if kind not in JITTER_KINDS:
                raise FaultSpecError(
                    f"{item!r}: expected jitter=DURATION[:{'|'.join(JITTER_KINDS)}]")
            kw["jitter_s"] = _duration_s(item, amount)
            kw["jitter_kind"] = kind
        elif key == "dup":
            kw["dup"] = _prob(item, value)
        elif key == "reorder":
            p, sep2, window = value.partition(":")
            kw["reorder"] = _prob(item, p)
            if sep2:
                w = _float(item, window, "a window of 1 or more frames")
                if w < 1 or w != int(w):
                    raise FaultSpecError(f"{item!r}: expected a window of 1 or more frames")
                kw["reorder_window"] = int(w)
        elif key == "ber":
            kw["ber"] = _prob(item, value)
        elif key == "outage":
            a, sep2, b = value.partition("-")
            if not sep2:
                raise FaultSpecError(f"{item!r}: expected outage=T1-T2 (seconds, T1 < T2)")
            t1 = _float(item, a, "outage=T1-T2 (seconds)")
            t2 = _float(item, b, "outage=T1-T2 (seconds)")
            if not 0 <= t1 < t2:
                raise FaultSpecError(f"{item!r}: expected 0 <= T1 < T2, got {t1:g}-{t2:g}")
            outages.append((t1, t2))
        elif key == "baud":
            v = _float(item, value, "a baud rate > 0 (bit/s)")
            if v <= 0:
                raise FaultSpecError(f"{item!r}: expected a baud rate > 0 (bit/s)")
            kw["baud"] = v
        elif key == "buffer":
            v = _float(item, value, "a radio buffer size in bytes >= 300")
            if v < 300 or v != int(v):
                raise FaultSpecError(f"{item!r}: expected a radio buffer size in bytes >= 300")
            kw["buffer_bytes"] = int(v)
        else:
            raise FaultSpecError(
                f"{item!r}: unknown fault {key!r} (expected loss, burst, latency, jitter, dup, "
                "reorder, ber, outage, baud, buffer)")
    kw.pop("burst", None)
    if "buffer_bytes" in kw and "baud" not in kw:
        raise FaultSpecError("buffer= needs baud= (it is the radio's buffer)")
    return LinkFaults(**kw, outages=tuple(sorted(outages)))  # type: ignore[arg-type]


@dataclass(frozen=True)
class FaultAssignment:
    """Which link a spec applies to: `endpoint` is a --mavlink URL, or None for all."""

    endpoint: str | None
    faults: LinkFaults


def parse_fault_option(text: str) -> FaultAssignment:
    """'[ENDPOINT@]SPEC', e.g. 'udpout:127.0.0.1:14551@loss=0.2'. Raises FaultSpecError."""
    target, sep, spec = text.rpartition("@")
    if sep and not target:
        raise FaultSpecError(f"{text!r}: expected ENDPOINT@SPEC with an endpoint before '@'")
    return FaultAssignment(target.strip() or None, parse_link_faults(spec))


def assign(options: Sequence[FaultAssignment], urls: Sequence[str]) -> list[LinkFaults]:
    """The spec of each endpoint (in `urls` order): its own, else the general one, else none.

    Raises FaultSpecError for an endpoint named in a spec that is not among `urls`, or
    for two specs for the same endpoint.
    """
    general: LinkFaults | None = None
    own: dict[str, LinkFaults] = {}
    for opt in options:
        if opt.endpoint is None:
            if general is not None:
                raise FaultSpecError("two fault specs for all links: name an endpoint (URL@SPEC)")
            general = opt.faults
            continue
        if opt.endpoint not in urls:
            raise FaultSpecError(
                f"{opt.endpoint!r}@...: no such endpoint among the links (have: {', '.join(urls)})")
        if opt.endpoint in own:
            raise FaultSpecError(f"{opt.endpoint!r}: two fault specs for one endpoint")
        own[opt.endpoint] = opt.faults
    return [own.get(u, general or LinkFaults()) for u in urls]


def scenario_link_faults(claimed: dict[str, object], origin: str) -> tuple[FaultAssignment, ...]:
    """The link faults of a scenario file, from its claimed keys
    (`sim.scenario.ScenarioFile.claimed`): '[ENDPOINT@]SPEC' items separated by ';'.

    Raises InputError naming `origin` (the file) and the field.
    """
    text = claimed.get(SCENARIO_FIELD, "")
    if not isinstance(text, str):
        raise InputError(f"expected a string such as 'loss=0.05; URL@dup=0.1', got {text!r}",
                         origin=origin, field=SCENARIO_FIELD)
    try:
        return tuple(parse_fault_option(t) for t in text.split(";") if t.strip())
    except FaultSpecError as exc:
        raise InputError(str(exc), origin=origin, field=SCENARIO_FIELD) from None

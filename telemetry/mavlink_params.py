"""The vehicle's parameters: the scenario fields a ground station may change live, the
stream rates (SR_*) and the link-fault switches (FLT_*), all sent as REAL32.

The parameter set is fixed for the whole run (ground stations cache it by index).
Every PARAM_SET is answered with the value in force, whether the write was taken or not.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Protocol

from pymavlink.dialects.v20 import common as mav

from telemetry.mavlink_streams import StreamSpec

# The scenario fields a ground station may change live (scenario field -> kind).
SCENARIO_PARAMS: tuple[tuple[str, str], ...] = (
    ("restoring_scale", "float"),
    ("damping_scale", "float"),
    ("roll_rate_scale", "float"),
    ("bent_payload", "bool"),
    ("arbitrary_moment", "bool"),
    ("vibratory_scale", "float"),
)
PARAMS_PER_SERVICE = 8  # PARAM_VALUEs sent per service call while a list is pending
PARAM_VALUE_BYTES = 25 + 12 + 13  # payload, MAVLink 2 header and CRC, signature


@dataclass(frozen=True)
class ParamDef:
    """A parameter: MAVLink name (<= 16 chars), what it controls, limits. Values are REAL32."""

    name: str
    target: str  # "scenario:<field>", "stream:<message name>" or "link:<FLT_* name>"
    kind: str  # "float", "bool" (0/1) or "rate" (Hz, 0 = off)
    minimum: float
    maximum: float


class LinkParams(Protocol):
    """Run-time link parameters (the FLT_* fault parameters): name, limits, get, set."""

    def definitions(self) -> list[tuple[str, float, float]]: ...

    def get(self, name: str) -> float: ...

    def set(self, name: str, value: float) -> bool: ...


def param_name(raw: object) -> str:
    """A PARAM_* message's param_id as text (bytes or str, NUL padding removed)."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).rstrip("\x00")


class ParamTable:
    """The parameter list and the values behind it.

    rates/set_rate are the stream schedule's; on_param(field, value) -> bool applies a
    scenario field live (False = refused); log(text) reports changes.
    """

    def __init__(self, streams: Sequence[StreamSpec], scenario_values: dict[str, float | bool],
                 rates: dict[str, float], set_rate: Callable[[str, float], None], *,
                 on_param: Callable[[str, float | bool], bool] | None = None,
                 link_params: LinkParams | None = None,
                 log: Callable[[str], None] = lambda text: None) -> None:
        self.params: list[ParamDef] = [
            ParamDef(f.upper(), f"scenario:{f}", kind, 0.0, 1e3 if kind == "float" else 1.0)
            for f, kind in SCENARIO_PARAMS
        ]
        self.params += [ParamDef(s.param, f"stream:{s.name}", "rate", 0.0, 1e4) for s in streams]
        self.link_params = link_params
        if link_params is not None:
            self.params += [ParamDef(name, f"link:{name}", "float", lo, hi)
                            for name, lo, hi in link_params.definitions()]
        self.index = {p.name: i for i, p in enumerate(self.params)}
        self.scenario_values = dict(scenario_values)
        self.rates = rates
        self.set_rate = set_rate
        self.on_param = on_param
        self.log = log
        # (index, destinations) still to send of PARAM_REQUEST_LISTs, in order.
        self.pending: deque[tuple[int, tuple[int, ...]]] = deque()

    def __len__(self) -> int:
        return len(self.params)

    def request_list(self, to: tuple[int, ...]) -> None:
        """A PARAM_REQUEST_LIST from destinations `to`: the whole list for them, after what
        is pending for others. A list already pending for them restarts, so a flood of
        requests cannot grow the queue past one list per link."""
        rest = [(i, d) for i, d in self.pending if d != to]
        self.pending = deque(rest + [(i, to) for i in range(len(self.params))])

    def value(self, p: ParamDef) -> float:
        """Current value of a parameter as sent (float)."""
        kind, _, key = p.target.partition(":")
        if kind == "scenario":
            return float(self.scenario_values[key])
        if kind == "link" and self.link_params is not None:
            return float(self.link_params.get(key))
        return float(self.rates[key])

    def maximum_of_stream(self, spec: StreamSpec) -> float:
        return self.params[self.index[spec.param]].maximum

    def encode(self, enc, index: int):
        """PARAM_VALUE of parameter `index`."""
        p = self.params[index]
        return enc.param_value_encode(p.name.encode(), self.value(p), mav.MAV_PARAM_TYPE_REAL32,
                                      len(self.params), index)

    def values(self) -> list[tuple[str, float]]:
        """(name, value as sent) of every parameter, in index order."""
        return [(p.name, self.value(p)) for p in self.params]

    def find(self, m) -> int | None:
        """Index a PARAM_REQUEST_READ / PARAM_SET names (by index or by name), else None."""
        idx = getattr(m, "param_index", -1)
        if idx >= 0:
            return idx if idx < len(self.params) else None
        return self.index.get(param_name(m.param_id))

    def set(self, p: ParamDef, value: float) -> bool:
        """Apply a write; False when refused (out of range, not 0/1, the model said no)."""
        if not (math.isfinite(value) and p.minimum <= value <= p.maximum):
            return False
        kind, _, key = p.target.partition(":")
        if kind == "stream":
            self.set_rate(key, value)
            return True
        if kind == "link":
            if self.link_params is None or not self.link_params.set(key, value):
                return False
            self.log(f"parameter {p.name} = {value:g}")
            return True
        if p.kind == "bool" and value not in (0.0, 1.0):
            return False
        new: float | bool = bool(round(value)) if p.kind == "bool" else float(value)
        if self.on_param is not None and not self.on_param(key, new):
            return False
        self.scenario_values[key] = new
        self.log(f"parameter {p.name} = {new}")
        return True

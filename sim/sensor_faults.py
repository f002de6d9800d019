"""Sensor faults on the vehicle side: a channel stuck, dropped out, biased, saturated or NaN.

A fault acts on what the instruments report, after the sensor models of `sim.sensors`
(or the ideal sensors), in a time window [start_s, end_s) of the run's clock. It is
deterministic: nothing here draws a random number. `sim.instruments` applies them (every
path that produces readings goes through it); this module holds the spec and the
injector only, and imports nothing heavier than numpy, so that a scenario can check its
``sensor_faults`` field without loading the sensor models (scipy).

Spec text (the scenario field ``sensor_faults``, ``--set sensor_faults=...``; see
docs/faults-sensors.md), items separated by ``;``, whitespace anywhere ignored, empty
items skipped::

    item     := CHANNEL ":" KIND ["=" VALUE [UNIT]] "@" START "-" [END]
    CHANNEL  := gyro | gyro.x | gyro.y | gyro.z | accel | accel.x | accel.y | accel.z
              | yaw_gyro
    KIND     := stuck | dropout | bias | saturate | nan

    gyro.z:stuck=0.1@2-4; accel:saturate=5g@0-; gyro:nan@5-5.1; gyro.x:bias=2deg/s@3-;
    yaw_gyro:dropout@6-7

START and END are seconds of the run (no unit); END omitted is open-ended (to the end of
the run). VALUE is SI when it has no unit (rad/s for gyro channels, m/s^2 for accel,
rad for yaw_gyro) or carries one of `UNITS`, converted here once.

Kinds, and what each does to the channel's samples in its window:

- ``bias=V``: V added (a bias step at START, removed at END).
- ``saturate=V``: clipped to [-V, +V] (V > 0).
- ``stuck=V``: held at V; ``stuck`` with no value holds the channel's last reading before
  the window (or its first reading in the window when the run starts inside it).
- ``nan``: the sensor reports NaN (the sample is there, its value is not a number).
- ``dropout``: there is no reading: the value is NaN *and* the channel is marked invalid
  in the validity mask (`sim.instruments.Readings.valid`), so an emitter can leave the sample out
  or clear its "updated" bits (see docs/faults-sensors.md).

Overlapping faults are applied in this fixed order, whatever the order of the spec:
bias, saturate, stuck, nan, dropout (the order of a sensor's signal chain: the bias is in
the sensing element, the range limit after it, a frozen output register after that, and
a corrupted or missing sample last). So a saturation clips a bias step, a stuck output
ignores both while it lasts, NaN replaces a stuck value, and a dropout wins over
everything. Within one kind the spec's order holds: biases add, the tightest saturation
wins, and of two overlapping ``stuck`` faults the one listed last sets the value. The
value ``stuck`` holds without a value is the channel's reading after bias and saturate
at the sample before the window.

Edges: a sample at time t is in the window when start_s - EDGE_S <= t < end_s - EDGE_S,
EDGE_S = 1 ns, so that sample times computed as k * dt (5100 * 0.001 =
5.1000000000000005) fall on the side of the edge they are meant to.
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, cast, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.errors import InputError
from sim.units import G0_M_S2, RAD_PER_DEG

Array = NDArray[np.float64]
FaultKind = Literal["stuck", "dropout", "bias", "saturate", "nan"]
KINDS: tuple[str, ...] = get_args(FaultKind)

# The columns of the (n, 7) layout every batch is handled in, and of the validity mask.
COLUMNS: tuple[str, ...] = ("gyro.x", "gyro.y", "gyro.z", "accel.x", "accel.y", "accel.z",
                            "yaw_gyro")
CHANNELS: dict[str, tuple[int, ...]] = {
    "gyro": (0, 1, 2), "gyro.x": (0,), "gyro.y": (1,), "gyro.z": (2,),
    "accel": (3, 4, 5), "accel.x": (3,), "accel.y": (4,), "accel.z": (5,),
    "yaw_gyro": (6,),
}
# Unit suffixes a VALUE may carry, per quantity, with their factor to SI. No suffix is SI.
UNITS: dict[str, dict[str, float]] = {
    "gyro": {"rad/s": 1.0, "deg/s": RAD_PER_DEG, "dps": RAD_PER_DEG},
    "accel": {"m/s^2": 1.0, "m/s2": 1.0, "g": G0_M_S2},
    "yaw_gyro": {"rad": 1.0, "deg": RAD_PER_DEG},
}
SI_UNIT = {"gyro": "rad/s", "accel": "m/s^2", "yaw_gyro": "rad"}
EDGE_S = 1e-9
# Order of the stages when faults overlap (see the module docstring).
STAGES: tuple[str, ...] = ("bias", "saturate", "stuck", "nan", "dropout")
_NEEDS_VALUE = {"bias", "saturate"}
_NO_VALUE = {"nan", "dropout"}


@dataclass(frozen=True)
class SensorFault:
    """One fault: `kind` on `channel` from `start_s` to `end_s` (None: open-ended), s.

    `value` is SI: rad/s on gyro channels, m/s^2 on accel channels, rad on yaw_gyro; the
    bias step, the saturation limit (> 0), the stuck value (None: hold the last reading),
    and None for nan and dropout.
    """

    kind: FaultKind
    channel: str
    start_s: float
    end_s: float | None = None
    value: float | None = None

    def __post_init__(self) -> None:
        # Programming errors (the parser checks user input with its own messages).
        if self.kind not in KINDS:
            raise ValueError(f"unknown fault kind {self.kind!r}")
        if self.channel not in CHANNELS:
            raise ValueError(f"unknown channel {self.channel!r}")
        if not (math.isfinite(self.start_s) and self.start_s >= 0):
            raise ValueError(f"start_s must be finite and >= 0, got {self.start_s}")
        if self.end_s is not None and not self.end_s > self.start_s:
            raise ValueError(f"end_s must be after start_s, got {self.start_s}-{self.end_s}")
        if (self.kind in _NEEDS_VALUE) and self.value is None:
            raise ValueError(f"{self.kind} needs a value")
        if self.kind in _NO_VALUE and self.value is not None:
            raise ValueError(f"{self.kind} takes no value")
        if self.value is not None and not math.isfinite(self.value):
            raise ValueError(f"value must be finite, got {self.value}")
        if self.kind == "saturate" and not self.value > 0:  # type: ignore[operator]
            raise ValueError(f"saturate needs a limit > 0, got {self.value}")

    @property
    def columns(self) -> tuple[int, ...]:
        """Indices of the channel's columns in `COLUMNS`."""
        return CHANNELS[self.channel]

    def active(self, t_s: ArrayLike) -> NDArray[np.bool_]:
        """Which of the times `t_s` (s) are in the window (EDGE_S tolerance, see module)."""
        t = np.asarray(t_s, dtype=float)
        inside = t >= self.start_s - EDGE_S
        if self.end_s is not None:
            inside &= t < self.end_s - EDGE_S
        return inside

    def touches(self, t_s: float) -> bool:
        """Scalar `active`: whether the time t_s (s) is in the window."""
        return t_s >= self.start_s - EDGE_S and (self.end_s is None or t_s < self.end_s - EDGE_S)

    def describe(self) -> str:
        """The fault as spec text, SI values (parses back to an equal fault)."""
        value = "" if self.value is None else f"={self.value!r}"
        end = "" if self.end_s is None else f"{self.end_s!r}"
        return f"{self.channel}:{self.kind}{value}@{self.start_s!r}-{end}"


def _quantity(channel: str) -> str:
    return channel.split(".")[0]


_NUMBER = r"(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?"
_ITEM = re.compile(
    r"^(?P<channel>[^:]*):(?P<kind>[^=@]*)(?:=(?P<value>[^@]*))?@(?P<window>.*)$")
_VALUE = re.compile(rf"^(?P<number>[+-]?{_NUMBER})(?P<unit>.*)$")
_WINDOW = re.compile(rf"^(?P<start>{_NUMBER})-(?P<end>{_NUMBER})?$")


def parse_sensor_faults(text: str, origin: str,
                        field: str | None = None) -> tuple[SensorFault, ...]:
    """Parse spec text (grammar in the module docstring) into faults, in spec order.

    Raises InputError (one line) with `origin` (a file, or the library argument that
    carried the text) and `field` (e.g. ``"sensor_faults"`` in a scenario file) as its
    structured parts, naming the item and what was expected. An empty spec gives ().
    """
    faults: list[SensorFault] = []
    for raw_item in text.split(";"):
        item = "".join(raw_item.split())  # whitespace anywhere is ignored
        if item:
            faults.append(_parse_item(item, origin, field))
    return tuple(faults)


def _parse_item(item: str, origin: str, field: str | None) -> SensorFault:
    def bad(expected: str) -> InputError:
        return InputError(f"item {item!r}: expected {expected}", origin=origin, field=field)

    m = _ITEM.match(item)
    if m is None:
        raise bad("CHANNEL:KIND[=VALUE]@START-[END], e.g. 'gyro.z:stuck=0.1@2-4'")
    channel, kind, value_text, window = m["channel"], m["kind"], m["value"], m["window"]
    if channel not in CHANNELS:
        raise bad(f"a channel ({', '.join(CHANNELS)}), got {channel!r}")
    if kind not in KINDS:
        raise bad(f"a fault kind ({', '.join(KINDS)}), got {kind!r}")
    value: float | None = None
    if value_text is not None:
        if kind in _NO_VALUE:
            raise bad(f"no value for {kind} ('{channel}:{kind}@START-END')")
        value = _parse_value(value_text, _quantity(channel), bad)
    elif kind in _NEEDS_VALUE:
        raise bad(f"a value for {kind} ('{channel}:{kind}=VALUE@START-END')")
    if kind == "saturate" and not value > 0:  # type: ignore[operator]
        raise bad(f"a saturation limit > 0, got {value_text}")
    w = _WINDOW.match(window)
    if w is None:
        raise bad(f"a time window START-END or START- in seconds (e.g. 2-4, 3-), got {window!r}")
    start_s = float(w["start"])
    end_s = float(w["end"]) if w["end"] is not None else None
    if not math.isfinite(start_s) or (end_s is not None and not math.isfinite(end_s)):
        raise bad(f"finite times, got {window!r}")
    if end_s is not None and not end_s > start_s:
        raise bad(f"an end time after the start time, got {window!r}")
    return SensorFault(kind, channel, start_s, end_s, value)  # type: ignore[arg-type]


def _parse_value(text: str, quantity: str, bad: Callable[[str], InputError]) -> float:
    units = UNITS[quantity]
    m = _VALUE.match(text)
    expected = f"a number with no unit ({SI_UNIT[quantity]}) or one of {', '.join(units)}"
    if m is None:
        raise bad(f"{expected}, got {text!r}")
    unit = m["unit"]
    if unit and unit not in units:
        raise bad(f"{expected} for {quantity}, got unit {unit!r}")
    v = float(m["number"]) * (units[unit] if unit else 1.0)
    if not math.isfinite(v):
        raise bad(f"a finite number, got {text!r}")
    return v


class SensorFaultInjector:
    """Applies faults to consecutive batches of readings, as a stream.

    Successive `apply_columns` calls continue where the last one stopped: the only state is what
    ``stuck`` without a value needs (the reading before its window, the value held), so
    applying a run whole, in batches of 32 or one sample at a time gives the same
    numbers. Batches must follow each other in time. `copy()` snapshots the state.
    """

    def __init__(self, faults: tuple[SensorFault, ...]) -> None:
        self.faults = tuple(faults)
        # Stage order, spec order within a stage (see the module docstring).
        self._staged = [(i, f) for stage in STAGES for i, f in enumerate(self.faults)
                        if f.kind == stage]
        self._starts = np.array([f.start_s - EDGE_S for f in self.faults])
        self._ends = np.array([math.inf if f.end_s is None else f.end_s - EDGE_S
                               for f in self.faults])
        self._colmask = [np.isin(np.arange(len(COLUMNS)), f.columns) for f in self.faults]
        self._held: dict[int, Array] = {}  # fault index -> held (7,) row (stuck, no value)
        self._previous: Array | None = None  # pre-stuck row of the last sample seen

    def copy(self) -> SensorFaultInjector:
        """An independent copy with the same state."""
        return copy.deepcopy(self)

    def state(self) -> tuple[dict[int, Array], Array | None]:
        """The stream's state now (the values ``stuck`` holds, the last pre-stuck row),
        for `restore`: copies, so later batches leave it alone."""
        previous = None if self._previous is None else self._previous.copy()
        return {i: v.copy() for i, v in self._held.items()}, previous

    def restore(self, state: tuple[dict[int, Array], Array | None]) -> None:
        """Continue from `state` (from `state()`), as a copy taken then would."""
        held, previous = state
        self._held = {i: v.copy() for i, v in held.items()}
        self._previous = None if previous is None else previous.copy()

    def touches(self, t_s: float) -> bool:
        """Whether any fault's window holds the time t_s (s): if not, `apply_columns` on that
        sample would give the readings back unchanged."""
        return any(f.touches(t_s) for f in self.faults)

    def remember_previous(self, gyro_rad_s: ArrayLike, accel_m_s2: ArrayLike,
                          yaw_gyro_rad: float) -> None:
        """Record a sample that went by outside every window without `apply_columns` (a caller's
        fast path): its readings are what ``stuck`` holds if a window starts next."""
        self._previous = np.concatenate(
            [np.asarray(gyro_rad_s, dtype=float), np.asarray(accel_m_s2, dtype=float),
             [float(yaw_gyro_rad)]])

    def apply_columns(self, t_s: ArrayLike, x: ArrayLike) -> tuple[Array, NDArray[np.bool_]]:
        """The faulted readings of n samples at times t_s (n,) s, given as the (n, 7)
        matrix `x` in `COLUMNS` order (SI): the faulted matrix (a new array; `x` is left
        alone) and its validity mask (n, 7), False where a dropout removed the reading."""
        t = np.atleast_1d(np.asarray(t_s, dtype=float))
        x = np.array(x, dtype=float, ndmin=2)  # a copy: the caller's array is left alone
        if x.shape != (t.shape[0], len(COLUMNS)):
            raise ValueError(f"expected ({t.shape[0]}, {len(COLUMNS)}) readings, got {x.shape}")
        valid = np.ones(x.shape, dtype=bool)
        if t.shape[0] == 0 or not self.faults:
            return x, valid
        # Which samples each fault covers, all faults at once: (n, F).
        act: NDArray[np.bool_] = (t[:, None] >= self._starts) & (t[:, None] < self._ends)
        any_act: list[bool] = np.asarray(act.any(axis=0)).tolist()
        pre_stuck: Array | None = None
        for i, f in self._staged:
            if f.kind == "stuck" and pre_stuck is None:
                pre_stuck = x.copy()  # what `stuck` without a value holds, see _hold_value
            if not any_act[i]:
                continue
            where = act[:, i, None] & self._colmask[i]
            if f.kind == "bias":
                np.add(x, cast(float, f.value), out=x, where=where)  # bias: always a value
            elif f.kind == "saturate":
                limit = cast(float, f.value)  # saturate: always a value
                np.copyto(x, np.clip(x, -limit, limit), where=where)
            elif f.kind == "stuck":
                if f.value is not None:
                    np.copyto(x, f.value, where=where)
                else:
                    held = self._held.get(i)
                    if held is None:
                        first = int(np.argmax(act[:, i]))
                        held = self._hold_value(pre_stuck, first)  # type: ignore[arg-type]
                        self._held[i] = held
                    np.copyto(x, held, where=where)
            elif f.kind == "nan":
                np.copyto(x, np.nan, where=where)
            else:  # dropout
                np.copyto(x, np.nan, where=where)
                valid &= ~where
        if pre_stuck is not None:
            self._previous = pre_stuck[-1].copy()
        return x, valid

    def _hold_value(self, pre_stuck: Array, first: int) -> Array:
        # The reading before the window: in this batch, from the batch before, or (the
        # run starts inside the window) the first reading in it.
        if first > 0:
            return pre_stuck[first - 1].copy()
        if self._previous is not None:
            return self._previous.copy()
        return pre_stuck[first].copy()

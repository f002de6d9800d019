"""The one trace type every log reader and writer shares.

A trace is a time base in seconds, named channels (1-D arrays on that time base)
with their units, and free-form source metadata (strings). Channel names carry their
unit as a suffix (``yaw_rate_rad_s``); `unit_of` reads it back.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

# Longest suffix first, so that "_rad_s2" is not read as "_rad_s".
_SUFFIX_UNITS = (
    ("_n_m_s_rad", "N m s/rad"),
    ("_n_m_rad", "N m/rad"),
    ("_rad_s2", "rad/s^2"),
    ("_rad_s", "rad/s"),
    ("_deg_s", "deg/s"),
    ("_m_s2", "m/s^2"),
    ("_rad", "rad"),
    ("_deg", "deg"),
    ("_s", "s"),
)


def unit_of(name: str) -> str:
    """The unit a channel name's suffix gives ('' when it has none)."""
    for suffix, unit in _SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    return ""


@dataclass(frozen=True)
class Trace:
    """Time series on one time base. `t_s` ascending (s); channels equal in length to it."""

    t_s: Array
    channels: dict[str, Array]
    units: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.t_s)
        for name, values in self.channels.items():
            if len(values) != n:
                raise ValueError(f"channel '{name}' has {len(values)} samples, time base {n}")
        for name in self.channels:
            self.units.setdefault(name, unit_of(name))

    @classmethod
    def from_columns(
        cls,
        columns: dict[str, Array],
        metadata: dict[str, str] | None = None,
        time_key: str = "t_s",
    ) -> Trace:
        """A trace from named columns, one of which (`time_key`) is the time base."""
        cols = {k: np.asarray(v, dtype=float) for k, v in columns.items()}
        t = cols.pop(time_key)
        return cls(t, cols, {}, dict(metadata or {}))

    def __len__(self) -> int:
        return len(self.t_s)

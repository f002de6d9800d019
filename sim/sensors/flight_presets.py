"""Presets of the flight instruments (barometer, GPS, magnetometer): datasheet-style TOML
files under ``sim/data/flight-sensors/``, in the style of `sim.sensors.presets`.

A file names its ``kind`` and gives every parameter of that kind as a table with the
value as written, its unit and its source; values are converted to SI here. A missing
or unknown parameter, a unit not in the table for its quantity, or a value of the wrong
type or sign is a one-line `PresetError` naming the file and the field.
"""

from __future__ import annotations

import os
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from sim.sensors.presets import PresetError

FOLDER = "data/flight-sensors"

_TEMPERATURE_OFFSETS = {"degC": 273.15, "K": 0.0}
_UNITS: dict[str, dict[str, float]] = {
    "frequency": {"Hz": 1.0},
    "pressure": {"Pa": 1.0, "hPa": 100.0, "mbar": 100.0, "kPa": 1000.0},
    "length": {"m": 1.0, "km": 1000.0, "ft": 0.3048},
    "speed": {"m/s": 1.0, "km/h": 1.0 / 3.6, "kn": 1852.0 / 3600.0},
    "time": {"s": 1.0, "ms": 1e-3},
    "temperature": {"degC": 1.0, "K": 1.0},  # offsets applied separately (absolute)
    "temperature_difference": {"degC": 1.0, "K": 1.0},
    "magnetic": {"T": 1.0, "uT": 1e-6, "nT": 1e-9, "G": 1e-4, "mG": 1e-7},
    "count": {"1": 1.0},
}
# kind -> parameter -> (quantity, rule); rules: "positive", "nonnegative", "any",
# "vector" (3 numbers, any sign), "choice:a|b", "integer".
_KINDS: dict[str, dict[str, tuple[str, str]]] = {
    "barometer": {
        "rate_hz": ("frequency", "positive"), "noise": ("pressure", "nonnegative"),
        "resolution": ("pressure", "nonnegative"), "range_min": ("pressure", "nonnegative"),
        "range_max": ("pressure", "positive"), "lag_time_constant": ("time", "nonnegative"),
        "bay_temperature": ("temperature", "any"),
        "temperature_noise": ("temperature_difference", "nonnegative"),
    },
    "gps": {
        "rate_hz": ("frequency", "positive"), "horizontal_noise": ("length", "nonnegative"),
        "vertical_noise": ("length", "nonnegative"),
        "velocity_noise": ("speed", "nonnegative"), "latency": ("time", "nonnegative"),
        "reacquisition": ("time", "nonnegative"), "altitude_limit": ("length", "positive"),
        "speed_limit": ("speed", "positive"), "limit_logic": ("count", "choice:or|and"),
        "satellites": ("count", "integer"),
    },
    "magnetometer": {
        "rate_hz": ("frequency", "positive"), "noise": ("magnetic", "nonnegative"),
        "resolution": ("magnetic", "nonnegative"), "range": ("magnetic", "positive"),
        "hard_iron_bias": ("magnetic", "vector"),
    },
}


@dataclass(frozen=True)
class FlightSensorPreset:
    """A preset: `kind`, and `values` parameter -> SI value (str for choices), with the
    `sources` as written."""

    name: str
    kind: str
    description: str
    values: dict[str, Any]
    sources: dict[str, str]
    path: str


def available_flight_presets(kind: str | None = None) -> tuple[str, ...]:
    """Names of the shipped presets (of one kind if given), sorted."""
    folder = resources.files("sim").joinpath(FOLDER)
    names = []
    for p in folder.iterdir():
        if p.name.endswith(".toml") and (
                kind is None or tomllib.loads(p.read_text(encoding="utf-8")).get("kind") == kind):
            names.append(p.name[:-5])
    return tuple(sorted(names))


def load_flight_preset(name: str | os.PathLike[str], kind: str) -> FlightSensorPreset:
    """Read a preset of `kind` by name (``"ms5611"``) or from a ``.toml`` path."""
    if isinstance(name, os.PathLike) or str(name).endswith(".toml"):
        label = str(name)
        try:
            text = Path(name).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise PresetError(f"{label}: cannot read preset file ({exc})") from None
    else:
        label = f"sim/{FOLDER}/{name}.toml"
        res = resources.files("sim").joinpath(f"{FOLDER}/{name}.toml")
        if not res.is_file():
            known = ", ".join(available_flight_presets(kind)) or "none"
            raise PresetError(f"{label}: unknown {kind} preset {str(name)!r} (available: {known})")
        text = res.read_text(encoding="utf-8")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PresetError(f"{label}: not valid TOML: {exc}") from None
    if doc.get("kind") != kind:
        raise PresetError(f"{label}: field 'kind': expected '{kind}', got {doc.get('kind')!r}")
    rules = _KINDS[kind]
    extra = set(doc) - set(rules) - {"name", "description", "kind"}
    if extra:
        raise PresetError(f"{label}: unknown field '{sorted(extra)[0]}' (known: "
                          f"{', '.join(sorted(rules))})")
    values: dict[str, Any] = {}
    sources: dict[str, str] = {}
    for key, (quantity, rule) in rules.items():
        values[key], sources[key] = _parameter(doc.get(key), f"{label}: field '{key}'",
                                               quantity, rule)
    return FlightSensorPreset(str(doc.get("name", Path(label).stem)), kind,
                              str(doc.get("description", "")), values, sources, label)


def _parameter(entry: Any, where: str, quantity: str, rule: str) -> tuple[Any, str]:
    if not isinstance(entry, dict) or set(entry) != {"value", "unit", "source"}:
        raise PresetError(f"{where}: expected a table with value, unit and source")
    value, unit, source = entry["value"], entry["unit"], entry["source"]
    if not isinstance(source, str) or not source.strip():
        raise PresetError(f"{where}.source: expected a non-empty string")
    table = _UNITS[quantity]
    if unit not in table:
        raise PresetError(f"{where}.unit: expected one of {', '.join(table)}, got {unit!r}")
    if rule.startswith("choice:"):
        choices = rule[7:].split("|")
        if value not in choices:
            raise PresetError(f"{where}.value: expected one of {', '.join(choices)}")
        return value, source

    def number(v: Any) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise PresetError(f"{where}.value: expected a number, got {v!r}")
        return float(v)

    if rule == "vector":
        if not isinstance(value, list) or len(value) != 3:
            raise PresetError(f"{where}.value: expected a list of 3 numbers")
        return tuple(number(v) * table[unit] for v in value), source
    v = number(value)
    if rule == "integer" and (v != int(v) or v < 0):
        raise PresetError(f"{where}.value: expected a whole number >= 0")
    if (rule == "positive" and not v > 0) or (rule == "nonnegative" and v < 0):
        raise PresetError(f"{where}.value: expected a {rule} number, got {v}")
    si = v * table[unit] + (_TEMPERATURE_OFFSETS[unit] if quantity == "temperature" else 0.0)
    return (int(v) if rule == "integer" else si), source

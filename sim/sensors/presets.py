"""Sensor presets: datasheet-style TOML files under ``sim/data/sensors/``.

A preset file describes one IMU (a gyroscope and an accelerometer) at a nominal output
rate. Every parameter is a table with its value as written on the datasheet, the unit
it is written in, and where it came from::

    name = "mems-typical"
    description = "..."

    [rate_hz]
    value = 1000.0
    unit = "Hz"
    source = "assumed: ..."

    [gyroscope.noise_density]
    value = 0.014
    unit = "deg/s/rtHz"
    source = "BMI088 datasheet, typical"

All parameters of both sensors must be present (an explicit 0 with its reason is part
of the record). Values are converted to SI on reading; a unit not in the table for that
quantity, a missing or unknown key, or a value of the wrong shape or sign is reported
as a one-line `PresetError` (a ValueError) naming the file and the field.

This module reads files into specs and knows nothing of the sensor classes; the
sensors are built from a preset by `sim.sensors.imu.from_preset`.
"""

from __future__ import annotations

import os
import re
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from sim.sensors.spec import AccelSpec, GyroSpec
from sim.units import G0_M_S2, RAD_PER_DEG

PRESET_PACKAGE = "sim"
PRESET_DIR = ("data", "sensors")


class PresetError(ValueError):
    """A preset that cannot be found or read; the message is one line, file first."""


# Unit tables: accepted spelling -> factor to SI. "rt" reads "square root of".
_DEG_H = RAD_PER_DEG / 3600.0  # deg/h in rad/s
_UNITS: dict[str, dict[str, float]] = {
    "frequency": {"Hz": 1.0},
    "count": {"1": 1.0},
    "fraction": {"1": 1.0, "%": 1e-2, "ppm": 1e-6},
    "angle": {"rad": 1.0, "mrad": 1e-3, "deg": RAD_PER_DEG},
    "rate": {"rad/s": 1.0, "deg/s": RAD_PER_DEG},
    "rate_density": {  # rad/s/sqrt(Hz); ARW in deg/sqrt(h) is deg/s/sqrt(Hz) * 60
        "rad/s/rtHz": 1.0, "deg/s/rtHz": RAD_PER_DEG, "deg/h/rtHz": _DEG_H,
        "deg/rth": RAD_PER_DEG / 60.0,
    },
    "rate_walk": {  # rad/s/sqrt(s); RRW in deg/h/sqrt(h)
        "rad/s/rts": 1.0, "deg/s/rts": RAD_PER_DEG, "deg/h/rth": _DEG_H / 60.0,
    },
    "accel": {"m/s^2": 1.0, "g": G0_M_S2, "mg": 1e-3 * G0_M_S2, "ug": 1e-6 * G0_M_S2},
    "accel_density": {
        "m/s^2/rtHz": 1.0, "g/rtHz": G0_M_S2, "mg/rtHz": 1e-3 * G0_M_S2,
        "ug/rtHz": 1e-6 * G0_M_S2,
    },
    "accel_walk": {"m/s^2/rts": 1.0, "mg/rts": 1e-3 * G0_M_S2, "ug/rts": 1e-6 * G0_M_S2},
    "g_sensitivity": {"rad/s/(m/s^2)": 1.0, "deg/s/g": RAD_PER_DEG / G0_M_S2},
}

# Parameter -> (value shape, quantity, sign rule). Shapes: "axes" = number or 3 numbers;
# "axes_or_matrix" = number, 3 numbers or 3x3; "angles" = 3 numbers or a 3x3 matrix;
# "edge" = positive number or "none"; "order" = integer >= 1; "number" = one number.
_Rule = tuple[str, str, str]
_COMMON = {
    "resolution": ("axes", "", "nonnegative"),
    "measurement_range": ("axes", "", "positive"),
    "noise_density": ("axes", "_density", "nonnegative"),
    "random_walk": ("axes", "_walk", "nonnegative"),
    "constant_bias": ("axes", "", "any"),
    "scale_factor_error": ("axes", "fraction", "any"),
    "misalignment": ("angles", "angle", "any"),
    "band_low": ("edge", "frequency", "positive"),
    "band_high": ("edge", "frequency", "positive"),
    "filter_order": ("order", "count", "positive"),
}


def _rules(base_quantity: str, extra: Mapping[str, _Rule]) -> dict[str, _Rule]:
    out: dict[str, _Rule] = {}
    for name, (shape, quantity, sign) in _COMMON.items():
        if quantity in ("", "_density", "_walk"):
            quantity = base_quantity + quantity
        out[name] = (shape, quantity, sign)
    out.update(extra)
    return out


_SECTIONS: dict[str, dict[str, _Rule]] = {
    "gyroscope": _rules("rate", {"g_sensitivity": ("axes_or_matrix", "g_sensitivity", "any")}),
    "accelerometer": _rules("accel", {}),
}
_TOP_KEYS = {"name", "description", "rate_hz", *_SECTIONS}
_PARAM_KEYS = {"value", "unit", "source"}
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


@dataclass(frozen=True)
class PresetParameter:
    """One parameter as the file gives it, and its SI value."""

    section: str
    name: str
    value: Any
    unit: str
    si_value: Any
    source: str


@dataclass(frozen=True)
class SensorPreset:
    """A preset IMU: specs of both sensors (SI), the nominal rate, and the record.

    Attributes:
        name: preset name (file stem).
        description: what instrument the preset stands for.
        rate_hz: nominal output data rate, Hz (used when a caller gives none).
        gyroscope: the gyroscope's spec.
        accelerometer: the accelerometer's spec.
        parameters: every parameter as written, with unit, SI value and source.
        path: the file it was read from.
    """

    name: str
    description: str
    rate_hz: float
    gyroscope: GyroSpec
    accelerometer: AccelSpec
    parameters: tuple[PresetParameter, ...] = field(repr=False)
    path: str = ""

    def source(self, section: str, name: str) -> str:
        """The source string of one parameter, e.g. ``source("gyroscope", "noise_density")``."""
        for p in self.parameters:
            if p.section == section and p.name == name:
                return p.source
        raise KeyError(f"{section}.{name}")


def available_presets() -> tuple[str, ...]:
    """Names of the presets shipped in ``sim/data/sensors/``, sorted."""
    folder = _preset_folder()
    if not folder.is_dir():
        return ()
    return tuple(sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml")))


def load_preset(name: str | os.PathLike[str]) -> SensorPreset:
    """Read a preset by name (``"paper-1970s"``) or from a path to a ``.toml`` file.

    Raises:
        PresetError (a ValueError): unknown name, unreadable file, invalid TOML, or a
            field missing, unknown, of the wrong type, unit, shape or sign. The message
            is one line and starts with the file.
    """
    if isinstance(name, os.PathLike) or str(name).endswith(".toml") or os.sep in str(name):
        path = Path(name)
        label = str(path)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise PresetError(f"{label}: cannot read preset file ({exc.strerror})") from None
        stem = path.stem
    else:
        stem = str(name)
        label = "/".join((PRESET_PACKAGE, *PRESET_DIR, f"{stem}.toml"))
        resource = _preset_folder().joinpath(f"{stem}.toml")
        if not _NAME_RE.match(stem) or not resource.is_file():
            known = ", ".join(available_presets()) or "none"
            raise PresetError(
                f"{label}: unknown sensor preset {stem!r} (available: {known})"
            )
        data = resource.read_bytes()
    return _parse(data, label, stem)


# Reading ------------------------------------------------------------------------------


def _preset_folder() -> Any:
    folder = resources.files(PRESET_PACKAGE)
    for part in PRESET_DIR:
        folder = folder.joinpath(part)
    return folder


def _parse(data: bytes, label: str, stem: str) -> SensorPreset:
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise PresetError(f"{label}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise PresetError(f"{label}: invalid TOML: {exc}") from None

    def fail(where: str, message: str) -> PresetError:
        return PresetError(f"{label}: field '{where}': {message}")

    for key in doc:
        if key not in _TOP_KEYS:
            raise fail(key, f"unknown key; expected one of {_listing(_TOP_KEYS)}")
    for key in ("name", "description"):
        if not isinstance(doc.get(key), str):
            raise fail(key, "expected a string")
    records: list[PresetParameter] = []
    rate = _parameter(doc.get("rate_hz"), "rate_hz", ("number", "frequency", "positive"), fail)
    records.append(PresetParameter("", "rate_hz", *rate))
    specs: dict[str, dict[str, Any]] = {}
    for section, rules in _SECTIONS.items():
        table = doc.get(section)
        if not isinstance(table, dict):
            raise fail(section, "expected a table of parameters")
        for key in table:
            if key not in rules and key != "description":
                raise fail(f"{section}.{key}", f"unknown parameter; expected {_listing(rules)}")
        values: dict[str, Any] = {}
        for pname, rule in rules.items():
            raw, unit, si, source = _parameter(table.get(pname), f"{section}.{pname}", rule, fail)
            records.append(PresetParameter(section, pname, raw, unit, si, source))
            values[pname] = si
        values["band_hz"] = (values.pop("band_low"), values.pop("band_high"))
        specs[section] = values
    try:
        gyro = GyroSpec(**specs["gyroscope"])
    except ValueError as exc:
        raise fail("gyroscope", str(exc)) from None
    try:
        accel = AccelSpec(**specs["accelerometer"])
    except ValueError as exc:
        raise fail("accelerometer", str(exc)) from None
    for section, spec in (("gyroscope", gyro), ("accelerometer", accel)):
        high = spec.band_hz[1]
        if high is not None and not high < 0.5 * rate[2]:
            raise fail(f"{section}.band_high",
                       f"expected below the Nyquist frequency {0.5 * rate[2]} Hz of rate_hz")
    return SensorPreset(
        name=doc["name"] if doc["name"] else stem,
        description=doc["description"],
        rate_hz=float(rate[2]),
        gyroscope=gyro,
        accelerometer=accel,
        parameters=tuple(records),
        path=label,
    )


def _listing(keys: Any) -> str:
    return ", ".join(sorted(keys))


def _parameter(entry: Any, where: str, rule: _Rule, fail: Any) -> tuple[Any, str, Any, str]:
    """Check one {value, unit, source} table; return (value, unit, SI value, source)."""
    shape, quantity, sign = rule
    if entry is None:
        raise fail(where, "missing; expected a table with value, unit and source")
    if not isinstance(entry, dict):
        raise fail(where, "expected a table with value, unit and source")
    for key in entry:
        if key not in _PARAM_KEYS:
            raise fail(f"{where}.{key}", "unknown key; expected value, unit, source")
    for key in ("unit", "source"):
        if not isinstance(entry.get(key), str) or not entry[key].strip():
            raise fail(f"{where}.{key}", "expected a non-empty string")
    if "value" not in entry:
        raise fail(f"{where}.value", "missing")
    units = _UNITS[quantity]
    unit = entry["unit"]
    if unit not in units:
        raise fail(f"{where}.unit", f"expected one of {', '.join(units)}; got {unit!r}")
    raw = entry["value"]
    si = _convert(raw, shape, units[unit], sign, f"{where}.value", fail)
    return raw, unit, si, entry["source"]


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _convert(raw: Any, shape: str, factor: float, sign: str, where: str, fail: Any) -> Any:
    if shape == "edge" and raw == "none":
        return None
    if shape == "order":
        if not (isinstance(raw, int) and not isinstance(raw, bool) and raw >= 1):
            raise fail(where, f"expected an integer >= 1, got {raw!r}")
        return raw
    expected = {
        "number": "a number",
        "edge": 'a positive number or "none"',
        "axes": "a number or a list of 3 numbers (x, y, z)",
        "axes_or_matrix": "a number, a list of 3 numbers or a 3x3 list of lists",
        "angles": "a list of 3 angles or a 3x3 list of lists",
    }[shape]
    shapes: dict[str, set[tuple[int, ...]]] = {
        "number": {()}, "edge": {()}, "axes": {(), (3,)},
        "axes_or_matrix": {(), (3,), (3, 3)}, "angles": {(3,), (3, 3)},
    }
    allowed = shapes[shape]
    arr = _numeric_array(raw)
    if arr is None or arr.shape not in allowed:
        raise fail(where, f"expected {expected}, got {raw!r}")
    if not np.all(np.isfinite(arr)):
        raise fail(where, f"expected finite numbers, got {raw!r}")
    if sign == "positive" and np.any(arr <= 0):
        raise fail(where, f"expected > 0, got {raw!r}")
    if sign == "nonnegative" and np.any(arr < 0):
        raise fail(where, f"expected >= 0, got {raw!r}")
    si = arr * factor
    if si.shape == ():
        return float(si)
    return tuple(si.tolist()) if si.ndim == 1 else tuple(tuple(r) for r in si.tolist())


def _numeric_array(raw: Any) -> np.ndarray | None:
    """raw as a float array if it is a number or a (nested, rectangular) list of numbers."""
    if _is_number(raw):
        return np.asarray(float(raw))
    if isinstance(raw, list) and raw:
        if all(_is_number(v) for v in raw):
            return np.asarray([float(v) for v in raw])
        if all(isinstance(r, list) and len(r) == len(raw[0]) and all(_is_number(v) for v in r)
               for r in raw):
            return np.asarray([[float(v) for v in r] for r in raw])
    return None


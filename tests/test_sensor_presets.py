"""Tests of the sensor preset files (`sim/data/sensors/*.toml`) and their loader.

References: the paper (Nitehawk 9, "Dynamics of Sounding Rockets at Burnout") for the
50 Hz accelerometer limit of the paper-1970s preset; the BMI088 datasheet figures the
mems-typical preset cites (2000 deg/s range, 0.014 deg/s/rtHz rate noise, 116 Hz gyro
bandwidth at 1 kHz ODR). Unit factors are exact by definition (tolerance 1e-12).
"""

from __future__ import annotations

import math
import re
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from sim.sensors import (
    IMU,
    Accelerometer,
    Gyroscope,
    PresetError,
    available_presets,
    from_preset,
    load_preset,
)
from sim.units import G0_M_S2, RAD_PER_DEG


def shipped_text(name: str) -> str:
    return resources.files("sim").joinpath("data").joinpath("sensors").joinpath(
        f"{name}.toml").read_text(encoding="utf-8")


def edit(text: str, table: str, key: str, new_line: str | None) -> str:
    """Replace (or with None delete) the first ``key = ...`` line after ``[table]``."""
    start = text.index(f"[{table}]\n")
    match = re.compile(rf"^{re.escape(key)} = .*$", re.M).search(text, start)
    assert match is not None
    replacement = "" if new_line is None else new_line
    return text[: match.start()] + replacement + text[match.end():]


def test_shipped_presets_load_with_sources() -> None:
    """Both presets load; every parameter carries a unit and a non-empty source string."""
    assert {"paper-1970s", "mems-typical"} <= set(available_presets())
    for name in ("paper-1970s", "mems-typical"):
        preset = load_preset(name)
        assert preset.name == name
        assert len(preset.parameters) == 1 + 11 + 10  # rate, gyro fields, accel fields
        for p in preset.parameters:
            assert p.unit and p.source.strip(), (p.section, p.name)


def test_paper_preset_follows_the_paper() -> None:
    """paper-1970s: accelerometer high-pass at 50 Hz citing the paper; gyro a few 100 deg/s."""
    preset = load_preset("paper-1970s")
    assert preset.accelerometer.band_hz == (50.0, None)
    assert "paper" in preset.source("accelerometer", "band_low")
    assert "50 Hz" in preset.source("accelerometer", "band_low")
    full_scale_dps = preset.gyroscope.measurement_range / RAD_PER_DEG
    assert 100.0 <= full_scale_dps <= 1000.0


def test_mems_preset_values_in_si() -> None:
    """mems-typical, converted to SI (tolerance 1e-12 relative).

    2000 deg/s -> 34.9066 rad/s; 0.014 deg/s/rtHz -> 2.4435e-4 rad/s/rtHz; 24 g ->
    235.36 m/s^2; 175 ug/rtHz -> 1.7162e-3 m/s^2/rtHz; 30 deg/h/rt(h) ->
    30 * (pi/180) / 3600 / 60 rad/s/rt(s); gyro band 116 Hz low-pass.
    """
    preset = load_preset("mems-typical")
    g, a = preset.gyroscope, preset.accelerometer
    assert math.isclose(g.measurement_range, 2000.0 * RAD_PER_DEG, rel_tol=1e-12)
    assert math.isclose(g.noise_density, 0.014 * RAD_PER_DEG, rel_tol=1e-12)
    assert math.isclose(g.random_walk, 30.0 * RAD_PER_DEG / 3600.0 / 60.0, rel_tol=1e-12)
    assert math.isclose(a.measurement_range, 24.0 * G0_M_S2, rel_tol=1e-12)
    assert math.isclose(a.noise_density, 175e-6 * G0_M_S2, rel_tol=1e-12)
    assert g.band_hz == (None, 116.0)
    assert preset.rate_hz == 1000.0


def test_from_preset_builds_both_sensors() -> None:
    """from_preset gives an IMU at the nominal rate, or at the rate asked for."""
    imu = from_preset("paper-1970s", rng=np.random.default_rng(0))
    assert isinstance(imu, IMU)
    gyro, accel = imu
    assert isinstance(gyro, Gyroscope) and isinstance(accel, Accelerometer)
    assert gyro.rate_hz == accel.rate_hz == 2000.0
    assert from_preset("paper-1970s", 1000.0, np.random.default_rng(0)).gyroscope.rate_hz == 1000.0
    spec = load_preset("mems-typical").accelerometer
    assert Accelerometer.from_spec(spec, 500.0, np.random.default_rng(0)).rate_hz == 500


def test_from_preset_without_noise_needs_no_rng() -> None:
    """noise=False zeroes white noise and random walk and keeps every other parameter."""
    imu = from_preset("mems-typical", noise=False)
    full = load_preset("mems-typical")
    assert imu.gyroscope.spec.noise_density == 0.0 and imu.accelerometer.spec.random_walk == 0.0
    assert imu.gyroscope.spec.constant_bias == full.gyroscope.constant_bias
    acc = from_preset("paper-1970s", 1000.0, noise=False).accelerometer
    assert acc.spec.band_hz == (50.0, None) and acc.spec.noise_density == 0.0


def test_unknown_preset_name() -> None:
    """An unknown name is a one-line ValueError naming the file looked for and the choices."""
    with pytest.raises(ValueError) as info:
        load_preset("no-such-imu")
    message = str(info.value)
    assert "sim/data/sensors/no-such-imu.toml" in message
    assert "mems-typical" in message and "\n" not in message


MALFORMED = [
    # (table, key, new line or None to delete, text the message must contain)
    ("gyroscope.noise_density", "unit", 'unit = "furlong/s"', "gyroscope.noise_density.unit"),
    ("gyroscope.noise_density", "value", 'value = "0.014"', "gyroscope.noise_density.value"),
    ("gyroscope.noise_density", "value", "value = -0.014", "expected >= 0"),
    ("gyroscope.noise_density", "source", None, "gyroscope.noise_density.source"),
    ("gyroscope.constant_bias", "value", "value = [0.3, -0.5]", "gyroscope.constant_bias.value"),
    ("accelerometer.filter_order", "value", "value = 2.5", "accelerometer.filter_order.value"),
    ("accelerometer.band_high", "value", "value = 600.0", "accelerometer.band_high"),
    ("accelerometer.misalignment", "value", "value = 0.3", "accelerometer.misalignment.value"),
    ("rate_hz", "value", "value = 0.0", "rate_hz.value"),
]


@pytest.mark.parametrize(("table", "key", "line", "expected"), MALFORMED)
def test_malformed_preset_names_file_and_field(
    tmp_path: Path, table: str, key: str, line: str | None, expected: str
) -> None:
    """Each defect is a one-line ValueError that starts with the file and names the field."""
    path = tmp_path / "broken.toml"
    path.write_text(edit(shipped_text("mems-typical"), table, key, line), encoding="utf-8")
    with pytest.raises(ValueError) as info:
        load_preset(path)
    message = str(info.value)
    assert isinstance(info.value, PresetError)
    assert message.startswith(str(path)), message
    assert expected in message, message
    assert "\n" not in message


def test_malformed_structure(tmp_path: Path) -> None:
    """Missing table, misspelt parameter, stray top-level key and bad TOML are reported."""
    text = shipped_text("paper-1970s")
    cases = {
        "missing": (text.replace("[accelerometer.band_low]", "[accelerometer.band_lo]"),
                    "accelerometer.band_lo"),
        "stray": ("colour = 'red'\n" + text, "colour"),
        "syntax": (text + "\nthis is = = not toml\n", "invalid TOML"),
        "no-gyro": (text[: text.index("# --- Rate gyroscope")]
                    + text[text.index("# --- Accelerometer"):], "gyroscope"),
    }
    for label, (body, expected) in cases.items():
        path = tmp_path / f"{label}.toml"
        path.write_text(body, encoding="utf-8")
        with pytest.raises(ValueError) as info:
            load_preset(path)
        message = str(info.value)
        assert message.startswith(str(path)) and expected in message, (label, message)
        assert "\n" not in message, label


def test_preset_from_path_equals_by_name(tmp_path: Path) -> None:
    """A copy of a shipped preset read by path gives the same specs as by name."""
    path = tmp_path / "copy.toml"
    path.write_text(shipped_text("mems-typical"), encoding="utf-8")
    by_path, by_name = load_preset(path), load_preset("mems-typical")
    assert by_path.gyroscope == by_name.gyroscope
    assert by_path.accelerometer == by_name.accelerometer

"""An IMU: a gyroscope and an accelerometer sampled together, built from a preset."""

from __future__ import annotations

import os
from typing import NamedTuple

import numpy as np

from sim.sensors.accelerometer import Accelerometer
from sim.sensors.gyroscope import Gyroscope
from sim.sensors.presets import load_preset


class IMU(NamedTuple):
    """A gyroscope and an accelerometer at the same rate; unpacks as ``gyro, accel``.

    The gyroscope's g-sensitivity is driven by the same true specific force the
    accelerometer measures.
    """

    gyroscope: Gyroscope
    accelerometer: Accelerometer

    def measure(
        self, t_s: np.ndarray, angular_rate: np.ndarray, specific_force: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(gyro rad/s, accel m/s^2) readings, each (n, 3), for true rate and force (n, 3)."""
        return (
            self.gyroscope.measure(t_s, angular_rate, specific_force=specific_force),
            self.accelerometer.measure(t_s, specific_force),
        )

    def step(
        self, angular_rate: np.ndarray, specific_force: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """One sample of both: true rate (3,) rad/s and force (3,) m/s^2 in."""
        return (
            self.gyroscope.step(angular_rate, specific_force=specific_force),
            self.accelerometer.step(specific_force),
        )

    def reset(self) -> None:
        """Reset both sensors to their state just after construction."""
        self.gyroscope.reset()
        self.accelerometer.reset()


def from_preset(
    name: str | os.PathLike[str],
    rate_hz: float | None = None,
    rng: np.random.Generator | None = None,
    *,
    noise: bool = True,
) -> IMU:
    """Build the preset's gyroscope and accelerometer at rate_hz (default: its nominal).

    `name` is a packaged preset (``"mems-typical"``) or a preset file's path. Each sensor
    spawns its own random streams from ``rng``, so the two are independent and each is
    reproducible from the seed whatever order they are called in. ``noise=False`` turns
    white noise and random walk off (then no rng is needed). A bad preset raises
    `PresetError` (see `sim.sensors.presets`).
    """
    preset = load_preset(name)
    rate = preset.rate_hz if rate_hz is None else float(rate_hz)
    gyro_spec, accel_spec = preset.gyroscope, preset.accelerometer
    if not noise:
        gyro_spec, accel_spec = gyro_spec.without_noise(), accel_spec.without_noise()
    return IMU(
        gyroscope=Gyroscope.from_spec(gyro_spec, rate, rng),
        accelerometer=Accelerometer.from_spec(accel_spec, rate, rng),
    )

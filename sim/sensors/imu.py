"""An IMU: a gyroscope and an accelerometer sampled together."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from sim.sensors.accelerometer import Accelerometer
from sim.sensors.gyroscope import Gyroscope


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

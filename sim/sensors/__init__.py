"""Instrument models: datasheet-style gyroscope and accelerometer (SI units throughout).

Each sensor turns a true signal sampled at its output rate into what the instrument
would report: misalignment and scale-factor error, constant and random-walk bias,
g-sensitivity (gyroscope), a Butterworth pass band, white noise, saturation and
quantisation, in that order (see `sim.sensors.base`). Parameters are frozen specs
(`GyroSpec`, `AccelSpec`, see `sim.sensors.spec`); presets are TOML data files read by
`sim.sensors.presets` into specs, and `from_preset` builds a preset's `IMU` from them.
All randomness comes from a caller-supplied `numpy.random.Generator`.

The public API, what a user of the library calls:

- `from_preset(name, rate_hz, rng)`: a preset's gyroscope and accelerometer (an `IMU`);
  `available_presets()`, `load_preset(name)` (a `SensorPreset`: specs and sources).
- `Gyroscope`, `Accelerometer`: one sensor from keyword parameters or a spec
  (`from_spec`); `measure(t_s, true_values)` on a record (`measure_phases`: the same in
  three phases, for a real-time loop), `step(true_value)` per sample.
- `GyroSpec`, `AccelSpec`: frozen parameter sets; `NoiseModel`, `allan_deviation`,
  `white_noise_sigma`: the noise model and its check.

Placing the sensors on a vehicle (lever arm, yaw-gyro trace, sensor faults) is
`sim.instruments`; this package knows nothing of the vehicle.

Example:
    >>> import numpy as np
    >>> from sim.sensors import Accelerometer
    >>> acc = Accelerometer(2000.0, band_hz=(50.0, None))
    >>> acc.step(np.array([0.0, 0.0, 9.81])).round(12).tolist()  # DC never gets through
    [0.0, 0.0, 0.0]
"""

from sim.sensors.accelerometer import Accelerometer
from sim.sensors.base import InertialSensor
from sim.sensors.filters import BandFilter, design_band_sos
from sim.sensors.gyroscope import Gyroscope
from sim.sensors.imu import IMU, from_preset
from sim.sensors.noise import NoiseModel, allan_deviation, white_noise_sigma
from sim.sensors.presets import (
    PresetError,
    PresetParameter,
    SensorPreset,
    available_presets,
    load_preset,
)
from sim.sensors.spec import DEFAULT_FILTER_ORDER, AccelSpec, GyroSpec, SensorSpec

__all__ = [
    "DEFAULT_FILTER_ORDER",
    "IMU",
    "AccelSpec",
    "Accelerometer",
    "BandFilter",
    "GyroSpec",
    "Gyroscope",
    "InertialSensor",
    "NoiseModel",
    "PresetError",
    "PresetParameter",
    "SensorPreset",
    "SensorSpec",
    "allan_deviation",
    "available_presets",
    "design_band_sos",
    "from_preset",
    "load_preset",
    "white_noise_sigma",
]

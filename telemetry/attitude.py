"""The attitude the wire reports for a sample (MAVLink ATTITUDE, ATTITUDE_QUATERNION,
HIL_STATE_QUATERNION and the MCAP /attitude channel).

The sensor readings themselves come from the one instrument pipeline,
`sim.instruments` (`build_instruments`, `InstrumentedStepper`); this module only says
how the model's attitude is put on the wire.

Convention: roll is the roll angle wrapped to [-pi, pi], pitch and yaw are the
aeroballistic pitch and yaw angles r2, r3 of the observation. They are small angles
relative to the burnout flight path (the non-rolling aeroballistic frame), not a NED
attitude. The quaternion is built from the same Euler angles (ZYX order, as MAVLink
defines it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sim.model import Observation


def wrap_pi(angle_rad: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def euler_to_quaternion(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(w, x, y, z) of the ZYX rotation yaw, then pitch, then roll (rad)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


@dataclass(frozen=True)
class Attitude:
    """Reported attitude (rad) and its quaternion (w, x, y, z); see the module docstring."""

    roll_rad: float
    pitch_rad: float
    yaw_rad: float
    q: tuple[float, float, float, float]


def attitude_of(obs: Observation) -> Attitude:
    """The attitude MAVLink and MCAP report for an observation."""
    roll = wrap_pi(float(obs.roll_angle_rad))
    pitch, yaw = float(obs.pitch_rad), float(obs.yaw_rad)
    return Attitude(roll, pitch, yaw, euler_to_quaternion(roll, pitch, yaw))

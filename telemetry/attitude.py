"""The attitude the wire reports for a sample (MAVLink ATTITUDE, ATTITUDE_QUATERNION,
HIL_STATE_QUATERNION and the MCAP /attitude channel).

The sensor readings themselves come from the one instrument pipeline,
`sim.instruments` (`build_instruments`, `InstrumentedStepper`); this module only says
how the model's attitude is put on the wire.

Two conventions, one per kind of run:

- A whole flight (`sim.flight`, the trajectory known): the body's attitude in the local
  NED frame of the launch site, as MAVLink defines ATTITUDE ("aeronautical frame ...
  ZYX, intrinsic") and ATTITUDE_QUATERNION / HIL_STATE_QUATERNION (the rotation from
  the body frame to NED): a rocket on an 85 deg rail shows 85 deg of pitch, and the
  horizon of a ground station tips over as the flight path does. Built from the run's
  body axes (`FlightSolution.body_axes_enu`), once for the whole flight
  (`ned_attitudes`). The body frame is the model's (x the rocket axis, y and z
  transverse, right-handed): for a spinning axisymmetric body that is MAVLink's
  forward-right-down up to where roll counts from.
- The paper's burnout window (no trajectory: the model's frame is the burnout flight
  path, whose direction in NED the scenario does not say): roll is the roll angle
  wrapped to [-pi, pi], pitch and yaw are the aeroballistic pitch and yaw angles r2, r3
  of the observation, small angles relative to the burnout flight path (the non-rolling
  aeroballistic frame). The quaternion is built from the same Euler angles (ZYX order,
  as MAVLink defines it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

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
    return attitude_from(float(obs.roll_angle_rad), float(obs.pitch_rad), float(obs.yaw_rad))


def attitude_from(roll_angle_rad: float, pitch_rad: float, yaw_rad: float) -> Attitude:
    """`attitude_of` from an observation's roll angle, pitch and yaw (rad, plain floats):
    the roll wrapped to [-pi, pi), the quaternion of the three."""
    roll = wrap_pi(roll_angle_rad)
    return Attitude(roll, pitch_rad, yaw_rad, euler_to_quaternion(roll, pitch_rad, yaw_rad))


@dataclass(frozen=True)
class AttitudeTable:
    """Attitudes of a whole run (rad; quaternion columns w, x, y, z), one row a sample."""

    roll_rad: NDArray[np.float64]
    pitch_rad: NDArray[np.float64]
    yaw_rad: NDArray[np.float64]
    q: NDArray[np.float64]  # (n, 4)

    def at(self, k: int) -> Attitude:
        """Sample k's attitude."""
        q = self.q[k]
        return Attitude(float(self.roll_rad[k]), float(self.pitch_rad[k]),
                        float(self.yaw_rad[k]),
                        (float(q[0]), float(q[1]), float(q[2]), float(q[3])))


def ned_attitudes(body_axes_enu: NDArray[np.float64]) -> AttitudeTable:
    """The body's attitude in local NED from its axes in ENU (`body_axes_enu` (n, 3, 3):
    rows the body x, y, z axes, unit vectors east, north, up).

    The quaternion comes from the rotation matrix by Shepperd's method (largest
    diagonal term first: no loss of precision at any attitude, a vertical rocket
    included), the Euler angles from the quaternion with the pitch clipped to
    [-pi/2, pi/2]: at a pitch of 90 deg roll and yaw are not separable, and only
    their sum or difference is meaningful, as for any ZYX attitude. Signs: w >= 0."""
    b = np.asarray(body_axes_enu, dtype=float)
    # Body axes in NED (north, east, down): the columns of the body-to-NED matrix.
    axes_ned = np.stack([b[..., 1], b[..., 0], -b[..., 2]], axis=-1)
    m = np.swapaxes(axes_ned, -1, -2)  # m[:, i, j]: NED component i of body axis j
    q = _quaternion_of_matrix(m)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return AttitudeTable(roll, pitch, yaw, q)


def _quaternion_of_matrix(m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Unit quaternions (n, 4) (w, x, y, z), w >= 0, of rotation matrices m (n, 3, 3)
    (Shepperd 1978, J. Guidance Control 1(3): the branch of the largest of
    trace, m00, m11, m22 keeps the square root away from zero)."""
    n = m.shape[0]
    t = np.stack([m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2], m[:, 0, 0], m[:, 1, 1], m[:, 2, 2]],
                 axis=1)
    branch = np.argmax(t, axis=1)
    q = np.empty((n, 4))
    r = np.sqrt(np.maximum(1.0 + 2.0 * t[np.arange(n), branch] - t[:, 0], 0.0))
    s = 0.5 / np.where(r > 0.0, r, 1.0)
    d21, d02, d10 = m[:, 2, 1] - m[:, 1, 2], m[:, 0, 2] - m[:, 2, 0], m[:, 1, 0] - m[:, 0, 1]
    a01, a02, a12 = m[:, 0, 1] + m[:, 1, 0], m[:, 0, 2] + m[:, 2, 0], m[:, 1, 2] + m[:, 2, 1]
    cases = (
        (0.5 * r, d21 * s, d02 * s, d10 * s),
        (d21 * s, 0.5 * r, a01 * s, a02 * s),
        (d02 * s, a01 * s, 0.5 * r, a12 * s),
        (d10 * s, a02 * s, a12 * s, 0.5 * r),
    )
    for i, case in enumerate(cases):
        sel = branch == i
        for j in range(4):
            q[sel, j] = case[j][sel]
    q *= np.where(q[:, :1] < 0.0, -1.0, 1.0)
    return q / np.linalg.norm(q, axis=1, keepdims=True)

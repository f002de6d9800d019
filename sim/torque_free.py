"""Torque-free motion of an axisymmetric rigid body, in closed form, and the rotation
helpers the whole flight builds its attitude with.

Out of the atmosphere (sim.coning's vacuum: restoring and damping below 1e-4 of their
burnout values) nothing turns the vehicle, and Euler's equations of a body with
Iyy = Izz = I, Ixx its roll inertia, are solved exactly: the spin p = w_x stays
constant, the transverse rate keeps its magnitude and turns in the body at
(Ixx / I - 1) p, and the angular momentum H = Ixx p x_b + I w_t is fixed in inertial
space. Since w = H / I + (1 - Ixx / I) p x_b, the attitude is

    R(tau) = Rot(H/|H|, |H| tau / I) R0 Rot(e_x, (1 - Ixx / I) p tau)

(R maps body to inertial coordinates: its columns are the body axes): a rotation about
the fixed H at the precession rate |H| / I after a body-fixed spin about the axis. The
body axis cones about H at the constant half-angle atan(I |w_t| / (Ixx p)), the angle
sim.coning's exo cone reports (e.g. Kane, Likins and Levinson, Spacecraft Dynamics,
1983, section 3.1; Wie, Space Vehicle Dynamics and Control, 2008, section 6.3).

Everything here is plain numpy on (n, 3, 3) rotation matrices (SI: rad, rad/s, kg m^2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def rotations_about(axis: ArrayLike, angle_rad: ArrayLike) -> Array:
    """Rodrigues' rotation by each angle (n,) about one unit `axis` (3,): (n, 3, 3),
    c I + s [u]x + (1 - c) u u^T written out element by element (no (n, 3, 3)
    temporaries: a whole flight's samples at once)."""
    u = np.asarray(axis, dtype=float)
    u = u / np.linalg.norm(u)
    a = np.atleast_1d(np.asarray(angle_rad, dtype=float))
    s, c = np.sin(a), np.cos(a)
    k = 1.0 - c
    x, y, z = (float(v) for v in u)
    out = np.empty((a.size, 3, 3))
    out[:, 0, 0] = c + k * x * x
    out[:, 0, 1] = k * x * y - s * z
    out[:, 0, 2] = k * x * z + s * y
    out[:, 1, 0] = k * x * y + s * z
    out[:, 1, 1] = c + k * y * y
    out[:, 1, 2] = k * y * z - s * x
    out[:, 2, 0] = k * x * z - s * y
    out[:, 2, 1] = k * y * z + s * x
    out[:, 2, 2] = c + k * z * z
    return out


def zyx_matrix(roll_rad: ArrayLike, pitch_rad: ArrayLike, yaw_rad: ArrayLike) -> Array:
    """Rz(yaw) Ry(pitch) Rx(roll), (n, 3, 3): the rotation of MAVLink's Euler angles
    (telemetry.attitude.euler_to_quaternion builds the same one as a quaternion)."""
    r, p, y = (np.atleast_1d(np.asarray(v, dtype=float)) for v in (roll_rad, pitch_rad, yaw_rad))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    out = np.empty((r.size, 3, 3))
    out[:, 0, 0] = cy * cp
    out[:, 0, 1] = cy * sp * sr - sy * cr
    out[:, 0, 2] = cy * sp * cr + sy * sr
    out[:, 1, 0] = sy * cp
    out[:, 1, 1] = sy * sp * sr + cy * cr
    out[:, 1, 2] = sy * sp * cr - cy * sr
    out[:, 2, 0] = -sp
    out[:, 2, 1] = cp * sr
    out[:, 2, 2] = cp * cr
    return out


def zyx_angles(R: Array) -> tuple[Array, Array, Array]:
    """(roll, pitch, yaw) (rad) of rotations R (n, 3, 3) = Rz(yaw) Ry(pitch) Rx(roll);
    pitch in [-pi/2, pi/2], roll and yaw in (-pi, pi]."""
    pitch = -np.arcsin(np.clip(R[:, 2, 0], -1.0, 1.0))
    roll = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    return roll, pitch, yaw


@dataclass(frozen=True)
class TorqueFree:
    """Torque-free motion from `R0` (3, 3; columns: body axes in the inertial frame) and
    the body-frame angular velocity `omega0_rad_s` (3,), for a body of roll inertia
    `ixx_kg_m2` and transverse inertia `itrans_kg_m2` (Iyy = Izz)."""

    R0: Array
    omega0_rad_s: Array
    ixx_kg_m2: float
    itrans_kg_m2: float

    @property
    def angular_momentum(self) -> Array:
        """H (3,) in the inertial frame, kg m^2/s: constant."""
        w = np.asarray(self.omega0_rad_s, dtype=float)
        return np.asarray(self.R0 @ (np.array([self.ixx_kg_m2, self.itrans_kg_m2,
                                               self.itrans_kg_m2]) * w), dtype=float)

    @property
    def body_nutation_rad_s(self) -> float:
        """(1 - Ixx / I) p: the rate the body spins about its axis on top of the
        precession; the transverse rate turns in the body at minus this."""
        return (1.0 - self.ixx_kg_m2 / self.itrans_kg_m2) * float(self.omega0_rad_s[0])

    @property
    def cone_half_angle_rad(self) -> float:
        """Angle between the body axis and H: atan(I |w_t| / (Ixx p)), constant."""
        w = np.asarray(self.omega0_rad_s, dtype=float)
        return float(np.arctan2(self.itrans_kg_m2 * np.hypot(w[1], w[2]),
                                self.ixx_kg_m2 * w[0]))

    def attitude(self, tau_s: ArrayLike) -> Array:
        """R (n, 3, 3) at times `tau_s` (s) after the start."""
        tau = np.atleast_1d(np.asarray(tau_s, dtype=float))
        H = self.angular_momentum
        h = float(np.linalg.norm(H))
        body = rotations_about((1.0, 0.0, 0.0), self.body_nutation_rad_s * tau)
        if h == 0.0:
            return self.R0[None] @ body
        return rotations_about(H / h, h / self.itrans_kg_m2 * tau) @ self.R0[None] @ body

    def body_rates(self, R: Array) -> Array:
        """Body-frame angular velocity (n, 3) rad/s at attitudes R (from `attitude`):
        R^T H / I + (1 - Ixx / I) p e_x."""
        w = np.einsum("nji,j->ni", R, self.angular_momentum) / self.itrans_kg_m2
        w[:, 0] += self.body_nutation_rad_s
        return w

    def body_angular_accel(self, omega_body: Array) -> Array:
        """d/dt of the body-frame rates (n, 3) rad/s^2, Euler's equations with no moment:
        (0, W w_z, -W w_y), W the body nutation rate."""
        W = self.body_nutation_rad_s
        out = np.zeros_like(omega_body)
        out[:, 1] = W * omega_body[:, 2]
        out[:, 2] = -W * omega_body[:, 1]
        return out

"""Perturbing moments as composable terms (the paper's Cases 1-7).

Each term returns its moment about the aeroballistic y (pitch, M2) and z (yaw, M3)
axes in N m, evaluated on arrays of times, plus an optional extra stiffness
multiplying the angles (N m/rad) for terms that, like the paper's printed f4 r2,
scale with the attitude. The non-rolling aeroballistic frame turns relative to the
body by the roll angle phi: a moment fixed in the body at body angle theta shows in
it as M (cos(phi + theta), sin(phi + theta)), i.e. it rotates at the roll rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass(frozen=True)
class Coefficients:
    """The time-varying coefficients of Eqs. (3)-(5) on an array of times.

    stiffness_n_m_rad: -57.3 f1(t) (scaled), damping_n_m_s_rad: f2(t) (scaled),
    jet_damping_n_m_s_rad: the jet part of f2 alone, roll_rate_rad_s: p = r1',
    roll_angle_rad: r1, thrust_n: tailoff thrust, dynamic_pressure_ratio: q(t) / q(0),
    read from the vehicle's (unscaled) restoring curve, whose shape is the dynamic
    pressure's at the nearly constant coast Mach number (the f1 proxy);
    unscaled_restoring_n_m_rad: that curve itself (N m/rad, before the scenario's
    restoring_scale), which the aerodynamic forces of the observation follow.
    """

    t_s: Array
    stiffness_n_m_rad: Array
    damping_n_m_s_rad: Array
    jet_damping_n_m_s_rad: Array
    roll_rate_rad_s: Array
    roll_angle_rad: Array
    thrust_n: Array
    dynamic_pressure_ratio: Array
    unscaled_restoring_n_m_rad: Array


class RollDirections:
    """cos and sin of the roll angle plus a body angle on the times of one `Coefficients`,
    each body angle's once: the bent payload's moment (here) and its mass offset's
    force (`sim.elastic`) turn with the body at the same angle, and on the structured
    route's long time arrays the trigonometry is a large part of the model's
    evaluation. One evaluation's helper (made and dropped with it), not a cache."""

    def __init__(self, c: Coefficients) -> None:
        self._roll_angle_rad = c.roll_angle_rad
        self._done: dict[tuple[float, float], tuple[Array, Array]] = {}

    def of(self, body_angle_rad: float) -> tuple[Array, Array]:
        """(cos a, sin a), a = roll angle + body_angle_rad (rad), as each term computed
        them (the same sum, the same functions: the same numbers)."""
        # The sign with the value: x + 0.0 and x + (-0.0) differ for x = -0.0.
        key = (body_angle_rad, math.copysign(1.0, body_angle_rad))
        done = self._done.get(key)
        if done is None:
            a = self._roll_angle_rad + body_angle_rad
            done = self._done[key] = (np.cos(a), np.sin(a))
        return done


def roll_directions(c: Coefficients, directions: RollDirections | None,
                    body_angle_rad: float) -> tuple[Array, Array]:
    """(cos a, sin a) of `RollDirections.of`, from `directions` when the caller shares
    one, else computed here."""
    return (RollDirections(c) if directions is None else directions).of(body_angle_rad)


class MomentTerm(Protocol):
    """A perturbing moment. `moment` gives (M2, M3) in N m on the times of `c`;
    `directions` (optional): the caller's `RollDirections` of `c`, shared with the
    other terms of one evaluation."""

    @property
    def name(self) -> str:
        """What the moment is, for summaries (read-only: the terms are frozen)."""
        ...

    def moment(self, c: Coefficients,
               directions: RollDirections | None = None) -> tuple[Array, Array]: ...

    def stiffness(self, c: Coefficients) -> tuple[Array, Array] | None:
        """Extra (pitch, yaw) stiffness in N m/rad added to the angle terms, or None."""
        ...


@dataclass(frozen=True)
class BodyFixedMoment:
    """A constant moment fixed in the rolling body (the bent payload, Case 1).

    magnitude_n_m about the body axis at `body_angle_rad` in the body's y-z plane.
    """

    magnitude_n_m: float
    body_angle_rad: float = 0.0
    name: str = "bent_payload"

    def moment(self, c: Coefficients,
               directions: RollDirections | None = None) -> tuple[Array, Array]:
        cos_a, sin_a = roll_directions(c, directions, self.body_angle_rad)
        return self.magnitude_n_m * cos_a, self.magnitude_n_m * sin_a

    def stiffness(self, c: Coefficients) -> None:
        return None


@dataclass(frozen=True)
class CentrifugalMoment:
    """The bent payload as physics has it: a payload mass m offset e from the axis, a
    distance l from the mass center, feels m e p^2 outward in the rolling body, a moment
    m e l p^2 fixed in the body at the instantaneous roll rate p (Case 1).

    In the rigid-body equations this is the product of inertia m e l of a tilted
    principal axis; it does not depend on the air and persists in vacuum.
    mass_moment_kg_m: m e l (kg m^2).
    """

    mass_moment_kg_m2: float
    body_angle_rad: float = 0.0
    name: str = "bent_payload"

    def moment(self, c: Coefficients,
               directions: RollDirections | None = None) -> tuple[Array, Array]:
        m = self.mass_moment_kg_m2 * c.roll_rate_rad_s**2
        cos_a, sin_a = roll_directions(c, directions, self.body_angle_rad)
        return m * cos_a, m * sin_a

    def stiffness(self, c: Coefficients) -> None:
        return None


@dataclass(frozen=True)
class FixedMoment:
    """A constant moment fixed in the non-rolling aeroballistic frame (Case 2).

    magnitude_n_m about the axis at `direction_rad` from y toward z (0: pitch axis y,
    pi/2: yaw axis z). A stand-in for magnus or lee-side vorticity moments: with
    `law` ``"dynamic-pressure"`` (default) it is an aerodynamic moment, magnitude_n_m at
    burnout times q(t) / q(0), and vanishes in vacuum; ``"constant"`` holds it (the
    earlier reading, kept as a sensitivity: in vacuum its trim runs away).
    """

    magnitude_n_m: float
    direction_rad: float
    law: Literal["dynamic-pressure", "constant"] = "dynamic-pressure"
    name: str = "arbitrary"

    def moment(self, c: Coefficients,
               directions: RollDirections | None = None) -> tuple[Array, Array]:
        one = (c.dynamic_pressure_ratio if self.law == "dynamic-pressure"
               else np.ones_like(c.t_s))
        return (
            self.magnitude_n_m * np.cos(self.direction_rad) * one,
            self.magnitude_n_m * np.sin(self.direction_rad) * one,
        )

    def stiffness(self, c: Coefficients) -> None:
        return None


@dataclass(frozen=True)
class VibratoryMoment:
    """The paper's vibratory functions f4 = b + a sin(w t), f5 = b + a cos(w t).

    As printed, Eq. (4) adds r2 f4 and r3 f5 to the moments; with r in rad that makes
    them about 1e-7 of the restoring term, so they cannot matter. Two readings:

    - ``"restoring-angle"`` (default): f4, f5 are the vibratory angular displacement
      (rad) the paper says SHOCK computed, and act as an angle offset inside the
      restoring term: M2 = -k(t) f4, M3 = -k(t) f5. The moment then falls with the
      restoring moment as the vehicle leaves the atmosphere.
    - ``"as-printed"``: M2 = r2 f4 * unit, M3 = r3 f5 * unit, with `unit` the paper's
      moment unit per rad (lb-ft/rad in N m/rad).

    `frame` ``"body"`` takes (f4, f5) as fixed in the rolling body and rotates them by the
    roll angle; ``"aeroballistic"`` uses them as printed, in the non-rolling frame.
    """

    bias: float
    amplitude: float
    omega_rad_s: float
    coupling: Literal["restoring-angle", "as-printed"] = "restoring-angle"
    frame: Literal["aeroballistic", "body"] = "aeroballistic"
    as_printed_unit_n_m_rad: float = 1.0
    name: str = "vibratory"

    def angles(self, c: Coefficients) -> tuple[Array, Array]:
        """(f4, f5) on the times of `c`, in the aeroballistic frame."""
        wt = self.omega_rad_s * c.t_s
        f4 = self.bias + self.amplitude * np.sin(wt)
        f5 = self.bias + self.amplitude * np.cos(wt)
        if self.frame == "body":
            cp, sp = np.cos(c.roll_angle_rad), np.sin(c.roll_angle_rad)
            f4, f5 = f4 * cp - f5 * sp, f4 * sp + f5 * cp
        return f4, f5

    def moment(self, c: Coefficients,
               directions: RollDirections | None = None) -> tuple[Array, Array]:
        if self.coupling == "as-printed":
            z = np.zeros_like(c.t_s)
            return z, z
        f4, f5 = self.angles(c)
        return -c.stiffness_n_m_rad * f4, -c.stiffness_n_m_rad * f5

    def stiffness(self, c: Coefficients) -> tuple[Array, Array] | None:
        if self.coupling != "as-printed":
            return None
        f4, f5 = self.angles(c)
        return f4 * self.as_printed_unit_n_m_rad, f5 * self.as_printed_unit_n_m_rad


@dataclass(frozen=True)
class ThrustMisalignmentMoment:
    """Tailoff thrust acting at `misalignment_rad` to the axis at the nozzle arm (body-fixed).

    The paper assumes thrust misalignment negligible (assumption 8): the default
    scenarios use 0. M = T(t) sin(delta) l1, fixed in the body at `body_angle_rad`.
    """

    misalignment_rad: float
    arm_m: float
    body_angle_rad: float = 0.0
    name: str = "thrust_misalignment"

    def moment(self, c: Coefficients,
               directions: RollDirections | None = None) -> tuple[Array, Array]:
        m = c.thrust_n * np.sin(self.misalignment_rad) * self.arm_m
        cos_a, sin_a = roll_directions(c, directions, self.body_angle_rad)
        return m * cos_a, m * sin_a

    def stiffness(self, c: Coefficients) -> None:
        return None

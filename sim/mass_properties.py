"""Rigid-body mass properties of a beam's mass distribution, and the EI calibration.

The distribution is the one the finite-element model (:mod:`sim.beam`) integrates: mass
per length linear within each element, plus point masses. SI units.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim.beam import _check_inputs, _positive_array, _positive_scalar, beam_modes

__all__ = ["MassProperties", "calibrate_ei_scale", "mass_properties"]


@dataclass(frozen=True)
class MassProperties:
    """Rigid-body mass properties: total mass (kg), mass centre from the nose (m), and the
    transverse (pitch/yaw) moment of inertia about the mass centre (kg m^2; beam model: point
    masses and distributed mass on the axis, no section or rotary inertia)."""

    mass_kg: float
    cg_m: float
    pitch_inertia_kg_m2: float


def mass_properties(
    length_m: float,
    mass_per_length_kg_m: Sequence[float] | np.ndarray,
    lumped: Sequence[tuple[float, float]] = (),
) -> MassProperties:
    """Exact mass, mass centre and transverse inertia of the linear-per-element distribution
    (the one the FE model integrates) plus point masses. Units as :func:`beam_modes`."""
    m = _positive_array(mass_per_length_kg_m, "mass_per_length_kg_m", "kg/m")
    c = _check_inputs(length_m, m, np.ones_like(m), lumped, ())
    x = np.linspace(0.0, c.L, m.size)
    a, b = x[:-1], x[1:]
    ma, mb = m[:-1], m[1:]
    h = b - a
    # Integrals of m(x) x^k over each element with m linear: exact closed forms.
    m0 = h * (ma + mb) / 2
    m1 = h * (ma * (2 * a + b) + mb * (a + 2 * b)) / 6
    m2 = h * (ma * (3 * a * a + 2 * a * b + b * b) + mb * (a * a + 2 * a * b + 3 * b * b)) / 12
    tot = float(np.sum(m0))
    s1 = float(np.sum(m1))
    s2 = float(np.sum(m2))
    for p, mass in c.lumped:
        tot += mass
        s1 += mass * p
        s2 += mass * p * p
    cg = s1 / tot
    return MassProperties(tot, cg, s2 - tot * cg * cg)


def calibrate_ei_scale(
    length_m: float,
    mass_per_length_kg_m: Sequence[float] | np.ndarray,
    ei_n_m2: Sequence[float] | np.ndarray,
    target_hz: float,
    *,
    lumped: Sequence[tuple[float, float]] = (),
) -> float:
    """Factor on EI that puts the first free-free mode of the continuous beam at ``target_hz``.

    Exact in one step: every frequency scales as the square root of a uniform EI factor.
    """
    target = _positive_scalar(target_hz, "target_hz", "Hz")
    f1 = float(
        beam_modes(
            length_m, mass_per_length_kg_m, ei_n_m2, lumped=lumped, n_modes=1
        ).frequencies_hz[0]
    )
    return (target / f1) ** 2

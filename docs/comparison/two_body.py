"""Rows of the paper's loose-joint questions on the two-body model (sim.twobody)."""

from __future__ import annotations

import numpy as np

from comparison.common import (
    CASE5_CONE_DEG,
    CASE7_CONE_DEG,
    LBIN,
    STIFFENING_FACTOR,
    TWO_BODY_RUN_S,
    Row,
)
from sim.scenario import load_scenario
from sim.twobody import (
    TwoBodySolution,
    instrument_body,
    simulate_two_body,
    whirl_growth_per_s,
)
from sim.vehicle import Vehicle, load_vehicle


def two_body(name: str, stiffness_lb_in: float, zeta: float, roll_scale: float) -> TwoBodySolution:
    veh = load_vehicle("nitehawk9")
    k0 = veh.structure.joint_stiffness_n_m_rad
    sc = load_scenario(name).with_overrides({
        "joint_stiffness_scale": stiffness_lb_in * LBIN / k0, "joint_damping_ratio": zeta,
        "roll_rate_scale": roll_scale})
    return simulate_two_body(veh, sc, TWO_BODY_RUN_S)


def two_body_rows(vehicle: Vehicle) -> list[Row]:
    """The paper's loose-joint questions on the two-body model (sim.twobody)."""
    grid = [  # (stiffness lb-in/rad, damping ratio, roll-rate scale)
        (1e4, 0.05, 1.1), (7.6e4, 0.0, 1.1), (7.6e4, 0.01, 1.1), (7.6e4, 0.05, 0.9),
        (7.6e4, 0.05, 1.0), (7.6e4, 0.05, 1.1), (1e6 / 12, 0.05, 1.1), (2e5, 0.05, 1.1),
        (1e6, 0.05, 1.1),
    ]
    runs = {g: two_body("case5", *g) for g in grid}
    p0 = float(vehicle.roll_rate_rad_s(np.zeros(1))[0])
    finals = {g: r.final() for g, r in runs.items()}
    where = instrument_body(vehicle)
    cells = "; ".join(
        f"{k:.2g}/{100 * z:g}%/x{s:g}: {f[0]:.1f}, {f[1]:.1f}, {f[2]:.1f}"
        for (k, z, s), f in finals.items())
    cone = {g: max(f[0], f[1]) for g, f in finals.items()}

    def hits(lo: float) -> str:
        at_least = [g for g, c in cone.items() if c >= lo]
        if not at_least:
            return f"{lo:g} deg not reached"
        return f"{lo:g} deg or more only at " + ", ".join(
            f"{k:.2g}/{100 * z:g}%/x{s:g} ({cone[(k, z, s)]:.0f} deg)" for k, z, s in at_least)

    sigma = "; ".join(
        f"{k:.2g}/{100 * z:g}%/x{s:g}: {whirl_growth_per_s(runs[(k, z, s)].params, s * p0):+.2f}"
        for k, z, s in grid)
    rows = [Row(
        "Cases 5-7 on the two-body joint: does the exo cone reach 10-15 deg and about 30 deg "
        "for joint stiffness 1e4-1e6 lb-in/rad, damping 0-5 %, roll rate +-10 %?",
        "Cases 5-7",
        f"after {TWO_BODY_RUN_S:g} s from burnout (Case 5 inputs), stiffness/damping/roll: "
        f"main-body cone, payload cone, bend (deg, last-second means): {cells}. Closed-form "
        f"whirl growth zeta (p - w_j), 1/s: {sigma}. The gyros are in the {where}",
        hits(CASE5_CONE_DEG[0]) + "; " + hits(CASE7_CONE_DEG[0]),
        "Mechanism: the joint's forward whirl, destabilised by damping that rotates with the "
        "vehicle when the roll rate exceeds the joint frequency (sigma about zeta (p - w_j)); "
        "it self-limits as the conserved angular momentum pulls the spin down to w_j. The "
        "Thomson-Reiter energy sink of this minor-axis spinner is days or more here. Case 7's "
        "x4 vibratory input has no counterpart (the two-body model has no SHOCK forcing). "
        "What would be needed for 30 deg: a larger whirl limit (softer joint at a higher "
        "spin, or a second destabilising source). The aerodynamic moments act on the main "
        "body only, so in the atmosphere the joint carries their whole reaction (an upper "
        "bound on the early bend). Mass split calibrated to I = 335 slug-ft^2.",
    )]
    soft = max(finals[(7.6e4, 0.05, 1.1)][:2])
    stiff = max(finals[(1e6, 0.05, 1.1)][:2])
    mid = max(finals[(2e5, 0.05, 1.1)][:2])
    rows.append(Row(
        "Coning was greatly reduced by stiffening the payload separation joint",
        "Case 7 text",
        f"largest body cone at +10 % roll, 5 % damping: {soft:.2f} deg at 7.6e4 lb-in/rad, "
        f"{mid:.2f} deg at 2e5, {stiff:.2f} deg at 1e6",
        ("matches" if soft > STIFFENING_FACTOR * stiff else "not reproduced"),
        "A joint frequency above the roll rate removes the whirl; the remaining cone is the "
        f"atmospheric exit's. Threshold: reduced x{STIFFENING_FACTOR:g}.",
    ))
    return rows

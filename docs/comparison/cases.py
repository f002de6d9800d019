"""Rows of the paper's cases (Figs. 5-6 and the text): normal flight, lock-in, Cases 1-8."""

from __future__ import annotations

import numpy as np

from comparison.common import (
    CASE5_CONE_DEG,
    CASE7_CONE_DEG,
    DIVERGES_FACTOR,
    EXO_RUN_S,
    FREQUENCY_REL_TOL,
    LITTLE_EFFECT_DEG,
    SLIGHT_DECAY_FACTOR,
    Row,
    at,
    below,
    envelope,
    exo,
    run,
    within,
)
from sim.analysis import mean_over, oscillation_frequency_hz
from sim.model import Observation
from sim.scenario import load_scenario
from sim.units import N_M_PER_LBF_FT
from sim.vehicle import Vehicle


def case_rows(runs: dict[str, Observation], vehicle: Vehicle) -> list[Row]:
    """The rows of normal flight, lock-in and Cases 1-8, from the 10 s `runs`."""
    rows: list[Row] = []
    normal = runs["normal"]
    e_n = envelope(normal)
    i_min = int(np.argmin(e_n))
    decay = e_n[0] / e_n[i_min]
    grows_after = e_n[-1] > e_n[i_min] * 1.01
    rows.append(
        Row(
            "Normal flight: slight oscillation at burnout; it damps slightly, then diverges "
            "slightly as the vehicle leaves the atmosphere",
            "Fig. 5a",
            f"total-angle envelope {e_n[0]:.2f} deg at 0 s, minimum {e_n[i_min]:.3f} deg at "
            f"{normal.t_s[i_min]:.1f} s, {e_n[-1]:.3f} deg at 10 s",
            ("matches" if grows_after and decay < SLIGHT_DECAY_FACTOR
             else "partly" if grows_after else "not reproduced"),
            "The shape is there (decay, then growth once the falling stiffness outpaces the "
            "damping, (1/4)|k'/k| > c/2I), but the decay is not slight: a factor "
            f"{decay:.0f} (threshold {SLIGHT_DECAY_FACTOR:g}). Table 1 read as lb-ft per rad/s "
            "gives a damping ratio of 4-6 %, i.e. strong decay over the 15 cycles of the window.",
        )
    )
    lock = runs["lock-in"]
    e_l = envelope(lock)
    held = run("lock-in", bent_payload_law="constant")
    e_h = envelope(held)
    # Lock-in as an outcome: the roll equation from the vehicle file, nominal and dispersed.
    eq = {s: run("lock-in", roll_profile="equation", roll_equilibrium_scale=s)
          for s in (1.0, 0.5)}
    sc_eq = load_scenario("lock-in")
    k_t = vehicle.restoring_n_m_rad(normal.t_s)
    w_pitch = np.sqrt(k_t / (vehicle.iyy_kg_m2 - vehicle.ixx_kg_m2))
    crosses = {s: bool(np.any(np.diff(np.sign(o.roll_rate_rad_s - w_pitch)) != 0))
               for s, o in eq.items()}
    growth_eq = {s: float(envelope(o)[-1] / at(o, envelope(o), 2.0)) for s, o in eq.items()}
    rows.append(
        Row(
            "Roll-pitch lock-in: highly divergent when the roll rate coincides with the pitch "
            "frequency (bent payload moment as the disturbance)",
            "Fig. 5b",
            f"roll rate prescribed at the pitch frequency (sensitivity), bent payload m e l p^2: "
            f"envelope {at(lock, e_l, 2.0):.2f} deg at 2 s, {at(lock, e_l, 6.0):.2f} deg at 6 s, "
            f"{e_l[-1]:.2f} deg at 10 s (with the 195 lb-ft held: {e_h[-1]:.1f} deg at 10 s). "
            f"Roll equation (outcome): equilibrium {vehicle.roll_equilibrium_rad_s:g} rad/s "
            f"{'crosses' if crosses[1.0] else 'never crosses'} the pitch frequency "
            f"({w_pitch[0]:.1f} rad/s at burnout, falling); dispersed to 0.5 of it "
            f"{'it crosses' if crosses[0.5] else 'no crossing'}, envelope x{growth_eq[0.5]:.2f} "
            "from 2 s to 10 s",
            ("matches" if max(growth_eq.values()) > DIVERGES_FACTOR
             else "not reproduced (as an outcome)"),
            "Resonant forcing of a body-fixed moment has the steady amplitude M / (c p). With "
            "the moment m e l p^2 (centrifugal, as the paper's own 35.5 lb implies) and p held "
            "at the falling pitch frequency, M / (c p) = m e l p / c grows only as fast as p/c. "
            "The roll equation has no induced roll moment (the equations stay linear in the "
            "attitude), so a resonance can be passed through but not held: true lock-in would "
            f"need a roll moment coupled to the angle of attack. Threshold: x{DIVERGES_FACTOR:g}. "
            f"Prescribed-profile scenario: {sc_eq.description}",
        )
    )
    d1 = np.abs(runs["case1"].total_angle_deg - normal.total_angle_deg)[normal.t_s <= 6.0]
    p_nom = float(vehicle.roll_rate_rad_s(np.zeros(1))[0])
    m_bent = vehicle.bent_payload_mass_moment_kg_m2 * p_nom**2
    k6 = float(vehicle.restoring_n_m_rad(np.array([6.0]))[0])
    off = np.degrees(m_bent / abs(k6 - (vehicle.iyy_kg_m2 - vehicle.ixx_kg_m2) * p_nom**2))
    rows.append(
        Row(
            "Case 1: the bent payload has very little effect on the motion",
            "Fig. 5c",
            f"largest change of the total angle over 0-6 s: {d1.max():.2f} deg "
            f"(normal flight starts at {e_n[0]:.2f} deg)",
            below(d1.max(), LITTLE_EFFECT_DEG),
            f"The body-fixed m e l p^2 = {m_bent / N_M_PER_LBF_FT:.0f} lb-ft at {p_nom:g} rad/s "
            f"is far from resonance: M / |k - (I - Ixx) p^2| is {off:.3f} deg at 6 s. "
            f"Threshold {LITTLE_EFFECT_DEG:g} deg.",
        )
    )
    c2 = runs["case2"]
    e2 = envelope(c2)
    c2h = run("case2", arbitrary_moment_law="constant")
    trim = {lab: (np.degrees(mean_over(o.t_s, o.yaw_rad, 5.5, 6.5)),
                  np.degrees(mean_over(o.t_s, o.yaw_rad, 9.0, 10.0)))
            for lab, o in (("q", c2), ("held", c2h))}
    osc6 = at(c2, e2, 6.0) - trim["q"][0]
    rows.append(
        Row(
            "Case 2: with the arbitrary moment the oscillation drifts off the line of flight, "
            "with little increase in coning",
            "Fig. 5d",
            f"moment proportional to q (default): mean yaw {trim['q'][0]:.2f} deg at 6 s, "
            f"{trim['q'][1]:.2f} deg at 10 s, oscillation about it {osc6:.2f} deg at 6 s; "
            f"held at 200 lb-ft (sensitivity): {trim['held'][0]:.2f} deg at 6 s, "
            f"{trim['held'][1]:.2f} deg at 10 s",
            ("matches" if trim["q"][1] > DIVERGES_FACTOR * trim["q"][0] else
             "partly (an offset, no drift)"),
            "An aerodynamic moment and the restoring moment both scale with q, so the trim "
            "M / k is constant: an offset from the line of flight, not a drift. The paper's "
            "drift appears only if the 200 lb-ft is held while k falls (then it runs away in "
            f"vacuum). Drift threshold: the trim grows x{DIVERGES_FACTOR:g} from 6 to 10 s; the "
            "axis is reconstructed (yaw).",
        )
    )
    d3 = np.abs(runs["case3"].total_angle_deg - c2.total_angle_deg)[c2.t_s <= 6.0]
    rows.append(
        Row(
            "Case 3: bent payload and arbitrary moment together: little or no effect (beyond "
            "Case 2's)",
            "Fig. 6a",
            f"largest difference from Case 2 over 0-6 s: {d3.max():.2f} deg",
            below(d3.max(), LITTLE_EFFECT_DEG),
            f"Superposition of Cases 1 and 2; the model is linear. Threshold "
            f"{LITTLE_EFFECT_DEG:g} deg.",
        )
    )
    same = bool(np.array_equal(runs["case4"].yaw_rad, normal.yaw_rad))
    c4p = run("case4", vibratory_source="printed")
    d4p = np.abs(c4p.total_angle_deg - normal.total_angle_deg)[normal.t_s <= 6.0].max()
    rows.append(
        Row(
            "Case 4: the vibratory moment of the continuous vehicle makes no noticeable difference",
            "text",
            f"modal case4 {'identical to' if same else 'differs from'} the normal flight "
            f"(the modal model has no input for the continuous-beam vibration); with the "
            f"printed f4, f5 at 188 rad/s: largest change over 0-6 s {d4p:.2f} deg",
            ("not modelled (modal); " if same else "") + below(d4p, LITTLE_EFFECT_DEG,
                                                               "matches (printed f4, f5)"),
            "The modal case4 builds exactly the normal flight's model, so it cannot test the "
            "claim (a tautology); the printed input can: at 188 rad/s, far above the pitch "
            "frequency, the oscillating part is filtered out and the 0.0015 bias shifts the "
            f"trim by 0.09 deg per axis. Threshold {LITTLE_EFFECT_DEG:g} deg.",
        )
    )
    for name, claim, band, fig in (
        ("case5", "Case 5: loose-joint vibration with the mass offset couples with the roll "
         "and the yaw angle grows to 10-15 deg as the vehicle leaves the atmosphere",
         CASE5_CONE_DEG, "Fig. 6b"),
        ("case6", "Case 6: Cases 2 and 5 combined drift off the line of flight and grow to "
         "10-15 deg", CASE5_CONE_DEG, "Fig. 6c"),
        ("case7", "Case 7: four times the loose-joint vibratory input gives the ~30 deg "
         "coning of the large-angle flights", CASE7_CONE_DEG, "Fig. 6d"),
    ):
        modal = exo(name)
        printed = exo(name, vibratory_source="printed")
        body = exo(name, vibratory_source="printed", vibratory_frame="body")
        best = max(modal.cone_deg, printed.cone_deg)
        rows.append(
            Row(
                claim,
                fig,
                f"exo cone (vacuum at {modal.t_vacuum_s:.1f} s, run to {EXO_RUN_S:g} s): modal "
                f"{modal.cone_deg:.2f} deg, printed f4, f5 {printed.cone_deg:.2f} deg, printed "
                f"in the rolling body {body.cone_deg:.2f} deg; the paper's angular-momentum "
                f"extrapolation from the 6 s state: {modal.paper_extrapolation_deg:.2f} / "
                f"{printed.paper_extrapolation_deg:.2f} deg (paper: {band[0]:g}-{band[1]:g} deg)",
                within(best, band),
                "The cone half-angle atan(I w_t / (Ixx p)) of the roll-period-mean transverse "
                "rate after the restoring and damping moments fall below 1e-4 of their burnout "
                "values (sim.coning). The decaying aerodynamic moments take the oscillation's "
                "angular momentum down adiabatically, so the cone that survives is far below "
                "the sudden-exit extrapolation from 6 s, which the paper's method is. "
                "What would be needed: a growing mechanism after exit; see the two-body rows.",
            )
        )
    f_n = oscillation_frequency_hz(normal.t_s, normal.yaw_rad, 2.0)
    f1 = runs["case8-f1"]
    f_f1 = oscillation_frequency_hz(f1.t_s, f1.yaw_rad, 2.0)
    e_f1 = envelope(f1)
    ratio = f_f1 / f_n
    amp = at(f1, e_f1, 6.0) / at(normal, e_n, 6.0) - 1
    rows.append(
        Row(
            "Case 8: 20 % less restoring moment (f1) does not increase the oscillation but "
            "lowers the frequency slightly",
            "text",
            f"frequency at 2 s {f_f1:.2f} Hz vs {f_n:.2f} Hz (ratio {ratio:.3f}; "
            f"sqrt(0.8) = 0.894); envelope at 6 s {at(f1, e_f1, 6.0):.3f} vs "
            f"{at(normal, e_n, 6.0):.3f} deg",
            within(ratio, (np.sqrt(0.8) * (1 - FREQUENCY_REL_TOL),
                           np.sqrt(0.8) * (1 + FREQUENCY_REL_TOL)), "matches (frequency)",
                   "not reproduced (frequency)")
            + (f"; amplitude +{100 * amp:.0f} %" if amp > 0.05 else "; amplitude matches"),
            "Frequency scales with sqrt(k). The slightly larger amplitude is the adiabatic "
            "(k I)^(-1/4) growth of a softer spring; the paper saw none. Thresholds: "
            f"{100 * FREQUENCY_REL_TOL:g} % on the frequency, 5 % on the amplitude.",
        )
    )
    f2 = runs["case8-f2"]
    e_f2 = envelope(f2)
    j = int(np.argmin(e_f2))
    exo_f2, exo_n = exo("case8-f2"), exo("normal")
    rows.append(
        Row(
            "Case 8: 20 % less damping (f2) makes the system diverge without any disturbing moment",
            "text",
            f"envelope minimum {e_f2[j]:.3f} deg at {f2.t_s[j]:.1f} s (normal: "
            f"{normal.t_s[i_min]:.1f} s), {e_f2[-1]:.3f} deg at 10 s (normal {e_n[-1]:.3f}); "
            f"exo cone {exo_f2.cone_deg:.2f} deg (normal {exo_n.cone_deg:.2f})",
            below(e_f2[0] * DIVERGES_FACTOR, e_f2[-1]),
            "Less damping moves the onset of growth earlier and doubles the final amplitude, "
            "but the motion stays far below its initial amplitude: with Table 1 positive "
            "(damping), 0.8 f2 still exceeds the adiabatic growth term over the window. "
            "Divergence would need f2 near zero, i.e. a destabilising part (jet damping with "
            "the other sign, or a smaller Table 1) the text does not give. Threshold: "
            f"x{DIVERGES_FACTOR:g} over the start.",
        )
    )
    return rows

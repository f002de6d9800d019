"""Rows of the rigid and elastic bodies (Fig. 7 text), the structure (continuous beam, loose
joint), the tuned sensitivity and the readings of f4, f5 and the bent payload."""

from __future__ import annotations

import dataclasses

import numpy as np

from comparison.common import (
    CASE5_CONE_DEG,
    FREQUENCY_REL_TOL,
    LITTLE_EFFECT_DEG,
    NEGLIGIBLE_DEG,
    Row,
    below,
    exo,
    run,
    within,
    yaw_trace,
)
from sim.analysis import oscillation_frequency_hz
from sim.model import Observation, build_model
from sim.profiles import Profile
from sim.scenario import Scenario, load_scenario
from sim.twobody import two_body_params
from sim.units import N_M_PER_LBF_FT
from sim.vehicle import Vehicle


def elastic_rows(runs: dict[str, Observation], vehicle: Vehicle) -> list[Row]:
    """The rigid/elastic frequency, beam and joint rows, from the 10 s `runs`."""
    rows: list[Row] = []
    normal = runs["normal"]
    f_n = oscillation_frequency_hz(normal.t_s, normal.yaw_rad, 2.0)
    p_nom = float(vehicle.roll_rate_rad_s(np.zeros(1))[0])
    rigid = runs["rigid-normal"]
    f_r = oscillation_frequency_hz(rigid.t_s, rigid.yaw_rad, 2.0)
    f1_calibrated = "CALIBRATED" in vehicle.sources["aero.restoring_lb_ft_deg"]
    rows.append(
        Row(
            "Rigid-body frequency 2.5 Hz at 2.0 s after burnout",
            "Fig. 7 text",
            f"{f_r:.3f} Hz (instantaneous, zero crossings of the yaw trace)",
            "calibrated" if f1_calibrated else within(f_r, (2.5 * (1 - FREQUENCY_REL_TOL),
                                                            2.5 * (1 + FREQUENCY_REL_TOL))),
            "The reconstructed f1(t) is scaled to give sqrt(k/I) = 2.5 Hz at 2 s (its source "
            "string in the vehicle file says CALIBRATED): not evidence. The measured frequency "
            "is a little lower: damping and the falling k.",
        )
    )
    f_full = oscillation_frequency_hz(*yaw_trace(run("normal", aeroelastic="full")), 2.0)
    d_er = np.abs(normal.total_angle_deg - rigid.total_angle_deg)[normal.t_s <= 6.0].max()
    rows.append(
        Row(
            "Elastic-body frequency 2.75 Hz at 2.0 s against the rigid 2.5 Hz",
            "Fig. 7 text",
            f"elastic (paper coupling) {f_n:.3f} Hz, rigid {f_r:.3f} Hz; with the full "
            f"aeroelastic coupling {f_full:.3f} Hz",
            within(max(f_n, f_full), (2.75 * (1 - FREQUENCY_REL_TOL),
                                      2.75 * (1 + FREQUENCY_REL_TOL))),
            "With Eqs. (5)-(6) as written the modes reach the rigid motion only through the "
            "thrust, which is zero at 2 s, so the frequency cannot change. Letting the elastic "
            "incidence load the body (aeroelastic = full) lowers it: static aeroelasticity of "
            "a stable rocket destabilises, the opposite of the paper's rise. The paper's f1 "
            "already holds the static aeroelastic deflection (AEROMOD), so 'full' counts it "
            "twice with this vehicle file.",
        )
    )
    rows.append(
        Row(
            "Rigid-body motion almost identical to the normal elastic flight",
            "Fig. 7 text",
            f"largest difference of the total angle over 0-6 s: {d_er:.3f} deg",
            below(d_er, LITTLE_EFFECT_DEG),
            "The thrust tailoff couples the modes for 0.94 s; they then ring on their own. "
            f"Threshold {LITTLE_EFFECT_DEG:g} deg.",
        )
    )
    table = vehicle.structure
    cont = vehicle.modes(None, 2).frequencies_hz
    joint_k = table.joint_stiffness_n_m_rad
    loose = vehicle.modes(joint_k, 2).frequencies_hz
    ref32 = table.reference["first_bending_hz"]
    ei_calibrated = table.ei_scale != 1.0 and abs(cont[0] / ref32 - 1) < 5e-3
    rows.append(
        Row(
            "Continuous beam: motion near 30 Hz, fundamental bending measured at 32 Hz (Witte)",
            "mechanical models",
            f"first free-free modes {cont[0]:.1f} and {cont[1]:.1f} Hz",
            "calibrated" if ei_calibrated else within(cont[0], (30.0, 32.0)),
            f"The reconstructed EI is scaled by {table.ei_scale:g} to put the first mode at "
            "32 Hz (docs/structure-notes.md): not evidence.",
        )
    )
    twelfth = vehicle.modes(joint_k / 12.0, 2).frequencies_hz[0]
    tb_nom = two_body_params(vehicle, load_scenario("case5"))
    rows.append(
        Row(
            "Loose payload joint, 1e6 lb-in/rad: primary motion about 4.3 Hz (SHOCK); measured "
            "2-32 Hz with a loose joint",
            "mechanical models",
            f"joint mode {loose[0]:.1f} Hz at 1e6 lb-in/rad (two rigid bodies on that spring: "
            f"{tb_nom.joint_frequency_rad_s / (2 * np.pi):.1f} Hz); read as 1e6 lb-in/rad per "
            f"foot of slip, 1e6/12 = 8.3e4 lb-in/rad: {twelfth:.2f} Hz; this model needs about "
            "7.6e4 lb-in/rad for 4.3 Hz",
            within(loose[0], (4.3 * 0.9, 4.3 * 1.1), "matches",
                   "not reproduced (inside the measured 2-32 Hz)"
                   if 2.0 <= loose[0] <= 32.0 else "not reproduced"),
            "Bending lowers the two-rigid-body frequency; SHOCK's model must have had more "
            "flexibility than the text states, or the spring rate is per foot (an inch/foot "
            "slip). Threshold: 4.3 Hz +- 10 %. Nothing is tuned to 4.3 Hz by default.",
        )
    )
    tuned = run("case5", joint_stiffness_scale=0.076)
    veh_nothrust = dataclasses.replace(vehicle, thrust_n=Profile.constant(0.0))
    sc_t = load_scenario("case5").with_overrides({"joint_stiffness_scale": 0.076})

    def static_deflection(veh: Vehicle, sc: Scenario) -> float:
        """Norm of the modal coordinates of the static initial state (kg^1/2 m)."""
        m = build_model(veh, sc)
        return float(np.linalg.norm(m.initial_state()[m.layout.modal]))

    q_on = static_deflection(vehicle, sc_t)
    q_off = static_deflection(veh_nothrust, sc_t)
    q_zero = static_deflection(vehicle, sc_t.with_overrides({"yaw_rad": 0.0}))
    thrust_share = abs(q_on - q_off) / q_on
    aero = thrust_share < 0.5 and q_zero < 0.5 * q_on
    rows.append(
        Row(
            "Sensitivity (tuned, not evidence): Case 5 with the joint softened to the paper's "
            "4.3 Hz, next to the 4.4 rev/s roll (whirl resonance of the mass offset)",
            "-",
            f"peak total angle {tuned.total_angle_deg.max():.2f} deg; bending rate at the "
            f"payload gyro up to {np.abs(tuned.elastic_yaw_rate_rad_s).max():.1f} rad/s; the "
            f"static joint deflection at burnout changes by {100 * thrust_share:.2g} % with the "
            f"thrust off and is {100 * q_zero / q_on:.2g} % of itself without the initial angle",
            within(tuned.total_angle_deg.max(), CASE5_CONE_DEG),
            "The payload whirls (the gyro would see it), but the rigid axes cannot follow: "
            "through Eq. (5) the whirl has no path to f1 once the thrust is gone. The large "
            "static joint deflection is "
            + ("mostly aerodynamic (the loads of the initial angle on a soft joint), not the "
               "tailoff thrust's" if aero else "not mostly aerodynamic")
            + f": {100 * thrust_share:.2g} % of it goes with the thrust, "
            f"{100 * (1 - q_zero / q_on):.3g} % with the initial angle (threshold: less than "
            "half with the thrust, more than half with the angle).",
        )
    )
    printed = run("case7", vibratory_source="printed", vibratory_coupling="as-printed",
                  rigid=True)
    d_pr = np.abs(printed.total_angle_deg - run("case3", rigid=True).total_angle_deg).max()
    body = run("case7", vibratory_source="printed", vibratory_frame="body", rigid=True)
    body_exo = exo("case7", vibratory_source="printed", vibratory_frame="body")
    body_exo_p = exo("case7", vibratory_source="printed", vibratory_frame="body",
                     roll_rate_scale=1.1)
    rows.append(
        Row(
            "f4, f5 as printed (multiplying r2, r3 in rad) are negligible (paper-model.md)",
            "Eq. (4)",
            f"Case 7 (rigid) with f4 r2 as printed differs from Case 3 by {d_pr:.1e} deg at most; "
            "with the vibration read as an angle fixed in the rolling body: peak "
            f"{body.total_angle_deg.max():.2f} deg in 10 s, exo cone {body_exo.cone_deg:.2f} deg "
            f"(x4 inputs), {body_exo_p.cone_deg:.2f} deg at +10 % roll rate",
            below(d_pr, NEGLIGIBLE_DEG, "confirmed", "not negligible"),
            "Why the default reads f4, f5 as a vibratory angle inside the restoring term "
            "(-k f4). Read in the rolling body, that angle turns at the roll rate near the "
            "whirl resonance and leaves a cone after exit: the frame is not neutral beyond "
            f"10 s. Threshold {NEGLIGIBLE_DEG:g} deg.",
        )
    )
    m_at_p = vehicle.bent_payload_mass_moment_kg_m2 * p_nom**2 / N_M_PER_LBF_FT
    rows.append(
        Row(
            "Bent payload: 0.143 in offset gives 35.5 lb and, with a 5.5 ft arm, 195 lb-ft",
            "Application",
            f"m e p^2 at p = {p_nom:.1f} rad/s gives m e l p^2 = {m_at_p:.1f} lb-ft; the model "
            "applies m e l p^2 at the instantaneous roll rate",
            within(m_at_p, (195.0 * 0.99, 195.0 * 1.01), "used (consistent)", "inconsistent"),
            "The roll rate is reconstructed from it, so not independent evidence. "
            "Threshold 1 %.",
        )
    )
    return rows

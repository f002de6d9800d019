"""Regenerate docs/paper-comparison.md and its figures: each claim of the paper against the model.

    python docs/paper_comparison.py            # write the markdown and docs/figures/*.png
    python docs/paper_comparison.py --check    # exit 1 if the markdown is out of date

Runs last 10 s: the paper's window is burnout to exit from the atmosphere (Table 1
covers 0-6 s); past 6 s the restoring and damping curves continue their exponential
decay (see the vehicle file), which is where "as the vehicle leaves the atmosphere"
is read. Nothing here tunes a parameter: the numbers are what the model gives.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import welch

from sim.analysis import mean_over, oscillation_frequency_hz, running_max
from sim.coning import ExoCone, exo_cone_of
from sim.instruments import specific_force_at
from sim.model import Observation, build_model
from sim.profiles import Profile
from sim.scenario import Scenario, load_scenario, packaged_scenario_names
from sim.sensors import Accelerometer
from sim.sensors.presets import load_preset
from sim.simulation import simulate
from sim.twobody import (
    TwoBodyRun,
    instrument_body,
    simulate_two_body,
    two_body_params,
    whirl_growth_per_s,
)
from sim.units import N_M_PER_LBF_FT
from sim.vehicle import Vehicle, load_vehicle

DOCS = Path(__file__).resolve().parent
OUT = DOCS / "paper-comparison.md"
FIGURES = DOCS / "figures"
DURATION_S = 10.0
ENVELOPE_WINDOW_S = 0.8  # two periods of the slowest pitch oscillation in the window


@dataclass(frozen=True)
class Row:
    claim: str
    where: str
    ours: str
    verdict: str
    why: str


def paper_cases() -> list[str]:
    """The packaged scenarios that are cases of the paper (not the whole-flight one)."""
    return [n for n in packaged_scenario_names() if not load_scenario(n).flight]


def run(name: str, **overrides: object) -> Observation:
    sc = load_scenario(name).with_overrides({"duration_s": DURATION_S, **overrides})
    return simulate(sc).observation


def _yaw(o: Observation) -> tuple[np.ndarray, np.ndarray]:
    return o.t_s, o.yaw_rad


def envelope(o: Observation) -> np.ndarray:
    return running_max(o.t_s, o.total_angle_deg, ENVELOPE_WINDOW_S)


def at(o: Observation, values: np.ndarray, t_s: float) -> float:
    return float(values[int(np.searchsorted(o.t_s, t_s))])


# ---------------------------------------------------------------------------------- thresholds
# Every verdict below is computed from these stated thresholds (none is typed per row).
LITTLE_EFFECT_DEG = 0.5  # "very little / no noticeable effect": a quarter of the 2.2 deg start
SLIGHT_DECAY_FACTOR = 2.0  # "damps slightly": the envelope falls by less than this factor
DIVERGES_FACTOR = 2.0  # "highly divergent" / "diverge": the envelope grows by this factor
CASE5_CONE_DEG = (10.0, 15.0)  # the paper's 10-15 deg exo cone (Cases 5 and 6)
CASE7_CONE_DEG = (25.0, 35.0)  # "about 30 deg" read as 30 +- 5 (Case 7, flight 152-45)
FREQUENCY_REL_TOL = 0.03  # a frequency "matches" within 3 %
NEGLIGIBLE_DEG = 1e-3  # "negligible": below a thousandth of a degree
STIFFENING_FACTOR = 2.0  # "greatly reduced": the cone falls by at least this factor
EXO_RUN_S = 40.0  # rigid runs for the exo cone: vacuum (1e-4 of burnout) is reached at 24.5 s
TWO_BODY_RUN_S = 60.0  # two-body runs from burnout: the whirl needs tens of seconds
LBIN = 0.11298482902761668  # N m/rad per lb-in/rad


def within(value: float, band: tuple[float, float], yes: str = "matches",
           no: str = "not reproduced") -> str:
    return yes if band[0] <= value <= band[1] else no


def below(value: float, limit: float, yes: str = "matches", no: str = "not reproduced") -> str:
    return yes if value < limit else no


def exo(name: str, **overrides: object) -> ExoCone:
    """The rigid model's exo cone for a scenario run to EXO_RUN_S."""
    sc = load_scenario(name).with_overrides({"duration_s": EXO_RUN_S, "rigid": True,
                                             **overrides})
    veh = load_vehicle(sc.vehicle)
    return exo_cone_of(simulate(sc, vehicle=veh).observation, veh.ixx_kg_m2, veh.iyy_kg_m2)


def two_body(name: str, stiffness_lb_in: float, zeta: float, roll_scale: float) -> TwoBodyRun:
    veh = load_vehicle("nitehawk9")
    k0 = veh.structure.joint_stiffness_n_m_rad
    sc = load_scenario(name).with_overrides({
        "joint_stiffness_scale": stiffness_lb_in * LBIN / k0, "joint_damping_ratio": zeta,
        "roll_rate_scale": roll_scale})
    return simulate_two_body(veh, sc, TWO_BODY_RUN_S)


def measure() -> tuple[list[Row], dict[str, Observation]]:
    runs = {n: run(n) for n in paper_cases()}
    vehicle = load_vehicle("nitehawk9")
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
    f_full = oscillation_frequency_hz(*_yaw(run("normal", aeroelastic="full")), 2.0)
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
    rows.append(instrumentation_row())
    rows.extend(two_body_rows(vehicle))
    rows.extend(trajectory_rows())
    return rows, runs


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


def case5_spectra() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Welch PSDs behind the instrumentation row (2 kHz, the paper preset's nominal rate)."""
    rate = 2000.0
    spec = load_preset("paper-1970s").accelerometer
    acc = Accelerometer(rate, band_hz=spec.band_hz, filter_order=spec.filter_order)
    out = {}
    for name in ("normal", "case5"):
        # The paper's own input (printed f4, f5 at 4.3 Hz) on the rigid body.
        sc = load_scenario(name).with_overrides(
            {"rate_hz": rate, "vibratory_source": "printed", "rigid": True})
        o = simulate(sc).observation
        keep = o.t_s > 0.5  # past the filter's and the initial transient
        truth = specific_force_at(o)[:, 1]
        measured = acc.measure(o.t_s, specific_force_at(o))[:, 1]
        out[f"{name}: yaw rate (non-rolling), (rad/s)^2/Hz"] = welch(
            o.yaw_rate_rad_s[keep], fs=rate, nperseg=4096
        )
        if name == "case5":
            out["case5: lateral specific force, true, (m/s^2)^2/Hz"] = welch(
                truth[keep], fs=rate, nperseg=4096
            )
            out["case5: paper-1970s accelerometer (noise off), (m/s^2)^2/Hz"] = welch(
                measured[keep], fs=rate, nperseg=4096
            )
        acc.reset()
    return out


def instrumentation_row() -> Row:
    sp = case5_spectra()
    f, p5 = sp["case5: yaw rate (non-rolling), (rad/s)^2/Hz"]
    _, pn = sp["normal: yaw rate (non-rolling), (rad/s)^2/Hz"]
    band = np.abs(f - 4.3) < 0.3
    _, pt = sp["case5: lateral specific force, true, (m/s^2)^2/Hz"]
    _, pm = sp["case5: paper-1970s accelerometer (noise off), (m/s^2)^2/Hz"]
    low = (f < 50.0).astype(float)
    edge = load_preset("paper-1970s").accelerometer.band_hz[0] or 0.0
    return Row(
        "The accelerometers flown in most small rockets do not measure below 50 Hz, so the "
        "low-frequency (loose-joint) vibration could not be confirmed from flight data",
        "Case 7 text",
        f"Case 5: yaw-rate PSD at 4.3 Hz {p5[band].max() / pn[band].max():.0f}x the normal "
        f"flight's (the gyro sees it); {100 * np.sum(pt * low) / np.sum(pt):.1f} % of the "
        f"true lateral specific force lies below 50 Hz, and the paper-1970s accelerometer "
        f"passes {100 * np.sqrt(np.sum(pm) / np.sum(pt)):.1e} % of its RMS (figure: "
        "case5-spectra.png)",
        "used (an input, not evidence)" if edge >= 50.0 else "not modelled",
        f"The preset's {edge:g} Hz high-pass (sim/data/sensors/paper-1970s.toml) is taken "
        "from this very sentence, so that the accelerometer misses the loose-joint vibration "
        "is an input of the model, not a finding; what the model does show is that the gyro "
        "sees it.",
    )



# --- f1 and f2 from the point-mass trajectory (issue 14) ------------------------------
# aero_source = "trajectory" against the reconstructed tables (the default, whose f1 is
# CALIBRATED to 2.5 Hz at 2 s). Thresholds: a frequency agrees within 10 %; the exit
# timing within 1 s of the 6 s window of Table 1; a magnitude within a factor of 2.
FREQ_TOL = 0.10
EXIT_TOL_S = 1.0
MAGNITUDE_FACTOR = 2.0


def trajectory_rows() -> list[Row]:
    from sim.flight_aero import derive, fly_scenario
    from sim.scenario import Scenario

    veh = load_vehicle("nitehawk9")
    sc = Scenario()
    traj = fly_scenario(veh, sc)
    a = derive(veh, traj, 20.0)
    rows: list[Row] = []
    lbft = 1.3558179483314004  # N m per lb-ft
    iyy = veh.iyy_kg_m2

    def verdict(ok: bool) -> str:
        return "agrees" if ok else "differs"

    b = traj.sample([traj.burnout_s])
    upper = [st for st in veh.raw["flight"]["stages"] if st.get("name") == "upper"]
    upper_calibrated = bool(upper) and "CALIBRATED" in str(upper[0]["thrust_lb"]["source"])
    rows.append(Row(
        "burnout near Mach 8 (C_mq given 'at Mach 8'), second-stage ignition at 12 s",
        "Application", f"Mach {b.mach[0]:.2f} at {b.alt_msl_m[0] / 1e3:.1f} km, "
        f"{b.speed_m_s[0]:.0f} m/s; ignition at 12 s (input)",
        "calibrated" if upper_calibrated else verdict(abs(b.mach[0] / 8.0 - 1) <= 0.05),
        "the upper stage's thrust level is CALIBRATED to a Mach 8 burnout "
        "(vehicle file): not evidence"))
    freqs = {}
    for src in ("paper-reconstruction", "trajectory"):
        o = run("rigid-normal", aero_source=src)
        freqs[src] = oscillation_frequency_hz(o.t_s, o.yaw_rad, 2.0, window_s=2.0)
    k2 = float(np.interp(2.0, a.tau_s, a.stiffness_n_m_rad))
    f_static = np.sqrt(k2 / iyy) / (2 * np.pi)
    rows.append(Row(
        "rigid-body frequency 2.5 Hz at 2.0 s after burnout, from the trajectory's "
        "aerodynamics without calibration", "Fig. 7 discussion",
        f"trajectory: {freqs['trajectory']:.2f} Hz (sqrt(k/I) = {f_static:.2f} Hz, k = q S d "
        f"|C_m_alpha| = {k2:.3g} N m/rad); reconstruction: {freqs['paper-reconstruction']:.2f}"
        " Hz (calibrated)", verdict(abs(freqs["trajectory"] / 2.5 - 1) <= FREQ_TOL),
        f"within {FREQ_TOL:.0%}? C_m_alpha = 24/rad (C_N_alpha 12 x 2 calibers, not "
        "calibrated) at this trajectory's q; 2.5 Hz would need a stiffness "
        f"{(2 * np.pi * 2.5) ** 2 * iyy / k2:.1f} times larger"))
    mq0 = float(a.aero_damping_n_m_s_rad[0]) / lbft
    mq6 = float(np.interp(6.0, a.tau_s, a.aero_damping_n_m_s_rad)) / lbft
    ratio_ok = max(mq0 / 892.0, 892.0 / mq0) <= MAGNITUDE_FACTOR
    rows.append(Row(
        "M_q from 892 lb-ft-s at burnout to 96 at 6 s (Eq. 7, C_mq = 600/rad)", "Table 1",
        f"{mq0:.0f} -> {mq6:.1f} lb-ft-s (ratio {mq6 / mq0:.3f}; Table 1: 0.108)",
        verdict(ratio_ok), f"magnitude within a factor {MAGNITUDE_FACTOR:g}? Eq. 7 with l = "
        "the 9 in diameter (the paper gives no l) and this trajectory's rho V; the shape is "
        "the next row"))
    k = a.stiffness_n_m_rad
    target = 96.0 / 892.0  # Table 1's fall over the paper's window
    tau_exit = float(a.tau_s[np.nonzero(k / k[0] <= target)[0][0]])
    t_q = traj.event_time("atmosphere_exit")
    q_exit = ("" if t_q is None else f"; dynamic pressure below "
              f"{traj.vehicle.atmosphere_exit_dynamic_pressure_pa:g} Pa at "
              f"{t_q - traj.burnout_s:.1f} s")
    rows.append(Row(
        "exit from the atmosphere: the window burnout to exit is the 6 s of Table 1 "
        "(restoring and damping fall to about 11 %)", "Application, Table 1",
        f"trajectory k falls to {target:.3f} of its burnout value {tau_exit:.2f} s after "
        f"burnout{q_exit}", verdict(abs(tau_exit - 6.0) <= EXIT_TOL_S),
        f"within {EXIT_TOL_S:g} s of 6 s? set by the climb rate through the air's scale "
        "height, not by any tuned number"))
    return rows

HEADER = """# The paper against the model

Generated by `python docs/paper_comparison.py` (do not edit by hand; `--check` tells
whether this file is current). Paper: *Dynamics of Sounding Rockets at Burnout*
(Nitehawk 9 second stage). Runs: the packaged scenarios, 10 s at 1 kHz: the elastic
vehicle (two bending modes per plane, Eqs. (5)-(6) as the paper writes them) except the
rigid-* scenarios; Cases 4-7 take their vibration from the modal model (the paper's
printed f4, f5 are shown beside them). Past 6 s the Table 1 and f1 curves continue
their exponential decay. Exo-atmospheric cones (sim.coning): rigid runs to 40 s, past
the time (24.5 s) at which restoring and damping fall below 1e-4 of their burnout
values. The last rows run the two-body joint model (sim.twobody) for 60 s.

Forcing laws (issue 13): the bent payload's moment is m e l p^2 at the instantaneous
roll rate (its 195 lb-ft at 27.7 rad/s); the arbitrary moment is aerodynamic, 200
lb-ft at burnout times q(t)/q(0); both earlier constant readings are kept as labelled
sensitivities. Verdicts are computed in docs/paper_comparison.py from the thresholds
stated there (and in each row's "why"). The fleet fraction beyond +-5 deg (the paper's
25 %) belongs to `burnout sweep`, which can take the same exo cone from
`sim.coning.exo_cone`; it is not computed here.

Verdicts: **matches** (the model gives what the paper says), **partly**, **not
reproduced** (with the reason), **calibrated** (a reconstructed parameter was chosen
to give this number, so it is not evidence), **used** (an input, not a result), **not
yet modelled**.

Readings of the paper's ambiguities that every number below depends on (each is in
the vehicle file's `source` strings):
- Table 1 (labelled lb-ft) is the coefficient of r' in Eq. (4), lb-ft per rad/s.
- f1(t) is reconstructed: shaped like Table 1, scaled to 2.5 Hz at 2 s.
- "w = 188 rad/sec or 27 Hz": 188 rad/s (30 Hz) for the continuous beam (Case 4),
  27 rad/s (4.3 Hz) for the loose joint (Cases 5-7).
- f4, f5 act as a vibratory angle in the restoring term, M = -k f4 (as printed they
  are negligible: see the last rows).
- The elastic model's aerodynamic loads follow the rigid angle (Eq. 6 as written), on two
  load stations (nose and fins); the modes start in static equilibrium under the burnout
  loads, so the thrust tailoff releases them. The structural table is reconstructed and
  calibrated to 32 Hz (docs/structure-notes.md).
- The arbitrary moment acts about the non-rolling yaw axis; the roll rate is 27.7 rad/s
  (the rate at which the bent payload's 35.5 lb is centrifugal).

"""


def render(rows: list[Row]) -> str:
    lines = [
        HEADER,
        "| # | claim (paper) | where | the model gives | verdict | why |",
        "|---|---|---|---|---|---|",
    ]
    for i, r in enumerate(rows, 1):
        cells = [str(i), r.claim, r.where, r.ours, f"**{r.verdict}**", r.why]
        lines.append("| " + " | ".join(c.replace("|", "/") for c in cells) + " |")
    lines.append("")
    lines.append("## Figures")
    lines.append("")
    lines.append(
        "Yaw angle and total angle against time for each scenario, as in the "
        "paper's Figs. 5-7 (`docs/figures/`)."
    )
    lines.append("")
    for name in paper_cases():
        lines.append(f"- `{name}`: ![{name}](figures/{name}.png)")
    lines.append(
        "- Case 5 spectra (instrumentation row): ![case5 spectra](figures/case5-spectra.png)"
    )
    lines.append("")
    return "\n".join(lines)


def write_figures(runs: dict[str, Observation]) -> None:
    from replay.figures import spectrum_figure, yaw_trace_figure
    from telemetry.trace import Trace

    FIGURES.mkdir(exist_ok=True)
    spectrum_figure(
        case5_spectra(),
        FIGURES / "case5-spectra.png",
        "Case 5: the vibration is in the gyro's band, not the accelerometer's",
        marks_hz=(4.3, 50.0),
    )
    for name, o in runs.items():
        sc = load_scenario(name)
        yaw_trace_figure(
            {name: Trace.from_columns(o.columns())},
            FIGURES / f"{name}.png",
            f"{name} ({sc.figure}): {sc.description}"[:90],
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the markdown is stale")
    args = ap.parse_args(argv)
    rows, runs = measure()
    text = render(rows)
    if args.check:
        current = OUT.read_text(encoding="utf-8") if OUT.exists() else ""
        if current != text:
            print(f"{OUT} is out of date: run python docs/paper_comparison.py", file=sys.stderr)
            return 1
        return 0
    OUT.write_text(text, encoding="utf-8")
    write_figures(runs)
    print(f"wrote {OUT} and {len(runs)} figures")
    return 0


if __name__ == "__main__":
    sys.exit(main())

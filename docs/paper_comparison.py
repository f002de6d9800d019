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
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.signal import welch

from sim.analysis import mean_over, oscillation_frequency_hz, running_max
from sim.instruments import specific_force_at
from sim.model import Observation
from sim.scenario import load_scenario, packaged_scenario_names
from sim.sensors import Accelerometer
from sim.sensors.presets import load_preset
from sim.simulation import simulate
from sim.vehicle import load_vehicle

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


def measure() -> tuple[list[Row], dict[str, Observation]]:
    runs = {n: run(n) for n in paper_cases()}
    rows: list[Row] = []
    normal = runs["normal"]
    e_n = envelope(normal)
    i_min = int(np.argmin(e_n))
    rows.append(
        Row(
            "Normal flight: slight oscillation at burnout; it damps slightly, then diverges "
            "slightly as the vehicle leaves the atmosphere",
            "Fig. 5a",
            f"total-angle envelope {e_n[0]:.2f} deg at 0 s, minimum {e_n[i_min]:.3f} deg at "
            f"{normal.t_s[i_min]:.1f} s, {e_n[-1]:.3f} deg at 10 s",
            "partly",
            "The shape is there (decay, then growth once the falling stiffness outpaces the "
            "damping, (1/4)|k'/k| > c/2I), but the decay is not slight: a factor "
            f"{e_n[0] / e_n[i_min]:.0f}. Table 1 read as lb-ft per rad/s gives a damping ratio of "
            "4-6 %, i.e. strong decay over the 15 cycles of the window.",
        )
    )
    lock = runs["lock-in"]
    e_l = envelope(lock)
    rows.append(
        Row(
            "Roll-pitch lock-in: highly divergent when the roll rate coincides with the pitch "
            "frequency (bent payload moment as the disturbance)",
            "Fig. 5b",
            f"envelope {at(lock, e_l, 2.0):.2f} deg at 2 s, {at(lock, e_l, 6.0):.2f} deg at 6 s, "
            f"{e_l[-1]:.1f} deg at 10 s",
            "matches",
            "Resonant forcing of the body-fixed moment, steady amplitude M / (c p), grows as "
            "the damping falls. The roll rate is prescribed at the pitch frequency: the paper "
            "has no roll equation, so the lock-in itself is an input, not a result.",
        )
    )
    d1 = np.abs(runs["case1"].total_angle_deg - normal.total_angle_deg)[normal.t_s <= 6.0]
    rows.append(
        Row(
            "Case 1: the bent payload has very little effect on the motion",
            "Fig. 5c",
            f"largest change of the total angle over 0-6 s: {d1.max():.2f} deg "
            f"(normal flight starts at {e_n[0]:.2f} deg)",
            "matches",
            "The body-fixed 195 lb-ft moment at 27.7 rad/s is far from resonance: "
            "M / |k - (I - Ixx) p^2| is about 0.06 deg.",
        )
    )
    c2 = runs["case2"]
    e2 = envelope(c2)
    trim6 = np.degrees(mean_over(c2.t_s, c2.yaw_rad, 5.5, 6.5))
    rows.append(
        Row(
            "Case 2: with the arbitrary moment the oscillation drifts off the line of flight, "
            "with little increase in coning",
            "Fig. 5d",
            f"mean yaw {trim6:.2f} deg at 6 s, {np.degrees(c2.yaw_rad[-1]):.2f} deg at 10 s; "
            f"oscillation about it {at(c2, e2, 6.0) - trim6:.2f} deg at 6 s",
            "matches",
            "Quasi-static trim M / k(t) growing as k falls (the axis is reconstructed: yaw).",
        )
    )
    d3 = np.abs(runs["case3"].total_angle_deg - c2.total_angle_deg)[c2.t_s <= 6.0]
    rows.append(
        Row(
            "Case 3: bent payload and arbitrary moment together: little or no effect (beyond "
            "Case 2's)",
            "Fig. 6a",
            f"largest difference from Case 2 over 0-6 s: {d3.max():.2f} deg",
            "matches",
            "Superposition of Cases 1 and 2; the model is linear.",
        )
    )
    d4 = np.abs(runs["case4"].total_angle_deg - normal.total_angle_deg)[normal.t_s <= 6.0]
    rows.append(
        Row(
            "Case 4: the vibratory moment of the continuous vehicle makes no noticeable difference",
            "text",
            f"largest change over 0-6 s: {d4.max():.2f} deg",
            "matches",
            "At 188 rad/s, far above the pitch frequency, the oscillating part is filtered "
            "out; the 0.0015 bias shifts the trim by 0.09 deg per axis.",
        )
    )
    for name, claim, target in (
        (
            "case5",
            "Case 5: loose-joint vibration with the mass offset couples with the roll "
            "and the yaw angle grows to 10-15 deg as the vehicle leaves the atmosphere",
            "10-15 deg",
        ),
        (
            "case6",
            "Case 6: Cases 2 and 5 combined drift off the line of flight and grow to 10-15 deg",
            "10-15 deg",
        ),
        (
            "case7",
            "Case 7: four times the loose-joint vibratory input gives the ~30 deg "
            "coning of the large-angle flights",
            "~30 deg",
        ),
    ):
        o = runs[name]
        pr = run(name, vibratory_source="printed")
        rows.append(
            Row(
                claim,
                {"case5": "Fig. 6b", "case6": "Fig. 6c", "case7": "Fig. 6d"}[name],
                f"modal model (default): peak total angle {o.total_angle_deg.max():.2f} deg, "
                f"{o.total_angle_deg[-1]:.2f} deg at 10 s; printed f4, f5: peak "
                f"{pr.total_angle_deg.max():.2f} deg, {pr.total_angle_deg[-1]:.2f} deg at 10 s "
                f"(paper: {target})",
                "not reproduced",
                "Modal model: Eq. (5) couples the modes to f1 through the thrust alone, which "
                "is gone after 0.94 s, so no later growth can come from the modes; the loose "
                "joint is a 14.2 Hz mode here, not 4.3 Hz. Printed f4, f5: a forced "
                "vibration of a stable, damped linear system stays of the order of the forcing "
                "angle (0.3-1.1 deg). The large angles (Cases 6-7) are the arbitrary moment's "
                "trim as k falls, not coning.",
            )
        )
    f_n = oscillation_frequency_hz(normal.t_s, normal.yaw_rad, 2.0)
    f1 = runs["case8-f1"]
    f_f1 = oscillation_frequency_hz(f1.t_s, f1.yaw_rad, 2.0)
    e_f1 = envelope(f1)
    rows.append(
        Row(
            "Case 8: 20 % less restoring moment (f1) does not increase the oscillation but "
            "lowers the frequency slightly",
            "text",
            f"frequency at 2 s {f_f1:.2f} Hz vs {f_n:.2f} Hz (ratio {f_f1 / f_n:.3f}; "
            f"sqrt(0.8) = 0.894); envelope at 6 s {at(f1, e_f1, 6.0):.3f} vs "
            f"{at(normal, e_n, 6.0):.3f} deg",
            "matches (frequency); amplitude +"
            f"{100 * (at(f1, e_f1, 6.0) / at(normal, e_n, 6.0) - 1):.0f} %",
            "Frequency scales with sqrt(k). The slightly larger amplitude is the adiabatic "
            "(k I)^(-1/4) growth of a softer spring; the paper saw none.",
        )
    )
    f2 = runs["case8-f2"]
    e_f2 = envelope(f2)
    j = int(np.argmin(e_f2))
    rows.append(
        Row(
            "Case 8: 20 % less damping (f2) makes the system diverge without any disturbing moment",
            "text",
            f"envelope minimum {e_f2[j]:.3f} deg at {f2.t_s[j]:.1f} s (normal: "
            f"{normal.t_s[i_min]:.1f} s), {e_f2[-1]:.3f} deg at 10 s (normal {e_n[-1]:.3f})",
            "not reproduced",
            "Less damping moves the onset of growth earlier and doubles the final amplitude, "
            "but the motion stays far below its initial amplitude: with Table 1 positive "
            "(damping), 0.8 f2 still exceeds the adiabatic growth term over the window. "
            "Divergence would need f2 near zero, i.e. a destabilising part (jet damping with "
            "the other sign, or a smaller Table 1) the text does not give.",
        )
    )
    rigid = runs["rigid-normal"]
    f_r = oscillation_frequency_hz(rigid.t_s, rigid.yaw_rad, 2.0)
    rows.append(
        Row(
            "Rigid-body frequency 2.5 Hz at 2.0 s after burnout",
            "Fig. 7 text",
            f"{f_r:.3f} Hz (instantaneous, zero crossings of the yaw trace)",
            "calibrated",
            "The reconstructed f1(t) is scaled to give sqrt(k/I) = 2.5 Hz at 2 s: not "
            "evidence. The measured frequency is a little lower: damping and the falling k.",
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
            "not reproduced",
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
            "matches",
            "The thrust tailoff couples the modes for 0.94 s; they then ring on their own.",
        )
    )
    table = load_vehicle("nitehawk9")
    cont = table.modes(None, 2).frequencies_hz
    joint_k = table.structure.joint_stiffness_n_m_rad
    loose = table.modes(joint_k, 2).frequencies_hz
    rows.append(
        Row(
            "Continuous beam: motion near 30 Hz, fundamental bending measured at 32 Hz (Witte)",
            "mechanical models",
            f"first free-free modes {cont[0]:.1f} and {cont[1]:.1f} Hz",
            "calibrated",
            "The reconstructed EI is scaled to 32 Hz (docs/structure-notes.md): not evidence.",
        )
    )
    rows.append(
        Row(
            "Loose payload joint, 1e6 lb-in/rad: primary motion about 4.3 Hz (SHOCK); measured "
            "2-32 Hz with a loose joint",
            "mechanical models",
            f"joint mode {loose[0]:.1f} Hz at 1e6 lb-in/rad; this model needs about 7.6e4 "
            "lb-in/rad for 4.3 Hz",
            "not reproduced (inside the measured 2-32 Hz)",
            "Two rigid bodies on that spring give 15.7 Hz and bending lowers it to 14.2 Hz; "
            "SHOCK's model must have had more flexibility than the text states. Nothing is "
            "tuned to 4.3 Hz by default.",
        )
    )
    tuned = run("case5", joint_stiffness_scale=0.076)
    rows.append(
        Row(
            "Sensitivity (tuned, not evidence): Case 5 with the joint softened to the paper's "
            "4.3 Hz, next to the 4.4 rev/s roll (whirl resonance of the mass offset)",
            "-",
            f"peak total angle {tuned.total_angle_deg.max():.2f} deg; bending rate at the "
            f"payload gyro up to {np.abs(tuned.elastic_yaw_rate_rad_s).max():.1f} rad/s",
            "not reproduced",
            "The payload whirls (the gyro would see it), but the rigid axes cannot follow: "
            "through Eq. (5) the whirl has no path to f1 once the thrust is gone, and the "
            "linear model's static deflection under the tailoff thrust is beyond small angles.",
        )
    )
    vehicle = load_vehicle("nitehawk9")
    printed = run("case7", vibratory_source="printed", vibratory_coupling="as-printed",
                  rigid=True)
    d_pr = np.abs(printed.total_angle_deg - run("case3", rigid=True).total_angle_deg).max()
    body = run("case7", vibratory_source="printed", vibratory_frame="body", rigid=True)
    rows.append(
        Row(
            "f4, f5 as printed (multiplying r2, r3 in rad) are negligible (paper-model.md)",
            "Eq. (4)",
            f"Case 7 (rigid) with f4 r2 as printed differs from Case 3 by {d_pr:.1e} deg at most; "
            "with the vibration fixed in the rolling body, peak "
            f"{body.total_angle_deg.max():.2f} deg",
            "confirmed",
            "Why the default reads f4, f5 as a vibratory angle inside the restoring term "
            "(-k f4); neither reading of the frame makes it grow.",
        )
    )
    p = float(vehicle.roll_rate_rad_s(np.array([0.0]))[0])
    rows.append(
        Row(
            "Bent payload: 0.143 in offset gives 35.5 lb and, with a 5.5 ft arm, 195 lb-ft",
            "Application",
            f"35.5 lb = m e p^2 at p = {p:.1f} rad/s; 35.5 lb x 5.5 ft = 195.3 lb-ft",
            "used",
            "Consistent; the roll rate is reconstructed from it, so not independent evidence.",
        )
    )
    rows.append(instrumentation_row())
    rows.extend(trajectory_rows())
    return rows, runs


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
    below = (f < 50.0).astype(float)
    return Row(
        "The accelerometers flown in most small rockets do not measure below 50 Hz, so the "
        "low-frequency (loose-joint) vibration could not be confirmed from flight data",
        "Case 7 text",
        f"Case 5: yaw-rate PSD at 4.3 Hz {p5[band].max() / pn[band].max():.0f}x the normal "
        f"flight's (the gyro sees it); {100 * np.sum(pt * below) / np.sum(pt):.1f} % of the "
        f"true lateral specific force lies below 50 Hz, and the paper-1970s accelerometer "
        f"passes {100 * np.sqrt(np.sum(pm) / np.sum(pt)):.1e} % of its RMS (figure: "
        "case5-spectra.png)",
        "matches",
        "The preset's 10th-order 50 Hz high-pass (sim/data/sensors/paper-1970s.toml) is a "
        "real filter; the rigid motion has nothing above 50 Hz for it to pass.",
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
    rows.append(Row(
        "burnout near Mach 8 (C_mq given 'at Mach 8'), second-stage ignition at 12 s",
        "Application", f"Mach {b.mach[0]:.2f} at {b.alt_msl_m[0] / 1e3:.1f} km, "
        f"{b.speed_m_s[0]:.0f} m/s; ignition at 12 s (input)",
        "calibrated", "the upper stage's thrust level is CALIBRATED to a Mach 8 burnout "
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
their exponential decay.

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

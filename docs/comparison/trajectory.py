"""Rows of f1 and f2 from the point-mass trajectory (issue 14) against the paper."""

from __future__ import annotations

import numpy as np

from comparison.common import Row, run
from sim.analysis import oscillation_frequency_hz
from sim.scenario import Scenario
from sim.vehicle import load_vehicle

# --- f1 and f2 from the point-mass trajectory (issue 14) ------------------------------
# aero_source = "trajectory" against the reconstructed tables (the default, whose f1 is
# CALIBRATED to 2.5 Hz at 2 s). Thresholds: a frequency agrees within 10 %; the exit
# timing within 1 s of the 6 s window of Table 1; a magnitude within a factor of 2.
FREQ_TOL = 0.10
EXIT_TOL_S = 1.0
MAGNITUDE_FACTOR = 2.0


def trajectory_rows() -> list[Row]:
    from sim.flight_aero import derive, fly_scenario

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

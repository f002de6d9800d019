"""`burnout simulate flight`: the whole flight from the pad, with the trajectory columns."""

from __future__ import annotations

import numpy as np

from burnout.cli import main
from sim.trajectory import FlightPhase
from sim.units import G0_M_S2
from telemetry.npz_log import read_npz


def test_whole_flight_simulate_writes_trajectory_columns(tmp_path, capsys):
    out = tmp_path / "flight.npz"
    assert main(["simulate", "flight", "--duration", "60", "--rate", "50",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "flight events: liftoff 2.00 s, burnout 21.60 s" in text
    tr = read_npz(out)
    cols = {"t_s": tr.t_s, **tr.channels}
    assert {"flight_phase", "lat_deg", "lon_deg", "alt_msl_m", "mach", "dynamic_pressure_pa",
            "specific_force_x_m_s2", "yaw_rad"} <= set(cols)
    t = cols["t_s"]
    assert t[0] >= 0.0 and t[-1] <= 60.0 and np.allclose(np.diff(t), 0.02)
    ph = cols["flight_phase"].astype(int)
    assert np.all(np.diff(ph) >= 0)  # phases only move forward in this window
    assert set(ph) == {FlightPhase.PAD, FlightPhase.FIRST_STAGE_BOOST, FlightPhase.COAST,
                       FlightPhase.SECOND_STAGE_BOOST, FlightPhase.BURNOUT,
                       FlightPhase.EXO_COAST}
    pad = ph == FlightPhase.PAD
    # The accelerometer sees the pad (1 g along an 85 deg rail), the boost, the coast.
    on_pad = cols["specific_force_x_m_s2"][pad]
    assert np.all(np.abs(on_pad - G0_M_S2 * np.sin(np.radians(85.0))) < 0.05)
    boost = ph == FlightPhase.FIRST_STAGE_BOOST
    assert cols["specific_force_x_m_s2"][boost].max() > 20 * G0_M_S2
    assert cols["specific_force_x_m_s2"][ph == FlightPhase.COAST].max() < 0.0
    # The site and the climb: Wallops, up to tens of km.
    assert abs(cols["lat_deg"][0] - 37.8402) < 1e-6 and cols["alt_msl_m"].max() > 50e3
    # The attitude model runs from burnout: before it the angles are zero.
    before = t < 21.6 - 1e-9
    assert np.all(cols["yaw_rad"][before] == 0.0) and np.any(cols["yaw_rad"][~before] != 0.0)


def test_paper_window_is_the_burnout_window_of_the_flight():
    """The flight's attitude from burnout on is the paper's model run on its own over the
    same 6 s (same trajectory-derived f1, f2, same initial state and roll angle), to
    rounding: the whole flight only adds what comes before and after."""
    from sim.flight import simulate_flight
    from sim.scenario import load_scenario
    from sim.simulation import simulate
    from sim.vehicle import load_vehicle

    veh = load_vehicle("nitehawk9")
    flight = load_scenario("flight").with_overrides({"rate_hz": 1000.0, "duration_s": 28.0})
    run = simulate_flight(flight, veh)
    o = run.observation
    i_b = int(np.argmin(np.abs(o.t_s - run.burnout_s)))
    assert abs(o.t_s[i_b] - run.burnout_s) < 1e-9
    alone = load_scenario("rigid-normal").with_overrides({
        "aero_source": "trajectory", "duration_s": 6.0,
        "roll_angle_rad": float(o.roll_angle_rad[i_b])})
    ref = simulate(alone, vehicle=veh).observation
    n = ref.t_s.size
    assert np.max(np.abs(o.yaw_rad[i_b:i_b + n] - ref.yaw_rad)) < 1e-10
    assert np.max(np.abs(o.pitch_rate_rad_s[i_b:i_b + n] - ref.pitch_rate_rad_s)) < 1e-9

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

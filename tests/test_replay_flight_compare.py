"""Replay against a whole-flight simulation (issue 14 item 5): the recorded altitude, speed
and acceleration beside the simulated ones, aligned on the same events, with the
flight's metrics.

The recording is an Altus Metrum export (the reader's layout, with the export's
``height`` and ``speed`` columns) written from a *different* known flight: the packaged
flight with 90 % thrust, on a flight-computer clock 14.25 s ahead. The expected errors
come from the two trajectories' own events (sim.trajectory's apogee event, the climb
rate), not from the replay code. The real CATS log has no altitude or speed: its
acceleration is compared and the metrics say what is missing.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest
from helpers.replay_files import CATS_ABSENT, CATS_LOG
from test_replay_overlay import _rrd_counts

from burnout.cli import main
from sim.flight import FlightSolution, simulate_flight
from sim.scenario import load_scenario
from sim.trajectory import FlightPhase
from sim.vehicle import load_vehicle

CLOCK_AHEAD_S = 14.25
RATE_HZ = 50.0


def _fly(**overrides) -> FlightSolution:
    sc = load_scenario("flight").with_overrides(overrides)
    return simulate_flight(sc, load_vehicle(sc.vehicle))


def _state(phase: int) -> str:
    if phase == FlightPhase.PAD:
        return "pad"
    if phase < FlightPhase.BURNOUT:
        return "boost"
    return "coast" if phase < FlightPhase.DESCENT else "drogue"


def _write_altus(run: FlightSolution, path: Path) -> None:
    """The Altus export's columns from a flight's truth (gyro deg/s, accel m/s^2)."""
    o, tk = run.observation, run.track
    site = run.trajectory.conditions.site.altitude_m
    cols = ["version", "serial", "flight", "call", "time", "state", "state_name",
            "acceleration", "accel_x", "accel_y", "accel_z", "gyro_roll", "gyro_pitch",
            "gyro_yaw", "height", "speed", "comment"]
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["#" + cols[0], *cols[1:]])
        for i in range(len(tk)):
            ph = int(tk.phase[i])
            w.writerow([1, 0, 1, "SYNTHETIC", f"{o.t_s[i] + CLOCK_AHEAD_S:.4f}", ph, _state(ph),
                        f"{o.specific_force_x_m_s2[i]:.3f}", f"{o.specific_force_x_m_s2[i]:.3f}",
                        f"{o.specific_force_y_m_s2[i]:.3f}", f"{o.specific_force_z_m_s2[i]:.3f}",
                        *(f"{math.degrees(getattr(o, f'body_rate_{a}_rad_s')[i]):.4f}"
                          for a in "xyz"),
                        f"{tk.alt_msl_m[i] - site:.3f}", f"{tk.vel_up_m_s[i]:.3f}", "synthetic"])


def _apogee(run: FlightSolution) -> tuple[float, float]:
    """(height above the pad m, run time s) of the trajectory's apogee event."""
    tr = run.trajectory
    t = tr.event_time("apogee")
    return float(tr.sample([t]).alt_msl_m[0] - tr.conditions.site.altitude_m), float(t)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    run = _fly(thrust_scale=0.9, rate_hz=RATE_HZ, duration_s=420.0)
    path = tmp_path_factory.mktemp("altus") / "flight_altus.csv"
    _write_altus(run, path)
    return run, path


@pytest.mark.slow
def test_altus_flight_against_the_simulated_flight(recorded, tmp_path, env, capsys):
    rec_run, path = recorded
    rrd, js = tmp_path / "o.rrd", tmp_path / "m.json"
    assert main(["replay", str(path), "--scenario", "flight", "--align", "event",
                 "--rrd", str(rrd), "--json", str(js)]) == 0
    out = capsys.readouterr().out
    assert "apogee above the pad" in out
    m = json.loads(js.read_text())
    # Event alignment undoes the flight computer's clock (burnout at the same run time).
    assert abs(m["alignment"]["offset_s"] + CLOCK_AHEAD_S) <= 1.0 / RATE_HZ + 1e-6
    sim_run = _fly()
    (h_rec, t_rec), (h_sim, t_sim) = _apogee(rec_run), _apogee(sim_run)
    f = m["flight"]
    assert f["recorded_has"] == ["altitude", "speed", "accel"]
    # Sampled maxima against the events: the altitude near apogee changes by g dt^2 / 8
    # over a sample (mm), the time by a sample period (plus the alignment's).
    assert abs(f["apogee_recorded_m"] - h_rec) < 1.0
    assert abs(f["apogee_simulated_m"] - h_sim) < 1.0
    assert abs(f["apogee_error_m"] - (h_rec - h_sim)) < 2.0
    assert h_sim - h_rec > 1e4  # the recorded flight had 10 % less thrust: a real error
    assert abs(f["t_apogee_error_s"] - (t_rec - t_sim)) <= 2.0 / RATE_HZ + 0.011
    v_rec = float(np.max(rec_run.track.vel_up_m_s))
    v_sim = float(np.max(sim_run.track.vel_up_m_s))
    assert abs(f["max_speed_error_m_s"] - (v_rec - v_sim)) < 0.5
    counts = _rrd_counts(rrd)
    n = len(rec_run.track)
    for q in ("altitude", "speed", "accel"):
        assert 0.99 * n <= counts[f"/flight/recorded/{q}"] <= n, q
        assert counts[f"/flight/simulated/{q}"] >= len(sim_run.track) - 1, q
    assert counts["/phases"] >= 2  # the two apogees among the phase lines


@pytest.mark.slow
def test_a_simulate_flight_output_is_the_same_simulation(recorded, tmp_path, env, capsys):
    """`--sim` of a `burnout simulate flight` output aligns on the same burnout and gives
    the same apogee error as `--scenario flight` (its trajectory columns, its burnout in
    the metadata)."""
    _, path = recorded
    npz, js = tmp_path / "flight.npz", tmp_path / "m.json"
    assert main(["simulate", "flight", "--out", str(npz)]) == 0
    assert main(["replay", str(path), "--sim", str(npz), "--align", "event",
                 "--json", str(js)]) == 0
    capsys.readouterr()
    m = json.loads(js.read_text())
    assert abs(m["alignment"]["offset_s"] + CLOCK_AHEAD_S) <= 1.0 / RATE_HZ + 1e-6
    (h_rec, _), (h_sim, _) = _apogee(recorded[0]), _apogee(_fly())
    assert abs(m["flight"]["apogee_error_m"] - (h_rec - h_sim)) < 2.0


@pytest.mark.slow
@pytest.mark.skipif(not CATS_LOG.is_file(), reason=CATS_ABSENT)
def test_real_cats_log_against_the_flight_says_what_it_lacks(tmp_path, env, capsys):
    rrd, js = tmp_path / "h.rrd", tmp_path / "h.json"
    assert main(["replay", str(CATS_LOG), "--axes", "x=-y,y=x,z=z", "--scenario", "flight",
                 "--align", "event", "--rrd", str(rrd), "--json", str(js)]) == 0
    out = capsys.readouterr().out
    assert "the recording has no altitude, speed" in out
    f = json.loads(js.read_text())["flight"]
    assert f["recorded_has"] == ["accel"]
    assert f["apogee_recorded_m"] is None and f["apogee_simulated_m"] is not None
    # The Hedy motor gives some 5 g: the recorded peak is the boost, well below the
    # simulated two-stage vehicle's.
    assert 20.0 < f["max_accel_recorded_m_s2"] < 150.0
    counts = _rrd_counts(rrd)
    assert counts["/flight/recorded/accel"] > 1000 and counts["/flight/simulated/altitude"] > 0
    assert not counts["/flight/recorded/altitude"]

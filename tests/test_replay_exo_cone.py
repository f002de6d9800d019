"""The replay metrics' exo cone (issue 13 item 1: where a recorded log reaches vacuum).

References: the torque-free symmetric spinner in closed form (Euler's equations: in the
body frame the roll rate p is constant and the transverse rate w_t turns at
lambda = p (I - Ixx) / I with constant magnitude; the cone about the angular momentum is
atan(I w_t / (Ixx p))); an accelerometer in free fall reads no specific force; the real
CATS flight log's own accelerometer, read with the csv module (independent of the
reader under test).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict

import numpy as np
import pytest
from helpers.replay_files import CATS_ABSENT, CATS_LOG

from replay.metrics import EXO_WINDOW_S, FREE_FALL_M_S2, exo_cone_reading, vehicle_of
from sim.scenario import load_scenario
from telemetry.trace import Trace

IXX, ITRANS = 2.66, 454.0  # kg m^2, the order of the paper's vehicle (I/Ixx = 171)


def _coning(t_end_s: float, p: float = 27.7, wt: float = 0.02, axial: float = 0.0,
            t0_s: float = 0.0, rate_hz: float = 200.0) -> Trace:
    t = np.arange(t0_s, t_end_s, 1.0 / rate_hz)
    lam = p * (ITRANS - IXX) / ITRANS
    rng = np.random.default_rng(3)
    ch = {"gyro_x_rad_s": np.full(t.size, p), "gyro_y_rad_s": wt * np.cos(lam * t),
          "gyro_z_rad_s": wt * np.sin(lam * t),
          "accel_x_m_s2": axial + 0.01 * rng.standard_normal(t.size),
          "accel_y_m_s2": np.zeros(t.size), "accel_z_m_s2": np.zeros(t.size)}
    return Trace(t, ch, {k: "" for k in ch}, {})


def test_torque_free_cone_is_read_from_the_gyro():
    """A torque-free coning trace in free fall past the vacuum time: reached, and the cone
    is atan(I w_t / (Ixx p)) to 1e-9 (the estimator is exact for this motion)."""
    closed = math.degrees(math.atan(ITRANS * 0.02 / (IXX * 27.7)))
    r = exo_cone_reading(_coning(40.0), _coning(40.0), vehicle=(24.5, IXX, ITRANS))
    assert r.reached
    assert r.window_s == (24.5, 24.5 + EXO_WINDOW_S)
    assert r.recorded_deg == pytest.approx(closed, rel=1e-9)
    assert r.simulated_deg == pytest.approx(closed, rel=1e-9)
    assert "free fall confirmed" in r.reason


def test_offset_moves_the_recording_onto_the_simulation_time_base():
    """A log starting 10 s before burnout (offset -10 s) that ends 33 s after its start
    ends 23 s after burnout: short of 24.5 + 5 s."""
    r = exo_cone_reading(_coning(33.0), None, offset_s=-10.0, vehicle=(24.5, IXX, ITRANS))
    assert not r.reached and "ends 23.0 s after burnout" in r.reason
    assert math.isnan(r.recorded_deg)


def test_a_log_that_is_not_in_free_fall_has_not_reached_vacuum():
    """The same gyro trace with the accelerometer reading 9.8 m/s^2 along the axis (a
    parachute, or thrust): not reached, whatever the time."""
    r = exo_cone_reading(_coning(40.0, axial=9.8), None, vehicle=(24.5, IXX, ITRANS))
    assert not r.reached and "above the 0.5 m/s^2 of free fall" in r.reason


def test_without_a_vehicle_nothing_is_claimed():
    r = exo_cone_reading(_coning(40.0), None)
    assert not r.reached and "no simulated vehicle" in r.reason


def test_simulated_vehicle_from_the_trace_metadata(nitehawk):
    """The simulated trace's scenario names the vehicle: its predicted vacuum time is
    sim.coning's (the paper's vehicle: 24.5 s, docs/paper-comparison.md rows 7-9) and
    its inertia the vehicle file's."""
    sc = load_scenario("normal")
    sim = Trace(np.arange(3.0), {}, {}, {"scenario": json.dumps(asdict(sc))})
    tv, ixx, itrans = vehicle_of(sim)  # type: ignore[misc]
    assert tv == pytest.approx(24.5, abs=0.1)
    assert (ixx, itrans) == (nitehawk.ixx_kg_m2, nitehawk.iyy_kg_m2)


@pytest.mark.skipif(not CATS_LOG.is_file(), reason=CATS_ABSENT)
def test_real_flight_log_says_whether_it_reached_vacuum():
    """The CATS log against the paper's vehicle: the replay aligns it, and the reading's
    verdict agrees with the log's own accelerometer (read here with csv) over the window
    [vacuum, vacuum + 5 s] shifted by the alignment: free fall (median |Ax| <= 0.5 m/s^2)
    means reached, anything more means not, with the figure in the reason."""
    from replay.load import load_recording, simulate_scenario
    from replay.session import compare_flight

    recorded = load_recording(str(CATS_LOG))
    simulated = simulate_scenario("normal")
    flight = compare_flight("cats", recorded, simulated, "auto")
    exo = flight.metrics.exo_cone
    assert exo["summary"] in flight.metrics.report()
    off = flight.alignment.offset_s
    tv = float(exo["vacuum_s"])  # type: ignore[arg-type]
    with CATS_LOG.open(newline="") as fh:
        rows = [r for r in csv.DictReader(fh) if r["id"] == "IMU0"]
    t = np.array([float(r["ts"]) for r in rows]) + off
    ax = np.array([float(r["Ax"]) for r in rows])
    assert t[-1] >= tv + EXO_WINDOW_S  # the log is long enough: time alone would say yes
    window = (t >= tv) & (t <= tv + EXO_WINDOW_S)
    axial = float(np.median(np.abs(ax[window])))
    assert exo["reached"] == (axial <= FREE_FALL_M_S2)
    if not exo["reached"]:
        assert f"axial specific force {axial:.2f} m/s^2" in str(exo["reason"])

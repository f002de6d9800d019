"""Per-run metrics (sweep.metrics) against signals whose answers are known in closed form.

Two oracles, neither a restatement of the metrics' code:
- synthetic coning signals through `metrics_from_angles`: an exponentially growing cone
  a(t) = a0 exp(sigma t) turning at f Hz (peak, exit, the 5 deg crossing
  t* = ln(5 / a0) / sigma, the frequency f), and a Gaussian pulse (peak and its time);
- the rigid equations with constant coefficients and no roll, where the yaw angle is a
  damped oscillator with the textbook solution y0 exp(-zeta w t) (cos wd t +
  zeta w / wd sin wd t), through `run_metrics` of an integrated run.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import constant_vehicle, quiet

from sim.integrate import integrate
from sim.model import build_model
from sweep.metrics import SPEC_LIMIT_DEG, metrics_from_angles, run_metrics

RATE_HZ = 200.0


def test_growing_cone_metrics_match_the_closed_form():
    """a(t) = 1.5 exp(0.4 t) deg coning at 2.5 Hz over 6 s: peak and exit a(6) = 16.5 deg
    at 6 s; 5 deg first exceeded at ln(5/1.5)/0.4 = 3.0099 s. The linear interpolation
    between 5 ms samples of an exponential errs by at most sigma dt^2 / 8 = 1.25e-6 s
    (a''/a' = sigma), tolerance 2e-6 s. The yaw frequency read at 2 s is 2.5 Hz: the
    zero crossings of a(t) sin(2 pi f t) are those of the sine, shifted only by the
    estimator's removal of the window's mean and its linear interpolation of each
    crossing (9e-5 Hz here; tolerance 2e-3 Hz, a thousandth of f)."""
    a0, sigma, f, T = 1.5, 0.4, 2.5, 6.0
    t = np.arange(round(T * RATE_HZ) + 1) / RATE_HZ
    a_rad = np.radians(a0 * np.exp(sigma * t))
    pitch, yaw = a_rad * np.cos(2 * np.pi * f * t), a_rad * np.sin(2 * np.pi * f * t)
    [m] = metrics_from_angles(t, pitch[None], yaw[None])
    peak = a0 * math.exp(sigma * T)
    assert m.peak_angle_deg == pytest.approx(peak, rel=1e-12)
    assert m.peak_time_s == T
    assert m.exit_angle_deg == pytest.approx(peak, rel=1e-12)
    t_star = math.log(SPEC_LIMIT_DEG / a0) / sigma
    assert abs(m.exceed_time_s - t_star) < 2e-6
    assert m.yaw_frequency_hz == pytest.approx(f, abs=2e-3)


def test_pulse_peak_and_a_run_that_stays_within_spec():
    """A Gaussian pulse 3 exp(-(t - 1.234)^2 / (2 0.2^2)) deg at constant phase: peak 3 deg
    at the sample nearest 1.234 s (1.235 s), never above 5 deg (exceed time NaN); a run
    shorter than 2.5 s has no 2 s frequency reading (NaN)."""
    t = np.arange(round(2.0 * RATE_HZ) + 1) / RATE_HZ
    a = np.radians(3.0 * np.exp(-((t - 1.234) ** 2) / (2 * 0.2**2)))
    [m] = metrics_from_angles(t, (0.6 * a)[None], (0.8 * a)[None])
    assert m.peak_time_s == pytest.approx(1.235, abs=1e-12)
    assert m.peak_angle_deg == pytest.approx(3.0 * math.exp(-(0.001**2) / 0.08), rel=1e-12)
    assert math.isnan(m.exceed_time_s) and math.isnan(m.yaw_frequency_hz)
    assert m.exit_angle_deg == pytest.approx(np.degrees(a[-1]), rel=1e-12)


def test_run_metrics_of_a_damped_oscillator_match_the_textbook_solution(nitehawk):
    """Rigid, constant k and c, no roll rate, an initial yaw of 3 deg at rest: pitch stays
    zero and yaw is the damped oscillator y0 e^(-zeta w t) (cos wd t + zeta w/wd sin wd t),
    w = sqrt(k/I), zeta = c / (2 sqrt(k I)). Peak 3 deg at t = 0, exit |yaw(8 s)| (to 1e-9
    deg: the Magnus steps' error on a constant-coefficient system is rounding only), the
    yaw frequency wd / 2 pi = 1.4927 Hz to 1.5e-3 Hz, a thousandth (the zero-crossing
    estimator on 5 ms samples, three crossings in its 1 s window: 5.8e-4 Hz here)."""
    k, c, y0, T = 4.0e4, 300.0, math.radians(3.0), 8.0
    veh = constant_vehicle(nitehawk, stiffness=k, damping=c, roll_rate=0.0)
    sc = quiet(yaw_rad=y0, pitch_rad=0.0, pitch_rate_rad_s=0.0, yaw_rate_rad_s=0.0)
    m = run_metrics(integrate(build_model(veh, sc), T, RATE_HZ))
    inertia = veh.izz_kg_m2
    w = math.sqrt(k / inertia)
    zeta = c / (2 * math.sqrt(k * inertia))
    wd = w * math.sqrt(1 - zeta**2)
    yaw_T = y0 * math.exp(-zeta * w * T) * (math.cos(wd * T) + zeta * w / wd * math.sin(wd * T))
    assert m.peak_angle_deg == pytest.approx(3.0, rel=1e-12) and m.peak_time_s == 0.0
    assert abs(m.exit_angle_deg - abs(math.degrees(yaw_T))) < 1e-9
    assert m.yaw_frequency_hz == pytest.approx(wd / (2 * math.pi), abs=1.5e-3)
    assert math.isnan(m.exceed_time_s)

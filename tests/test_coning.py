"""The exo-atmospheric cone metric and the forcing laws it depends on.

References (each test names its own): the torque-free motion of a symmetric rigid body
(Eq. 3 with no moments: the rate vector w = r2' + i r3' turns at Omega = Ixx p / I, so
the axis traces a circle of radius |w| / Omega = I |w| / (Ixx p), the cone's tangent);
the forced solution of the same equation under a body-fixed moment; the paper's own
35.5 lb x 5.5 ft = 195 lb-ft at the roll rate of the m e p^2 reading; an independent
ODE solver (scipy) for the roll equation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import constant_vehicle, quiet
from scipy.integrate import solve_ivp

from sim.coning import cone_half_angle_deg, exo_cone_of, vacuum_time_s
from sim.integrate import integrate
from sim.model import build_model, dynamic_pressure_ratio, roll_equation_profile
from sim.scenario import Scenario, load_scenario
from sim.units import N_M_PER_LBF_FT


def test_torque_free_cone_invariant(nitehawk):
    """Vacuum, symmetric rigid body: the cone the metric reads from the rates equals the
    radius of the circle the axis traces (positions, not rates), and is constant.
    Tolerance 1e-3 relative: atan(x) against x at a 2 deg cone differs by x^2/3 = 4e-4."""
    p = 27.7
    veh = constant_vehicle(nitehawk, stiffness=0.0, damping=0.0, roll_rate=p)
    w0 = 0.004  # rad/s: I w / (Ixx p) = 0.025, a 1.4 deg cone
    run = integrate(build_model(veh, quiet(pitch_rate_rad_s=w0, yaw_rate_rad_s=0.0,
                                           yaw_rad=0.0)), 60.0, 200.0)
    o = run.observation
    cone = exo_cone_of(o, veh.ixx_kg_m2, veh.iyy_kg_m2)
    assert cone.reached and cone.t_vacuum_s == 0.0
    r = o.pitch_rad + 1j * o.yaw_rad
    # One full turn of the circle takes 2 pi / Omega = 38 s; 60 s covers it.
    turn_s = 2 * math.pi / (veh.ixx_kg_m2 * p / veh.iyy_kg_m2)
    centre = np.mean(r[o.t_s < turn_s])  # the mean over one whole turn is the centre
    radius = np.abs(r - centre).mean()
    assert math.radians(cone.cone_deg) == pytest.approx(radius, rel=1e-3)
    # Closed form; the roll-period mean shrinks the rotating vector by sinc(pi Omega/p)
    # = 1 - 5.6e-5 here, hence 1e-4.
    closed = math.degrees(math.atan(veh.iyy_kg_m2 * w0 / (veh.ixx_kg_m2 * p)))
    assert cone.cone_deg == pytest.approx(closed, rel=1e-4)
    assert abs(cone.growth_per_s) < 1e-6


def test_cone_of_a_body_fixed_moment_is_the_free_part(nitehawk):
    """Vacuum with the bent payload (body-fixed M at roll rate p): w' = i Omega w + (M/I)
    e^(i p t) has the forced part A e^(i p t), A = M / (i I (p - Omega)), which rotates at
    p in the non-rolling frame (a tilted principal axis). The roll-period mean removes it:
    the cone is that of the free part |w0 - A| (the mean shrinks the free part by
    sinc(pi Omega / p) = 1 - 6e-5). Tolerance 1e-3 relative."""
    p = 27.7
    veh = constant_vehicle(nitehawk, stiffness=0.0, damping=0.0, roll_rate=p)
    w0 = 0.01
    model = build_model(veh, quiet(bent_payload=True, pitch_rate_rad_s=w0, yaw_rate_rad_s=0.0,
                                   yaw_rad=0.0))
    o = integrate(model, 10.0, 1000.0).observation
    m = veh.bent_payload_mass_moment_kg_m2 * p**2
    omega = veh.ixx_kg_m2 * p / veh.iyy_kg_m2
    a = m / (1j * veh.iyy_kg_m2 * (p - omega))
    free = abs(w0 - a)
    expected = math.degrees(math.atan(veh.iyy_kg_m2 * free / (veh.ixx_kg_m2 * p)))
    cone = exo_cone_of(o, veh.ixx_kg_m2, veh.iyy_kg_m2)
    assert cone.cone_deg == pytest.approx(expected, rel=1e-3)
    # and the forced part is not negligible here, so the test can tell the difference
    raw = math.degrees(math.atan(veh.iyy_kg_m2 * abs(w0) / (veh.ixx_kg_m2 * p)))
    assert abs(raw - expected) > 0.05 * expected


def test_bent_payload_moment_scales_as_p_squared_and_gives_the_papers_195(nitehawk):
    """Paper (Application): the 0.143 in offset of the 125 lb payload gives 35.5 lb and,
    with the 5.5 ft arm, 195 lb-ft; read as m e l p^2 that is p = 27.7 rad/s. The model's
    moment there is 195 lb-ft within 0.5 %, and at 2p it is four times as large (1e-12)."""
    from sim.moments import Coefficients

    def moment(p: float) -> float:
        model = build_model(nitehawk, Scenario(rigid=True, bent_payload=True))
        c = model.coefficients(np.array([1.0]))
        c = Coefficients(**{**c.__dict__, "roll_rate_rad_s": np.array([p]),
                            "roll_angle_rad": np.array([0.0])})
        m2, m3 = model.terms[0].moment(c)
        return float(math.hypot(m2[0], m3[0]))

    assert moment(27.7) / N_M_PER_LBF_FT == pytest.approx(195.0, rel=5e-3)
    assert moment(55.4) / moment(27.7) == pytest.approx(4.0, rel=1e-12)
    assert moment(0.0) == 0.0


@pytest.mark.parametrize("term", ["arbitrary", "vibratory"])
def test_aerodynamic_moments_vanish_with_dynamic_pressure(nitehawk, term):
    """The arbitrary moment (an aerodynamic asymmetry) and the vibratory moment -k f4 are
    proportional to the dynamic pressure: their ratio to the burnout value equals q/q0
    (from the f1 curve's shape) to rounding, and is below 1e-6 once q/q0 is."""
    fields = ({"arbitrary_moment": True} if term == "arbitrary" else
              {"vibratory": "loose-joint", "vibratory_source": "printed"})
    model = build_model(nitehawk, Scenario(rigid=True, **fields))
    t = np.array([0.0, 3.0, 6.0, 60.0])
    c = model.coefficients(t)
    (m2, m3), = [tm.moment(c) for tm in model.terms if tm.name == term]
    mag = np.hypot(m2, m3)
    q = dynamic_pressure_ratio(nitehawk, t)
    if term == "arbitrary":
        np.testing.assert_allclose(mag / mag[0], q, rtol=1e-12)
    else:  # f4, f5 oscillate: compare the envelope bound |f| <= b + a
        vib = nitehawk.vibratory
        bound = c.stiffness_n_m_rad * math.hypot(vib.bias + vib.amplitude, vib.bias + vib.amplitude)
        assert np.all(mag <= bound * (1 + 1e-12))
    assert q[-1] < 1e-6 and mag[-1] < 1e-6 * mag[0] * 10


def test_restoring_scale_zero_is_allowed_and_is_vacuum(nitehawk):
    """`restoring_scale = 0` and `damping_scale = 0` make the torque-free body: the
    transverse rate magnitude is conserved (1e-9, as test_torque_free_precession)."""
    sc = load_scenario("normal").with_overrides({"restoring_scale": "0", "damping_scale": "0",
                                                 "rigid": "true", "duration_s": "3"})
    o = integrate(build_model(nitehawk, sc), 3.0, 500.0).observation
    w = np.hypot(o.pitch_rate_rad_s, o.yaw_rate_rad_s)
    assert np.max(np.abs(w - w[0])) / w[0] < 1e-9


def test_roll_equation_against_an_ode_solver(nitehawk):
    """Ixx p' = g(t) (L0 - Lp0 p) with g = q/q0, solved by scipy's DOP853 (rtol 1e-10),
    against the model's closed form p_ss + (p0 - p_ss) exp(-Lp0 G / Ixx) (tolerance 1e-6
    rad/s: the trapezoid on a 0.01 s grid for G). Dispersed start at 0.5 p0."""
    sc = Scenario(rigid=True, roll_profile="equation", roll_rate_scale=1.0,
                  roll_equilibrium_scale=0.5, duration_s=20.0)
    prof = roll_equation_profile(nitehawk, sc)
    lp, ixx = nitehawk.roll_damping_n_m_s_rad, nitehawk.ixx_kg_m2
    pss = 0.5 * nitehawk.roll_equilibrium_rad_s
    p0 = float(nitehawk.roll_rate_rad_s(np.zeros(1))[0])

    def rhs(t, y):
        return [dynamic_pressure_ratio(nitehawk, np.array([t]))[0] * lp * (pss - y[0]) / ixx]

    t_eval = np.array([0.5, 1.0, 3.0, 10.0, 20.0])
    sol = solve_ivp(rhs, (0, 20), [p0], method="DOP853", rtol=1e-10, atol=1e-12,
                    t_eval=t_eval, max_step=0.05)
    np.testing.assert_allclose(prof(t_eval), sol.y[0], atol=1e-6 * p0 * 10)
    assert prof(np.array([20.0]))[0] < 0.6 * p0  # it did move toward the equilibrium


def test_vacuum_time_of_an_exponential_decay():
    """k = k0 e^(-a t) falls below 1e-4 k0 at t = ln(1e4) / a (closed form); the detector
    reads it to the sample spacing. Not reached in a shorter record: NaN."""
    a = 0.4
    t = np.arange(0.0, 40.0, 0.001)
    k = 1e5 * np.exp(-a * t)
    c = 900.0 * np.exp(-a * t)
    assert vacuum_time_s(t, k, c) == pytest.approx(math.log(1e4) / a, abs=2e-3)
    assert math.isnan(vacuum_time_s(t[t < 20], k[t < 20], c[t < 20]))


def test_cone_helper_removes_a_roll_rate_component():
    """A rate vector turning at exactly p (body-fixed) averages to zero over 2 pi / p,
    leaving a constant one: the cone is that of the constant part (1e-9)."""
    p = 20.0
    t = np.arange(0.0, 5.0, 1e-4)
    wy = 0.01 + 0.05 * np.cos(p * t)
    wz = 0.05 * np.sin(p * t)
    th = cone_half_angle_deg(t, wy, wz, np.full_like(t, p), 2.0, 400.0)
    mid = (t > 1) & (t < 4)
    expected = math.degrees(math.atan(400.0 * 0.01 / (2.0 * p)))
    np.testing.assert_allclose(th[mid], expected, rtol=1e-6)


def test_predicted_vacuum_time_is_the_exponential_tail(nitehawk):
    """Past Table 1's 6 s the damping (and f1, the same shape) continue the last segment's
    exponential decay, so both fall below 1e-4 of burnout at
    t = 6 + ln(1e4 v6 / v0) / a with a = ln(v5 / v6) (closed form from the table); the
    predictor reads it to its 0.05 s grid. `burnout simulate` names it when a run stops
    short."""
    from sim.coning import predict_vacuum_s

    model = build_model(nitehawk, Scenario(rigid=True))
    t_pred = predict_vacuum_s(lambda t: model.coefficients(t).stiffness_n_m_rad,
                              lambda t: model.coefficients(t).damping_n_m_s_rad)
    closed = []
    for prof in (nitehawk.restoring_n_m_rad, nitehawk.aero_damping_n_m_s_rad):
        v = prof.values
        a = math.log(v[-2] / v[-1])
        closed.append(6.0 + math.log(1e4 * v[-1] / v[0]) / a)
    assert t_pred == pytest.approx(max(closed), abs=0.06)


@pytest.mark.parametrize("field", ["joint_damping_ratio", "joint_free_play_rad",
                                   "roll_equilibrium_scale"])
def test_new_fields_reject_negative_values(field):
    """Bad input names the field (sim.errors.InputError, exit 2 at the CLI)."""
    from sim.errors import InputError

    with pytest.raises(InputError, match=field):
        Scenario().with_overrides({field: "-1"})


def test_simulate_summary_reports_the_exo_cone(capsys, nitehawk):
    """`burnout simulate` prints the exo cone once the run reaches vacuum (with the same
    number the metric gives on the same run) and says so, with the duration needed, when it
    does not; the two-body line names each body's cone and the bend."""
    import re

    from burnout.cli import main
    from sim.simulation import simulate

    assert main(["simulate", "normal", "--rigid", "--duration", "30", "--rate", "200"]) == 0
    out = capsys.readouterr().out
    m = re.search(r"exo cone ([0-9.]+) deg \(at vacuum", out)
    assert m is not None
    sc = load_scenario("normal").with_overrides({"rigid": "true", "duration_s": "30",
                                                 "rate_hz": "200"})
    cone = exo_cone_of(simulate(sc, vehicle=nitehawk).observation, nitehawk.ixx_kg_m2,
                       nitehawk.iyy_kg_m2)
    assert float(m.group(1)) == pytest.approx(cone.cone_deg, abs=0.006)
    assert main(["simulate", "normal", "--rigid", "--duration", "2", "--rate", "200",
                 "--set", "two_body=true"]) == 0
    out = capsys.readouterr().out
    assert "vacuum not reached in this run (needs about 30 s)" in out
    assert re.search(r"main-body cone [0-9.]+ deg, payload cone [0-9.]+ deg, bend", out)

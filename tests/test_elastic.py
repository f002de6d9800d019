"""The modal equations (6) coupled into the motion: invariants and analytic solutions."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import constant_vehicle

from sim.analysis import oscillation_frequency_hz
from sim.elastic import modal_energy
from sim.integrate import Stepper, integrate
from sim.model import build_model
from sim.scenario import Scenario, load_scenario
from sim.simulation import simulate


def _elastic(vehicle, **fields) -> Scenario:
    return dataclasses.replace(Scenario(rigid=False), **fields)


def test_unforced_undamped_modes_keep_their_energy(nitehawk):
    """With no aerodynamic load (k = 0) and no thrust, each mode is a free undamped
    oscillator: its energy (q'^2 + w^2 q^2)/2 is conserved. The Magnus step is exact for
    constant coefficients, so at the emitter's 1 kHz (and at 100 Hz, below the second
    mode's frequency) the energy holds to 1e-9 relative over 10 s."""
    veh = constant_vehicle(nitehawk, stiffness=0.0, damping=0.0, roll_rate=27.7)
    model = build_model(veh, _elastic(veh, modal_initial="rest"))
    lay = model.layout
    x0 = model.initial_state()
    x0[lay.modal] = [0.01, 0.002, -0.01, 0.003]
    x0[lay.modal_rate] = [0.5, -2.0, 0.1, 1.0]
    w = np.tile(model.elastic.omega_rad_s, 2)
    e0 = modal_energy(w, x0[lay.modal], x0[lay.modal_rate])
    for rate in (1000.0, 100.0):
        st = Stepper(model, 1.0 / rate, state=x0.copy(), substeps=1)
        for _ in range(int(10 * rate)):
            st.advance()
        x = st.state
        e = modal_energy(w, x[lay.modal], x[lay.modal_rate])
        assert np.max(np.abs(e - e0) / e0) < 1e-9


def test_modes_start_in_static_equilibrium(nitehawk):
    """modal_initial = "static": at t = 0 the modal accelerations vanish (q'' = 0 solved
    for q), and the deflection is not zero (thrust and aerodynamic loads at burnout)."""
    model = build_model(nitehawk, load_scenario("case5"))
    x0 = model.initial_state()
    xdot = model.derivative(0.0, x0)
    lay = model.layout
    assert np.max(np.abs(x0[lay.modal])) > 1e-4
    assert np.max(np.abs(xdot[lay.modal_rate])) < 1e-9 * np.max(np.abs(model.elastic.omega_rad_s
                                                                      ** 2 * x0[lay.modal][:2]))


def test_payload_mass_offset_whirl_matches_the_jeffcott_solution(nitehawk):
    """A force F rotating at the roll rate p (the payload mass offset, m e p^2) drives a
    mode of frequency w from rest as q(t) = C [sin(p t + a) - sin a cos w t - (p/w) cos a
    sin w t], C = F phi(payload) / (w^2 - p^2) (the undamped Jeffcott rotor). No aero
    (k = 0), no thrust; only the mass offset acts. Tolerance 1e-5 relative at 1 kHz, and
    halving the step divides the error by at least 8 (the method is fourth order)."""
    p = 27.7
    veh = constant_vehicle(nitehawk, stiffness=0.0, damping=0.0, roll_rate=p)
    veh = dataclasses.replace(veh, bent_payload_moment_n_m=0.0)
    sc = _elastic(veh, bent_payload=True, modal_initial="rest", pitch_rate_rad_s=0.0,
                  yaw_rad=0.0, vibratory="loose-joint")
    model = build_model(veh, sc)
    el = model.elastic
    force = veh.payload_mass_kg * veh.bent_payload_offset_m * p * p
    lay = model.layout
    errors = []
    for substeps in (1, 2):
        run = integrate(model, 2.0, 1000.0, substeps=substeps)
        t = run.t_s
        worst = 0.0
        for k in range(el.per_plane):
            w = el.omega_rad_s[k]
            c = force * el.payload.shape[k] / (w * w - p * p)
            a = veh.bent_payload_body_angle_rad
            # y plane: F sin(p t + a); z plane: -F cos(p t + a) = F sin(p t + a - pi/2).
            for plane, a0 in ((0, a), (1, a - np.pi / 2)):
                exact = c * (np.sin(p * t + a0) - np.sin(a0) * np.cos(w * t)
                             - (p / w) * np.cos(a0) * np.sin(w * t))
                got = run.states[:, lay.modal.start + plane * el.per_plane + k]
                worst = max(worst, np.max(np.abs(got - exact)) / np.max(np.abs(exact)))
        errors.append(worst)
    assert errors[0] < 1e-5
    assert errors[1] < errors[0] / 8


def test_paper_coupling_acts_through_the_thrust_alone(nitehawk):
    """Eq. (5): the elastic motion reaches f1 through T (u_T - u'_T l1) only, so once the
    thrust has tailed off (0.94 s) the rigid rows of A have no modal entries, while during
    the tailoff they do."""
    model = build_model(nitehawk, load_scenario("case5"))
    lay = model.layout
    A, _ = model.matrices(np.array([0.3, 2.0]))
    rigid_rows = [lay.pitch_rate, lay.yaw_rate]
    assert np.max(np.abs(A[0][np.ix_(rigid_rows, range(lay.modal.start, lay.dim))])) > 0
    assert np.max(np.abs(A[1][np.ix_(rigid_rows, range(lay.modal.start, lay.dim))])) == 0


def test_elastic_and_rigid_flights_agree_as_the_paper_says(nitehawk):
    """Paper (Fig. 7): 'the rigid-body motion is almost identical to the normal elastic
    flight'. With the paper's coupling the two differ by under 0.05 deg over 6 s."""
    el = simulate("normal", vehicle=nitehawk).observation
    rigid = simulate("rigid-normal", vehicle=nitehawk).observation
    assert np.max(np.abs(el.total_angle_deg - rigid.total_angle_deg)) < 0.05


def test_full_aeroelastic_coupling_softens_the_vehicle(nitehawk):
    """Static aeroelasticity of a statically stable rocket: the nose load bends the nose to
    a larger incidence and the fin load bends the tail to a smaller one, both destabilising
    (e.g. Bisplinghoff, Ashley and Halfman, Aeroelasticity, ch. 8). With the full coupling
    the pitch frequency at 2 s falls below the rigid one; with the paper's it does not."""
    def f(**kw):
        sc = load_scenario("normal").with_overrides({"duration_s": 3.0, **kw})
        o = simulate(sc, vehicle=nitehawk).observation
        return oscillation_frequency_hz(o.t_s, o.yaw_rad, 2.0)

    rigid, paper, full = f(rigid=True), f(), f(aeroelastic="full")
    assert paper == pytest.approx(rigid, rel=0.002)
    assert full < 0.95 * rigid


def test_rigid_switches_the_modes_off(nitehawk):
    assert build_model(nitehawk, load_scenario("case5")).layout.n_modes == 4
    sc = load_scenario("case5").with_overrides({"rigid": True})
    assert build_model(nitehawk, sc).layout.n_modes == 0
    assert build_model(nitehawk, load_scenario("case5").with_overrides(
        {"n_modes": 3})).layout.n_modes == 6

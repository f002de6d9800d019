"""Physics checks of the equations of motion against analytic solutions and invariants.

References: the invariants listed in shared/notes/paper-model.md, the closed-form
solutions of the linear equations (3)-(4) with constant coefficients (derived in each
test's docstring), and an independent general-purpose solver (scipy DOP853).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import constant_vehicle, quiet
from scipy.integrate import solve_ivp

from sim.analysis import oscillation_frequency_hz, running_max
from sim.integrate import Stepper, integrate
from sim.model import build_model
from sim.profiles import Profile
from sim.scenario import load_scenario, packaged_scenario_names
from sim.simulation import simulate


def test_torque_free_precession(nitehawk):
    """f1 = f2 = 0, no moments: |transverse rate| is conserved and the rate vector
    precesses at Ixx p / Iyy in the aeroballistic frame (paper-model.md invariant;
    from Eq. 3, w = r2' + i r3' obeys w' = i (Ixx p / I) w). Tolerance 1e-9 relative:
    the Magnus step is exact for constant coefficients, so only rounding remains."""
    p = 27.7
    veh = constant_vehicle(nitehawk, stiffness=0.0, damping=0.0, roll_rate=p)
    model = build_model(veh, quiet(pitch_rate_rad_s=0.882, yaw_rate_rad_s=0.3))
    run = integrate(model, 5.0, 500.0)
    o = run.observation
    w = o.pitch_rate_rad_s + 1j * o.yaw_rate_rad_s
    mag0 = abs(w[0])
    assert np.max(np.abs(np.abs(w) - mag0)) / mag0 < 1e-9
    rate = veh.ixx_kg_m2 * p / veh.iyy_kg_m2
    expected = w[0] * np.exp(1j * rate * o.t_s)
    assert np.max(np.abs(w - expected)) / mag0 < 1e-9


def test_constant_moment_trim(nitehawk):
    """A constant moment M in the aeroballistic frame trims the angle at M / k (steady
    state of Eq. 3-4 with r' = r'' = 0, gyroscopic terms vanish). Constant k, c: after
    30 s (decay e^(-c t / 2I) below 1e-8) the angle equals M/k within 1e-6 relative."""
    k, c, m = 1.2e5, 800.0, 271.0
    veh = dataclasses.replace(
        constant_vehicle(nitehawk, stiffness=k, damping=c, roll_rate=27.7),
        arbitrary_moment_n_m=m,
        arbitrary_direction_rad=math.pi / 2,
    )
    run = integrate(build_model(veh, quiet(arbitrary_moment=True)), 30.0, 200.0)
    o = run.observation
    assert o.yaw_rad[-1] == pytest.approx(m / k, rel=1e-6)
    assert abs(o.pitch_rad[-1]) < 1e-6 * m / k


@pytest.mark.slow
@pytest.mark.parametrize("law", ["constant", "dynamic-pressure"])
def test_quasi_static_trim_follows_falling_stiffness(nitehawk, law):
    """With the real, slowly falling k(t), the moment's own response follows M(t) / k(t)
    (quasi-static trim, paper-model.md): M / k(t) for a held moment, the constant M0 / k0
    for an aerodynamic one (M and k both scale with q). The equations are linear, so Case 2
    minus the normal flight is the response to the arbitrary moment alone, from rest.
    Tolerance 2 %: the trim lags the falling stiffness by c k' / k^2 ~ 0.3 %, and the
    onset transient has decayed by e^-3 at 4 s."""
    case2 = simulate(load_scenario("case2").with_overrides({"arbitrary_moment_law": law}),
                     vehicle=nitehawk).observation
    normal = simulate(load_scenario("normal"), vehicle=nitehawk).observation
    forced = case2.yaw_rad - normal.yaw_rad
    k = nitehawk.restoring_n_m_rad
    for t0 in (4.0, 5.0, 6.0):
        i = int(case2.t_s.searchsorted(t0))
        if law == "constant":
            trim = nitehawk.arbitrary_moment_n_m / k(np.array([t0]))[0]
            assert forced[i] == pytest.approx(trim, rel=0.02)
        else:
            # The onset transient is here as large as the (constant) trim: compare the
            # mean over +-1 s, which holds about two periods of it (2 %).
            trim = nitehawk.arbitrary_moment_n_m / k(np.zeros(1))[0]
            sel = np.abs(case2.t_s - t0) <= 1.0
            assert np.mean(forced[sel]) == pytest.approx(trim, rel=0.02)


@pytest.mark.parametrize("p_kind", ["off-resonance", "resonance"])
def test_body_fixed_forced_response(nitehawk, p_kind):
    """A body-fixed moment M at roll rate p forces, in steady state, a circular motion of
    amplitude M / |k - (I - Ixx) p^2 + i c p| (w = r2 + i r3 obeys
    I w'' - i Ixx p w' + c w' + k w = M e^(i p t)). Off resonance this is the notes'
    M / |k - (I - Ixx) p^2|; at resonance it is M / (c p). Tolerance 1e-5 relative."""
    k, c, m = 1.0e5, 600.0, 264.0
    i_t = nitehawk.iyy_kg_m2 - nitehawk.ixx_kg_m2
    p = 27.7 if p_kind == "off-resonance" else math.sqrt(k / i_t)
    veh = dataclasses.replace(
        constant_vehicle(nitehawk, stiffness=k, damping=c, roll_rate=p), bent_payload_moment_n_m=m
    )
    run = integrate(build_model(veh, quiet(bent_payload=True, bent_payload_law="constant")),
                    40.0, 400.0)
    o = run.observation
    expected = m / abs(k - i_t * p * p + 1j * c * p)
    tail = o.t_s > 38.0
    amp = np.hypot(o.pitch_rad[tail], o.yaw_rad[tail])
    assert np.max(np.abs(amp - expected)) / expected < 1e-5


def _frequency_at_2s(nitehawk, **fields):
    sc = load_scenario("rigid-normal").with_overrides({"duration_s": 3.0, **fields})
    o = simulate(sc, vehicle=nitehawk).observation
    return oscillation_frequency_hz(o.t_s, o.yaw_rad, 2.0)


def test_frequency_scales_with_sqrt_restoring_scale(nitehawk):
    """Scaling f1 by s scales the pitch frequency by about sqrt(s) (paper-model.md;
    omega^2 = k/I for light damping). Tolerance 1 %: damping (zeta ~ 0.04) and the
    gyroscopic split Ixx p / 2I shift the two runs almost equally."""
    f1 = _frequency_at_2s(nitehawk)
    for s in (0.5, 0.8, 1.5):
        assert _frequency_at_2s(nitehawk, restoring_scale=s) / f1 == pytest.approx(
            math.sqrt(s), rel=0.01
        )


def test_rigid_frequency_at_two_seconds(nitehawk):
    """The measured pitch frequency at 2.0 s equals the damped oscillator's closed form
    sqrt(k/I - (c/2I)^2) / 2 pi with the vehicle's own k(2 s), c(2 s) (not the paper's
    2.5 Hz, which the f1 curve is calibrated to). Tolerance 2 %: the zero-crossing fit over
    1.5-2.5 s follows a frequency that falls with k(t), and the gyroscopic split
    Ixx p / 2I is 0.013 Hz."""
    t2 = np.array([2.0])
    k = nitehawk.restoring_n_m_rad(t2)[0]
    c = nitehawk.aero_damping_n_m_s_rad(t2)[0] + nitehawk.jet_damping_n_m_s_rad(t2)[0]
    i = nitehawk.iyy_kg_m2
    closed = math.sqrt(k / i - (c / (2 * i)) ** 2) / (2 * math.pi)
    assert _frequency_at_2s(nitehawk) == pytest.approx(closed, rel=0.02)


def _paper_rhs(vehicle, scenario):
    """Eqs. (3)-(4) written out by hand from the paper, independent of sim.model's assembly.

    I r2'' = -Ixx p r3' + 57.3 r2 f1 - r2' f2 + M2_perturbing, and the yaw row with the
    opposite gyroscopic sign; f1 and f2 from the vehicle's tables, perturbations from the
    paper's definitions (bent payload fixed in the rolling body, arbitrary moment fixed in
    the aeroballistic frame), with the forcing laws physics gives them: the bent payload's
    centrifugal m e l p^2 (payload mass, 0.143 in offset, 5.5 ft arm) and the arbitrary
    moment's 200 lb-ft times the dynamic pressure ratio q/q0 = f1(t)/f1(0).
    """
    ixx, iyy, izz = vehicle.ixx_kg_m2, vehicle.iyy_kg_m2, vehicle.izz_kg_m2

    def rhs(t, x):
        r2, r3, w2, w3 = x
        ta = np.array([t])
        k = scenario.restoring_scale * vehicle.restoring_n_m_rad(ta)[0]
        f2 = scenario.damping_scale * (
            vehicle.aero_damping_n_m_s_rad(ta)[0] + vehicle.jet_damping_n_m_s_rad(ta)[0]
        )
        p = vehicle.roll_rate_rad_s(ta)[0]
        phi = scenario.roll_angle_rad + vehicle.roll_rate_rad_s.integral(ta)[0]
        m2 = m3 = 0.0
        if scenario.bent_payload:
            a = phi + vehicle.bent_payload_body_angle_rad
            arm = vehicle.cg_from_nose_m - vehicle.payload_cg_station_m
            mb = vehicle.payload_mass_kg * vehicle.bent_payload_offset_m * arm * p * p
            m2 += mb * math.cos(a)
            m3 += mb * math.sin(a)
        if scenario.arbitrary_moment:
            q = vehicle.restoring_n_m_rad(ta)[0] / vehicle.restoring_n_m_rad(np.zeros(1))[0]
            ma = vehicle.arbitrary_moment_n_m * q
            m2 += ma * math.cos(vehicle.arbitrary_direction_rad)
            m3 += ma * math.sin(vehicle.arbitrary_direction_rad)
        a2 = (-ixx * p * w3 - k * r2 - f2 * w2 + m2) / iyy
        a3 = (ixx * p * w2 - k * r3 - f2 * w3 + m3) / izz
        return [w2, w3, a2, a3]

    return rhs


def test_model_assembly_matches_hand_written_equations(nitehawk):
    """sim.model's A(t) x + b(t) equals the paper's Eqs. (3)-(4) written out by hand, at
    random times and states, for every combination of the rigid perturbations.
    Tolerance 1e-10 relative (rounding)."""
    rng = np.random.default_rng(7)
    for bent in (False, True):
        for arb in (False, True):
            sc = quiet(
                bent_payload=bent, arbitrary_moment=arb, damping_scale=0.9, restoring_scale=1.1
            )
            model = build_model(nitehawk, sc)
            rhs = _paper_rhs(nitehawk, sc)
            for _ in range(20):
                t = float(rng.uniform(0, 8))
                x = rng.normal(size=4) * [0.05, 0.05, 1.0, 1.0]
                ours = model.derivative(t, x)
                ref = np.array(rhs(t, x))
                assert np.allclose(ours, ref, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("name", packaged_scenario_names())
@pytest.mark.slow
def test_agrees_with_solve_ivp(nitehawk, name):
    """Every packaged scenario's rigid equations: the Magnus batch path at 1 kHz against
    scipy's DOP853 (rtol 1e-11, atol 1e-13) on the same right-hand side, over 6 s.
    Tolerance 1e-7 rad on the angles (the benchmark target is 1e-6; measured ~1e-10)."""
    sc = load_scenario(name).with_overrides({"rigid": True})
    model = build_model(nitehawk, sc)
    run = integrate(model, 6.0, 1000.0)
    sol = solve_ivp(model.derivative, (0.0, 6.0), model.initial_state(), method="DOP853",
                    rtol=1e-11, atol=1e-13, t_eval=run.t_s[::10])
    assert sol.success
    diff = np.abs(sol.y[:2].T - run.states[::10, :2])
    assert diff.max() < 1e-7


@pytest.mark.parametrize("name", ["normal", "case5"])
@pytest.mark.slow
def test_elastic_agrees_with_solve_ivp(nitehawk, name):
    """The elastic model (continuous vehicle; loose joint with the mass offset), bending
    modes up to 100 Hz included: Magnus at 1 kHz against DOP853 (rtol 1e-10) over the
    first 1.5 s, which hold the thrust tailoff through which the modes act on the rigid
    body. Tolerance 1e-9 rad on the angles, 1e-6 on every state (modal coordinates in
    kg^1/2 m)."""
    model = build_model(nitehawk, load_scenario(name))
    assert model.layout.n_modes == 4
    run = integrate(model, 1.5, 1000.0)
    sol = solve_ivp(model.derivative, (0.0, 1.5), model.initial_state(), method="DOP853",
                    rtol=1e-10, atol=1e-13, t_eval=run.t_s[::10])
    assert sol.success
    assert np.abs(sol.y[:2].T - run.states[::10, :2]).max() < 1e-9
    assert np.abs(sol.y.T - run.states[::10]).max() < 1e-6


@pytest.mark.slow
def test_independent_solver_on_hand_written_equations(nitehawk):
    """End to end against the hand-written equations (not sim.model's RHS): Case 3 over 4 s
    with DOP853. Tolerance 1e-7 rad."""
    sc = load_scenario("case3").with_overrides({"rigid": True})
    run = integrate(build_model(nitehawk, sc), 4.0, 1000.0)
    sol = solve_ivp(
        _paper_rhs(nitehawk, sc),
        (0.0, 4.0),
        run.states[0],
        method="DOP853",
        rtol=1e-11,
        atol=1e-13,
        t_eval=run.t_s,
    )
    assert np.abs(sol.y[:2].T - run.states[:, :2]).max() < 1e-7


def _smooth_vehicle(nitehawk):
    """Coefficients smooth in time (one table segment each: linear stiffness, exponential
    damping), so the integrator's order is not masked by table breakpoints."""
    k = nitehawk.restoring_n_m_rad
    d = nitehawk.aero_damping_n_m_s_rad
    return dataclasses.replace(
        nitehawk,
        restoring_n_m_rad=Profile((0.0, 6.0), (k.values[0], k.values[-1]), "hold"),
        aero_damping_n_m_s_rad=Profile((0.0, 6.0), (d.values[0], d.values[-1]), "exponential"),
        jet_damping_n_m_s_rad=Profile.constant(0.0),
        roll_rate_rad_s=Profile((0.0, 6.0), (20.0, 30.0), "hold"),
    )


@pytest.mark.slow
def test_convergence_order_four(nitehawk):
    """Fourth-order Magnus (Blanes, Casas, Ros 2000): halving the step divides the global
    error by ~16. Observed order between 3.7 and 4.3 over steps of 20, 10 and 5 ms against
    a DOP853 reference (rtol 1e-13)."""
    veh = _smooth_vehicle(nitehawk)
    model = build_model(veh, quiet(bent_payload=True))
    ref = solve_ivp(
        model.derivative,
        (0.0, 4.0),
        model.initial_state(),
        method="DOP853",
        rtol=1e-13,
        atol=1e-15,
        dense_output=True,
    )
    errors = []
    for rate in (50.0, 100.0, 200.0):
        run = integrate(model, 4.0, rate, substeps=1)
        errors.append(np.abs(ref.sol(run.t_s).T - run.states).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all((orders > 3.7) & (orders < 4.3)), orders


@pytest.mark.slow
def test_stepper_equals_batch_and_retune_takes_effect(nitehawk):
    """The sample-by-sample path gives the batch path's numbers (to rounding, 1e-13),
    whatever the lookahead and with prefetch on; a retune changes every later
    sample and no earlier one, with or without prefetch."""
    model = build_model(nitehawk, load_scenario("case6"))
    run = integrate(model, 1.0, 1000.0)
    for lookahead, prefetch in ((1, False), (7, False), (32, False), (32, True), (5, True)):
        st = Stepper(model, 1e-3, lookahead=lookahead, prefetch=prefetch)
        ys = [st.advance().yaw_rad for _ in range(1000)]
        st.close()
        assert np.max(np.abs(np.array(ys) - run.observation.yaw_rad[1:])) < 1e-13
    afters = []
    for prefetch in (False, True):
        st = Stepper(model, 1e-3, prefetch=prefetch)
        before = [st.advance().yaw_rad for _ in range(500)]
        st.retune(model.retuned(damping_scale=0.5))
        afters.append(np.array([st.advance().yaw_rad for _ in range(500)]))
        st.close()
    assert np.array_equal(afters[0], afters[1])  # prefetch changes no number
    after = afters[0]
    assert np.max(np.abs(np.array(before) - run.observation.yaw_rad[1:501])) < 1e-13
    assert abs(after[0] - run.observation.yaw_rad[501]) < 1e-4  # continuous at the switch
    assert np.max(np.abs(after - run.observation.yaw_rad[501:])) > 1e-4  # and it took effect


@pytest.mark.parametrize("law", ["centrifugal", "constant"])
def test_prescribed_resonance_grows(nitehawk, law):
    """Resonance (paper Fig. 5b: 'highly divergent when the roll rate coincides with the
    pitch frequency'), prescribed: with the roll rate held at the pitch frequency the
    steady response of a body-fixed moment is M / (c p) (the closed form of
    test_body_fixed_forced_response at resonance). From 2 s to 6 s, c p falls by 10x and
    m e l p^2 / (c p) rises by 2.2x: the forced response (the run minus the same run
    without the moment: the equations are linear) must rise by more than 1.5x in both
    readings, and more with the moment held than with it falling as p^2."""
    env = {}
    sc = load_scenario("lock-in")
    base = simulate(sc.with_overrides({"bent_payload": False}), vehicle=nitehawk).observation
    for lw in ("centrifugal", "constant"):
        o = simulate(sc.with_overrides({"bent_payload_law": lw}), vehicle=nitehawk).observation
        forced = np.degrees(np.hypot(o.pitch_rad - base.pitch_rad, o.yaw_rad - base.yaw_rad))
        env[lw] = running_max(o.t_s, forced, 0.6)
        t = o.t_s
    e = env[law]
    assert e[-1] > 1.5 * e[t.searchsorted(2.0)]
    assert env["constant"][-1] > env["centrifugal"][-1]


def test_step_maps_long_after_burnout_stay_exact_and_finite():
    """Thirty minutes on, the aerodynamic coefficients have decayed by orders of magnitude
    and plain Parlett-Reinsch balancing factors reach 1e144 (they overflow soon after).
    Reference: scipy.linalg.expm of each exponent; tolerance 1e-12 (the maps are O(1))."""
    import warnings

    from scipy.linalg import expm

    from sim.integrate import expm_batch, magnus_exponents
    from sim.vehicle import load_vehicle

    sc = load_scenario("normal").with_overrides({"duration_s": 7200.0})
    m = build_model(load_vehicle("nitehawk9"), sc)
    for t0 in (1790.0, 7000.0):
        X = magnus_exponents(m, np.arange(t0, t0 + 0.016, 0.001), 0.001)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no 'invalid value in cast' from the balancing
            E = expm_batch(X)
        assert np.isfinite(E).all()
        assert np.max(np.abs(E - np.array([expm(x) for x in X]))) < 1e-12

"""The two-body model of the loose joint (sim.twobody) against closed forms and invariants.

References: the planar two-body joint frequency w_j^2 = k u^T M^-1 u (u = (1, -1), M the
tilt mass matrix; derived in TwoBodyParams.joint_frequency_rad_s); conservation of total
angular momentum (no external moment) and the energy balance dE/dt = -P_damper;
the rotor-dynamics growth rate zeta (p - w_j) of forward whirl with rotating damping
above the critical speed; the paper's mass model (255 lb, CG station 105.6 in,
I = 335 and Ixx = 1.96 slug-ft^2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.analysis import zero_crossings
from sim.scenario import Scenario
from sim.twobody import (
    TwoBodyModel,
    TwoBodyState,
    energy_sink_growth_per_s,
    integrate_two_body,
    two_body_params,
    whirl_growth_per_s,
)
from sim.units import KG_M2_PER_SLUG_FT2, KG_PER_LB, M_PER_IN


def _params(nitehawk, scale: float, zeta: float, free_play: float = 0.0):
    sc = Scenario(joint_stiffness_scale=scale, joint_damping_ratio=zeta,
                  joint_free_play_rad=free_play)
    return two_body_params(nitehawk, sc)


def _spinning(p: float, kick: float = 0.02) -> TwoBodyState:
    """Straight vehicle spinning at p about x, the payload given a small transverse rate."""
    return TwoBodyState((1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (p, 0.0, 0.0),
                        (p, kick, 0.0))


def test_mass_model_matches_the_paper(nitehawk):
    """Paper (Application): 255 lb, mass center at station 105.6 in, payload 125 lb,
    I = 335 and Ixx = 1.96 slug-ft^2. Mass and CG from the structure table: 0.5 %; I is
    calibrated (both bodies' own inertias scaled), so it must hold to rounding."""
    p = _params(nitehawk, 1.0, 0.0)
    total = p.main_mass_kg + p.payload_mass_kg
    assert total == pytest.approx(255.0 * KG_PER_LB, rel=5e-3)
    assert p.payload_mass_kg == pytest.approx(125.0 * KG_PER_LB, rel=5e-3)
    joint = nitehawk.structure.joint_station_m
    cg = (p.main_mass_kg * (joint + p.main_to_joint_m)
          + p.payload_mass_kg * (joint + p.payload_to_joint_m)) / total
    assert cg == pytest.approx(105.6 * M_PER_IN, rel=5e-3)
    assert p.transverse_kg_m2 == pytest.approx(335.0 * KG_M2_PER_SLUG_FT2, rel=1e-12)
    assert p.polar_kg_m2 == pytest.approx(1.96 * KG_M2_PER_SLUG_FT2, rel=1e-12)


def test_non_spinning_joint_frequency_is_the_closed_form(nitehawk):
    """No spin, no damping: the bend oscillates at w_j = sqrt(k u^T M^-1 u) (0.2 %, from
    the zero crossings of the relative tilt rate over 2 s at a 0.5 ms step)."""
    p = _params(nitehawk, 0.076, 0.0)
    model = TwoBodyModel(p)
    run = integrate_two_body(model, _spinning(0.0, 0.05), 2.0, 5e-4)
    wy = run.states[:, 12] - run.states[:, 9]  # payload minus main body, inertial y rate
    z = zero_crossings(run.t_s, wy)
    f = 1.0 / np.mean(np.diff(z[::2]))
    assert 2 * math.pi * f == pytest.approx(p.joint_frequency_rad_s, rel=2e-3)


def test_angular_momentum_conserved_with_damping_and_energy_falls(nitehawk):
    """Vacuum, 5 % joint damping, p = 27.7 rad/s, a bend excited: total angular momentum
    is constant to integrator precision (RK4 at 1 ms: measured 7e-9; bound 1e-7 relative),
    the mechanical energy never rises, and what it loses is the damper's integrated power
    (energy balance, 1 %)."""
    p = _params(nitehawk, 0.076, 0.05)
    run = integrate_two_body(TwoBodyModel(p), _spinning(27.7), 3.0, 1e-3)
    H = run.angular_momentum
    assert np.abs(H - H[0]).max() / np.linalg.norm(H[0]) < 1e-7
    e = run.energy_j
    assert np.all(np.diff(e) <= 1e-9 * e[0])
    lost = e[0] - e[-1]
    dissipated = np.trapezoid(run.power_w, run.t_s)
    assert lost > 0 and lost == pytest.approx(dissipated, rel=1e-2)


def test_no_growth_without_damping(nitehawk):
    """zeta = 0 at the soft joint above its critical speed: nothing to feed a whirl. The
    energy is conserved (1e-8) and the bend envelope of the last second equals the first
    (2 %)."""
    p = _params(nitehawk, 0.076, 0.0)
    run = integrate_two_body(TwoBodyModel(p), _spinning(27.7), 6.0, 1e-3, sample_every=5)
    assert np.ptp(run.energy_j) / run.energy_j[0] < 1e-8
    b, t = run.bend_deg, run.t_s
    assert b[t > 5.0].max() == pytest.approx(b[t < 1.0].max(), rel=2e-2)


def _growth(nitehawk, scale, zeta, p, dur=10.0):
    prm = _params(nitehawk, scale, zeta)
    run = integrate_two_body(TwoBodyModel(prm), _spinning(p), dur, 1e-3, sample_every=10)
    t, b = run.t_s, run.bend_deg
    starts = np.arange(dur / 2, dur - 0.99, 1.0)  # after the backward mode has decayed
    env = np.array([b[(t >= a) & (t < a + 1)].max() for a in starts])
    return float(np.polyfit(starts, np.log(env), 1)[0]), prm


@pytest.mark.slow
@pytest.mark.parametrize("p", [27.7, 30.0])
def test_forward_whirl_grows_above_the_joint_frequency(nitehawk, p):
    """7.6e4 lb-in/rad (w_j = 23 rad/s < p), zeta = 0.05: the bend grows at about
    zeta (p - w_j) (rotating damping above the critical speed). Tolerance 35 %: the
    closed form ignores the gyroscopic shift of the whirl frequency."""
    sigma, prm = _growth(nitehawk, 0.076, 0.05, p)
    assert sigma > 0
    assert sigma == pytest.approx(whirl_growth_per_s(prm, p), rel=0.35)


@pytest.mark.slow
@pytest.mark.parametrize("scale", [0.2, 1.0])
def test_stiff_joint_has_no_whirl(nitehawk, scale):
    """2e5 and 1e6 lb-in/rad: w_j above the roll rate, so rotating damping damps (the
    paper: 'coning was greatly reduced by stiffening the payload separation joint')."""
    sigma, prm = _growth(nitehawk, scale, 0.05, 30.0, dur=6.0)
    assert prm.joint_frequency_rad_s > 30.0
    assert sigma < 0


def test_energy_sink_is_far_too_slow_here(nitehawk):
    """Thomson-Reiter sigma = P / (theta^2 H^2 (1/Ixx - 1/I)) with P the damper's mean
    power in a stiff-joint (1e6 lb-in/rad, 5 %) coning motion at p = 27.7 rad/s: the time
    constant is days or more (the first study: 46 days to 62 years), i.e. not the paper's
    coning. The mean power is read over the last second, the cone from the rates."""
    prm = _params(nitehawk, 1.0, 0.05)
    w_t = 0.01  # both bodies: a rigid cone, no bend yet
    y0 = TwoBodyState((1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (27.7, w_t, 0.0),
                      (27.7, w_t, 0.0))
    run = integrate_two_body(TwoBodyModel(prm), y0, 2.0, 5e-4)
    last = run.t_s > 1.0
    power = float(np.mean(run.power_w[last]))
    H = float(np.linalg.norm(run.angular_momentum[0]))
    theta = math.radians(float(np.mean(run.main_cone_deg[last])))
    sigma = energy_sink_growth_per_s(power, theta, H, prm.polar_kg_m2, prm.transverse_kg_m2)
    assert power > 0
    assert 1.0 / sigma > 86400.0


def test_free_play_period_is_the_dead_band_closed_form(nitehawk):
    """A joint with free-play delta, no spin, no damping: in the gap no moment acts, so the
    relative tilt rate stays v0 (linearised planar dynamics M theta'' = 0); outside, a
    spring at w_j. The period is T = 2 pi / w_j + 4 delta / v0 (the crossings of the gap
    at v0 plus one full spring cycle). The relative rate changes sign only at the turning
    points, twice a period. Tolerance 1 % (small angles: 0.03 rad at most)."""
    delta, v0 = 0.02, 0.3
    p = _params(nitehawk, 0.076, 0.0, free_play=delta)
    y0 = TwoBodyState((1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0),
                      (0.0, v0, 0.0))
    run = integrate_two_body(TwoBodyModel(p), y0, 3.0, 5e-4)
    rel = run.states[:, 12] - run.states[:, 9]
    z = zero_crossings(run.t_s, rel)
    period = 2.0 * float(np.mean(np.diff(z)))
    closed = 2 * math.pi / p.joint_frequency_rad_s + 4 * delta / v0
    assert period == pytest.approx(closed, rel=1e-2)
    # The dead-band law is conservative; RK4 loses its order where the moment's slope jumps
    # (each entry into the spring), which leaves about 1e-5 over 11 entries at 0.5 ms.
    assert np.ptp(run.energy_j) / run.energy_j[0] < 1e-4


@pytest.mark.slow
def test_whirl_self_limits_at_the_joint_frequency(nitehawk):
    """The whirl feeds on the spin: with the total angular momentum conserved, it grows until
    the spin has fallen to where zeta (p - w_j) no longer drives it, i.e. p near w_j
    (within 5 %: the whirl frequency is gyroscopically above w_j), then holds a steady bend
    (last 10 s constant within 2 %). Vacuum, 7.6e4 lb-in/rad, 5 %, p0 = 27.7 rad/s, 60 s
    at a 2 ms step; angular momentum conserved to 1e-6 throughout."""
    prm = _params(nitehawk, 0.076, 0.05)
    run = integrate_two_body(TwoBodyModel(prm), _spinning(27.7), 60.0, 2e-3, sample_every=10)
    H = run.angular_momentum
    assert np.abs(H - H[0]).max() / np.linalg.norm(H[0]) < 1e-6
    assert run.spin_rad_s[-1] == pytest.approx(prm.joint_frequency_rad_s, rel=0.05)
    assert run.spin_rad_s[-1] < 27.7 * 0.9
    late = run.bend_deg[run.t_s > 50.0]
    assert np.ptp(late) < 0.02 * late.mean() and late.mean() > 1.0

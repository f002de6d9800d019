"""Tests of the free-free beam finite-element model (sim/structure.py).

References used below:
* Free-free uniform Euler-Bernoulli beam: cos(bL) cosh(bL) = 1, bL = 4.7300, 7.8532, 10.9956,
  14.1372; f = (bL)^2 / (2 pi L^2) sqrt(EI/m) (e.g. Blevins, "Formulas for Natural Frequency
  and Mode Shape", table 8-1). The roots are recomputed here with brentq.
* Pinned-free beam: tan(bl) = tanh(bl), bl = 3.9266, 7.0686, ... (same table).
* The Hermite cubic element with consistent mass is a Rayleigh-Ritz method: its frequencies
  are upper bounds converging as h^4.
"""

from __future__ import annotations

import copy
import math
import re
import tomllib

import numpy as np
import pytest
import scipy.linalg
from scipy.optimize import brentq

from sim.structure import (
    DEFAULT_STRUCTURE_PATH,
    assemble_beam,
    beam_modes,
    calibrate_ei_scale,
    load_structure_table,
    mass_properties,
)
from sim.units import KG_M2_PER_SLUG_FT2, KG_PER_LB, M_PER_FT, M_PER_IN, N_M_PER_LBF_IN

L = 2.0  # m
M_PER_L = 3.0  # kg/m
EI = 50.0  # N m^2
UNIT_HZ = math.sqrt(EI / M_PER_L) / (2 * math.pi * L**2)  # f = (bL)^2 * UNIT_HZ


def _roots(fun, n: int, lo: float = 0.5, step: float = 0.01) -> list[float]:
    """First n sign-change roots of fun on (lo, ...), refined with brentq."""
    out: list[float] = []
    x = lo
    while len(out) < n:
        if np.sign(fun(x)) != np.sign(fun(x + step)):
            out.append(brentq(fun, x, x + step, xtol=1e-14))
        x += step
    return out


FREE_FREE_BL = _roots(lambda b: math.cos(b) * math.cosh(b) - 1.0, 4, lo=1.0)
# tan(bl) = tanh(bl) multiplied through by cos(bl) cosh(bl), which removes the poles.
PINNED_FREE_BL = _roots(
    lambda b: math.sin(b) * math.cosh(b) - math.cos(b) * math.sinh(b), 3, lo=1.0
)


def uniform(n_el: int, **kw):
    n = n_el + 1
    return beam_modes(L, np.full(n, M_PER_L), np.full(n, EI), **kw)


def sign_changes(v: np.ndarray) -> int:
    s = np.sign(v[np.abs(v) > 1e-9 * np.max(np.abs(v))])
    return int(np.sum(s[1:] != s[:-1]))


# --------------------------------------------------------------------------------------------
# Uniform beam against the analytic solution
# --------------------------------------------------------------------------------------------


def test_reference_roots():
    """The recomputed characteristic roots match the tabulated bL values to 1e-4."""
    np.testing.assert_allclose(FREE_FREE_BL, [4.7300, 7.8532, 10.9956, 14.1372], atol=1e-4)
    np.testing.assert_allclose(PINNED_FREE_BL, [3.9266, 7.0686, 10.2102], atol=1e-4)


def test_uniform_free_free_frequencies():
    """16 elements: first four frequencies within 0.1 % of (bL)^2/(2 pi L^2) sqrt(EI/m)
    (Blevins table 8-1), and above them (Rayleigh-Ritz upper bound)."""
    f = uniform(16).frequencies_hz
    exact = np.array(FREE_FREE_BL) ** 2 * UNIT_HZ
    rel = f / exact - 1.0
    assert np.all(np.abs(rel[:3]) < 1e-3)
    assert abs(rel[3]) < 1e-3
    assert np.all(rel > 0)


def test_mesh_convergence_rate_h4():
    """Frequency error falls like h^4 for Hermite cubics: halving h (8 -> 16 -> 32 elements)
    divides the error of modes 1 and 2 by at least 14 (16 for exact h^4)."""
    exact = np.array(FREE_FREE_BL[:2]) ** 2 * UNIT_HZ
    errs = np.array([uniform(n, n_modes=2).frequencies_hz / exact - 1.0 for n in (8, 16, 32)])
    assert np.all(errs > 0)
    ratios = errs[:-1] / errs[1:]
    assert np.all(ratios > 14.0), ratios
    assert np.all(np.log2(ratios) > 3.8)


# --------------------------------------------------------------------------------------------
# Rigid-body modes, normalisation, shapes
# --------------------------------------------------------------------------------------------


def _nonuniform_case(joint_k: float):
    n = 41
    x = np.linspace(0, L, n)
    m = M_PER_L * (1.0 + 0.8 * np.sin(3 * x) ** 2)
    ei = EI * (2.0 - x / L)
    return beam_modes(
        L, m, ei, lumped=[(0.3, 1.5), (1.234, 0.7), (L, 2.0)], joints=[(0.81, joint_k)], n_modes=5
    )


@pytest.mark.parametrize("joint_k", [0.0, 1e-6 * EI / L, 1.0 * EI / L, 1e8 * EI / L, math.inf])
def test_exactly_two_rigid_modes_dropped(joint_k):
    """For a zero, very soft, moderate, very stiff and rigid joint: the returned modes are
    M-orthogonal to rigid translation and rotation built independently here
    (|phi^T M r| / sqrt(r^T M r) < 1e-10), mass-normalised (phi^T M phi = I to 1e-10), and
    both rigid vectors are null vectors of K. Where the full spectrum of (K, M) is resolvable
    (not the 1e8 EI/L spring, whose lam_max is 1e17), the returned eigenvalues are its
    3rd..7th: two and only two were dropped (rtol 1e-6, plus the full solver's rounding noise
    1e-11 lam_max, which is why a threshold on the full spectrum could not tell the soft-joint
    mode, lam ~ 1e-4 here, from a rigid one; the analytic projection can)."""
    md = _nonuniform_case(joint_k)
    mod = md.model
    t = np.zeros(mod.n_dof)
    t[mod.w_dof] = 1.0
    r = np.zeros(mod.n_dof)
    r[mod.w_dof] = mod.node_x_m
    r[mod.slope_dof_fwd] = 1.0
    r[mod.slope_dof_aft] = 1.0
    for rig in (t, r):
        assert np.linalg.norm(mod.stiffness @ rig) < 1e-9 * np.linalg.norm(mod.stiffness, 1)
        proj = md.dof_shapes @ mod.mass @ rig / math.sqrt(rig @ mod.mass @ rig)
        assert np.max(np.abs(proj)) < 1e-10
    gram = md.dof_shapes @ mod.mass @ md.dof_shapes.T
    np.testing.assert_allclose(gram, np.eye(5), atol=1e-10)
    assert md.frequencies_hz[1] > 1.0  # the first truly elastic mode is never lost
    if joint_k <= EI / L or math.isinf(joint_k):
        lam_all = scipy.linalg.eigh(mod.stiffness, mod.mass, eigvals_only=True)
        noise = 1e-11 * lam_all[-1]
        assert np.all(np.abs(lam_all[:2]) < noise)
        lam = md.omega_rad_s**2
        assert np.all(np.abs(lam - lam_all[2:7]) <= 1e-6 * lam + noise)


def test_first_shapes_have_two_and_three_nodes():
    """Uniform free-free beam: the first elastic shape has two nodes (near x = 0.224 L and
    0.776 L) and the second three; tail deflection is positive (stated sign convention)."""
    md = uniform(40)
    assert sign_changes(md.shapes[0]) == 2
    assert sign_changes(md.shapes[1]) == 3
    assert np.all(md.shapes[:, -1] > 0)
    crossings = md.x_m[np.flatnonzero(np.diff(np.sign(md.shapes[0])))] / L
    np.testing.assert_allclose(crossings, [0.2242, 0.7758], atol=0.026)


def test_shapes_slopes_and_interpolation_consistent():
    """Stations are FE nodes: shapes/slopes equal the DOF vector there, the slopes agree with a
    finite-difference derivative of the shapes (2 % of max slope, 80 elements), Modes.at
    interpolates to the station values, and the uniform beam's analytic mode-1 shape matches
    after mass normalisation (3e-4 of its peak)."""
    md = uniform(80, n_modes=2)
    mod = md.model
    st = mod.station_nodes
    np.testing.assert_allclose(md.shapes, md.dof_shapes[:, mod.w_dof[st]])
    np.testing.assert_allclose(md.slopes, md.dof_shapes[:, mod.slope_dof_fwd[st]])
    fd = np.gradient(md.shapes, md.x_m, axis=1)
    assert np.max(np.abs(fd - md.slopes)) < 0.02 * np.max(np.abs(md.slopes))
    w, s = md.at(0, md.x_m[17])
    assert w == pytest.approx(md.shapes[0, 17], rel=1e-12)
    assert s == pytest.approx(md.slopes[0, 17], rel=1e-12)

    b = FREE_FREE_BL[0] / L
    x = md.x_m
    sig = (math.cosh(b * L) - math.cos(b * L)) / (math.sinh(b * L) - math.sin(b * L))
    phi = np.cosh(b * x) + np.cos(b * x) - sig * (np.sinh(b * x) + np.sin(b * x))
    phi /= math.sqrt(M_PER_L * L)  # this form of the free-free mode has int_0^L phi^2 dx = L
    phi *= np.sign(phi[-1])
    assert np.max(np.abs(phi - md.shapes[0])) < 3e-4 * np.max(np.abs(phi))


# --------------------------------------------------------------------------------------------
# Point mass and joints
# --------------------------------------------------------------------------------------------


def _central_mass_symmetric_root(mu_over_l: float) -> float:
    """First symmetric root b*l (l = L/2) of a uniform free-free beam with a point mass
    M0 = mu m at its centre. Half beam 0 <= s <= l from the centre, w = A cos + B sin +
    C cosh + D sinh (b s): symmetry w'(0) = 0 gives D = -B; the mass gives the shear jump
    2 EI w'''(0+) = omega^2 M0 w(0), i.e. B + (b mu / 4)(A + C) = 0; the free end gives
    w''(l) = w'''(l) = 0. The 3x3 determinant vanishes at the eigenvalue."""

    def det(bl: float) -> float:
        c, s, ch, sh = math.cos(bl), math.sin(bl), math.cosh(bl), math.sinh(bl)
        q = bl * mu_over_l / 4
        return float(np.linalg.det([[q, 1, q], [-c, -(s + sh), ch], [s, -(c + ch), sh]]))

    return _roots(det, 1, lo=0.5)[0]


@pytest.mark.parametrize("n_el", [20, 21])  # centre on a node / mid-element (shape-function split)
def test_point_mass_at_centre(n_el):
    """Uniform beam with a central point mass of half the beam mass. Mode 1 (symmetric) vs the
    exact transcendental root derived in _central_mass_symmetric_root (0.1 %; the check
    reduces to bL = 4.7300 without the mass); mode 2 (antisymmetric, node at the centre) is
    unchanged from the bare beam's bL = 7.8532 (0.1 %)."""
    hl = L / 2  # half length
    assert 2 * _central_mass_symmetric_root(0.0) == pytest.approx(FREE_FREE_BL[0], rel=1e-9)
    m0 = 0.5 * M_PER_L * L
    md = uniform(n_el, lumped=[(L / 2, m0)], n_modes=2)
    bl = _central_mass_symmetric_root((m0 / M_PER_L) / hl)
    f1 = bl**2 / (2 * math.pi * hl**2) * math.sqrt(EI / M_PER_L)
    assert md.frequencies_hz[0] == pytest.approx(f1, rel=1e-3)
    assert md.frequencies_hz[0] < FREE_FREE_BL[0] ** 2 * UNIT_HZ * 0.95
    assert md.frequencies_hz[1] == pytest.approx(FREE_FREE_BL[1] ** 2 * UNIT_HZ, rel=1e-3)


@pytest.mark.parametrize("position", [0.9, 0.777])  # on a station / between stations
def test_stiff_joint_reproduces_continuous_beam(position):
    """A joint of 1e7 EI/L changes frequencies of the continuous beam by < 1e-5 (relative) and
    shapes by < 1e-4 of their peak; math.inf is the continuous model exactly (1e-12)."""
    cont = uniform(40)
    stiff = uniform(40, joints=[(position, 1e7 * EI / L)])
    rigid = uniform(40, joints=[(position, math.inf)])
    np.testing.assert_allclose(stiff.frequencies_hz, cont.frequencies_hz, rtol=1e-5)
    assert np.max(np.abs(stiff.shapes - cont.shapes)) < 1e-4 * np.max(np.abs(cont.shapes))
    np.testing.assert_allclose(rigid.frequencies_hz, cont.frequencies_hz, rtol=1e-12)
    np.testing.assert_allclose(rigid.shapes, cont.shapes, rtol=1e-9, atol=1e-12)


def test_zero_stiffness_hinge_at_centre():
    """Uniform beam with a frictionless hinge at the centre (half length l = L/2).
    * Mode 1 is the mechanism (the halves fold about the hinge, each rotating about its own
      centre): zero frequency, returned, < 1e-6 of mode 2, and each half is straight.
    * Antisymmetric modes: w(centre) = 0 and M(centre) = 0, so each half is a pinned-free beam:
      b l = 3.9266, 7.0686.
    * Symmetric modes: shear = 0 by symmetry and M = 0 at the hinge, so each half is free-free:
      b l = 4.7300, 7.8532.
    Modes 2-5 therefore have b l = 3.9266, 4.7300, 7.0686, 7.8532 (0.1 %, 40 elements)."""
    md = uniform(40, joints=[(L / 2, 0.0)], n_modes=5)
    f = md.frequencies_hz
    assert f[0] < 1e-6 * f[1]
    hl = L / 2  # half length
    bl = sorted([*PINNED_FREE_BL[:2], *FREE_FREE_BL[:2]])
    expect = np.array(bl) ** 2 / (2 * math.pi * hl**2) * math.sqrt(EI / M_PER_L)
    np.testing.assert_allclose(f[1:], expect, rtol=1e-3)
    w = md.shapes[0]
    half = len(w) // 2
    for seg in (w[: half + 1], w[half:]):
        assert np.max(np.abs(np.diff(seg, 2))) < 1e-9 * np.max(np.abs(w))
    assert md.slopes[0, half] == pytest.approx(-md.slopes_aft[0, half], rel=1e-9)


@pytest.mark.parametrize("ratio", [1e-4, 1e-8])
def test_soft_joint_mechanism_mode_is_returned(ratio):
    """A very soft centre joint (k = ratio EI/L) gives a genuine low mode, returned first:
    two rigid halves of mass m l and inertia m l^3/12 about their centres, folding against
    the spring: J = 2 m l^3/12, spring on the relative angle 2a, omega^2 = 4k/J = 192 k/(m L^3).
    FE vs that formula within 1e-3 (elastic correction is O(k L/EI)); the next mode is the
    hinged beam's b l = 3.9266 (0.1 %)."""
    k = ratio * EI / L
    md = uniform(80, joints=[(L / 2, k)], n_modes=2)
    f_rigid = math.sqrt(192 * k / (M_PER_L * L**3)) / (2 * math.pi)
    assert md.frequencies_hz[0] == pytest.approx(f_rigid, rel=1e-3)
    hl = L / 2  # half length
    f_pf = PINNED_FREE_BL[0] ** 2 / (2 * math.pi * hl**2) * math.sqrt(EI / M_PER_L)
    assert md.frequencies_hz[1] == pytest.approx(f_pf, rel=1e-3)


# --------------------------------------------------------------------------------------------
# Scaling invariants
# --------------------------------------------------------------------------------------------


def _base():
    n = 31
    x = np.linspace(0, L, n)
    return (
        np.full(n, M_PER_L) * (1 + x),
        np.full(n, EI) * (1.5 - 0.5 * x / L),
        [(0.4, 1.1), (1.9, 0.6)],
        [(1.25, 3.0 * EI / L)],
    )


def test_scaling_invariants():
    """f ~ sqrt(EI/m): EI x 4 (joint stiffness too) doubles every frequency, mass x 4
    (distributed and point) halves it; mass-normalised shapes scale by 1/sqrt(mass factor).
    rtol 1e-9."""
    m, ei, lump, jts = _base()
    ref = beam_modes(L, m, ei, lumped=lump, joints=jts)
    stiff = beam_modes(L, m, 4 * ei, lumped=lump, joints=[(p, 4 * k) for p, k in jts])
    heavy = beam_modes(L, 4 * m, ei, lumped=[(p, 4 * q) for p, q in lump], joints=jts)
    np.testing.assert_allclose(stiff.frequencies_hz, 2 * ref.frequencies_hz, rtol=1e-9)
    np.testing.assert_allclose(heavy.frequencies_hz, 0.5 * ref.frequencies_hz, rtol=1e-9)
    np.testing.assert_allclose(stiff.shapes, ref.shapes, rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(heavy.shapes, 0.5 * ref.shapes, rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("s", [1e-6, 1e6])
def test_scale_robustness(s):
    """Dimensional analysis: lengths x s, m x s^-3, EI x s^5, point masses x s^-2, joint
    stiffness x s^4 keep sqrt(EI/(m L^4)) and the mass ratios, so f scales by exactly s^2 for any
    s (rtol 1e-9): the solution, and the rigid-mode removal, do not depend on the units."""
    m, ei, lump, jts = _base()
    ref = beam_modes(L, m, ei, lumped=lump, joints=jts)
    sc = beam_modes(
        L * s,
        m * s**-3,
        ei * s**5,
        lumped=[(p * s, q * s**-2) for p, q in lump],
        joints=[(p * s, k * s**4) for p, k in jts],
    )
    np.testing.assert_allclose(sc.frequencies_hz, ref.frequencies_hz * s**2, rtol=1e-9)


# --------------------------------------------------------------------------------------------
# Mass properties
# --------------------------------------------------------------------------------------------


def test_mass_properties_match_fe_rigid_body():
    """The FE mass matrix reproduces the rigid-body mass properties exactly (Hermite shape
    functions represent w = 1 and w = x): r^T M r for translation is the total mass, for
    rotation about the nose the second moment; both equal mass_properties (rtol 1e-12). A
    uniform rod's inertia is m L^3/12."""
    m, ei, lump, _ = _base()
    mod = assemble_beam(L, m, ei, lumped=lump)
    mp = mass_properties(L, m, lump)
    t, r = mod.rigid_modes[:, 0], mod.rigid_modes[:, 1]
    assert t @ mod.mass @ t == pytest.approx(mp.mass_kg, rel=1e-12)
    assert t @ mod.mass @ r == pytest.approx(mp.mass_kg * mp.cg_m, rel=1e-12)
    second = mp.pitch_inertia_kg_m2 + mp.mass_kg * mp.cg_m**2
    assert r @ mod.mass @ r == pytest.approx(second, rel=1e-12)
    rod = mass_properties(L, np.full(5, M_PER_L))
    assert rod.pitch_inertia_kg_m2 == pytest.approx(M_PER_L * L**3 / 12, rel=1e-12)


# --------------------------------------------------------------------------------------------
# Nitehawk 9 table
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def nitehawk():
    return load_structure_table()


def test_nitehawk_totals(nitehawk):
    """Mass 255 lb and CG station 105.6 in within 0.5 % of the paper (Application to a
    Specific Vehicle); payload (stations 0-68 in) 125 lb within 0.5 % and its CG 5.5 ft ahead
    of the vehicle CG within 0.5 % (bent-payload paragraph). The transverse inertia equals
    an independent sum, the trapezoid rule on a 10x finer grid of the linear-per-element
    mass plus the point masses' m d^2 (1e-4 relative)."""
    t = nitehawk
    mp = t.mass_properties()
    assert mp.mass_kg == pytest.approx(255.0 * KG_PER_LB, rel=5e-3)
    assert mp.mass_kg == pytest.approx(t.reference["mass_kg"], rel=5e-3)
    assert mp.cg_m == pytest.approx(105.6 * M_PER_IN, rel=5e-3)
    fine = np.linspace(0.0, t.length_m, 10 * (t.x_m.size - 1) + 1)
    m_fine = np.interp(fine, t.x_m, t.mass_per_length_kg_m)
    tot = np.trapezoid(m_fine, fine) + sum(m for _, m in t.lumped)
    cg = (np.trapezoid(m_fine * fine, fine) + sum(m * x for x, m in t.lumped)) / tot
    inertia = (np.trapezoid(m_fine * (fine - cg) ** 2, fine)
               + sum(m * (x - cg) ** 2 for x, m in t.lumped))
    assert mp.mass_kg == pytest.approx(tot, rel=1e-4)
    assert mp.pitch_inertia_kg_m2 == pytest.approx(inertia, rel=1e-4)
    assert t.length_m == pytest.approx(207 * M_PER_IN, rel=1e-12)

    j = int(np.argmin(np.abs(t.x_m - 68 * M_PER_IN)))
    fwd = [lp for lp in t.lumped if lp[0] < t.x_m[j]]
    pay = mass_properties(t.x_m[j], t.mass_per_length_kg_m[: j + 1], fwd)
    assert pay.mass_kg == pytest.approx(125.0 * KG_PER_LB, rel=5e-3)
    assert mp.cg_m - pay.cg_m == pytest.approx(5.5 * M_PER_FT, rel=5e-3)


@pytest.mark.xfail(strict=True, reason="known gap: the reconstructed table reaches about "
                   "305 of the paper's 335 slug-ft^2 (docs/structure-notes.md); the two-body "
                   "model calibrates its inertias to 335 instead")
def test_nitehawk_pitch_inertia_matches_the_paper(nitehawk):
    """Paper (Application): I = 335 slug-ft^2, within 2 %."""
    ratio = nitehawk.mass_properties().pitch_inertia_kg_m2 / (335.0 * KG_M2_PER_SLUG_FT2)
    assert ratio == pytest.approx(1.0, rel=0.02)


@pytest.mark.slow
def test_nitehawk_calibrated_to_32_hz(nitehawk):
    """First free-free mode of the continuous vehicle is Witte's measured 32 Hz (paper,
    mechanical models paragraph) within 0.5 %, and the stored ei_scale is the one
    calibrate_ei_scale finds from the uncalibrated EI (1 %, i.e. 0.5 % in frequency)."""
    t = nitehawk
    f = t.modes().frequencies_hz
    assert f[0] == pytest.approx(32.0, rel=5e-3)
    assert np.all(np.diff(f) > 0)
    s = calibrate_ei_scale(
        t.length_m, t.mass_per_length_kg_m, t.ei_n_m2 / t.ei_scale, 32.0, lumped=t.lumped
    )
    assert s == pytest.approx(t.ei_scale, rel=1e-2)


def test_nitehawk_loose_joint(nitehawk):
    """Joint at the payload attachment (68 in). Independent check: for a soft spring
    (1e3 lb-in/rad) the FE joint mode matches two rigid bodies (payload and motor sections,
    mass/CG/inertia from the table) hinged at 68 in with that spring (3x3 eigenproblem),
    within 0.5 %. At the paper's 1e6 lb-in/rad the joint's and the sections' flexibilities
    act in series, so the mode is bracketed by Dunkerley's lower bound
    1/f^2 = 1/f_rigid^2 + 1/f_beam^2 (f_rigid: the two rigid bodies on the spring, f_beam:
    the continuous beam) and the rigid two-body value above (Rayleigh: more flexibility,
    lower frequency). The value itself is reported in docs/paper-comparison.md, not pinned."""
    t = nitehawk
    x = t.x_m
    j = int(np.argmin(np.abs(x - t.joint_station_m)))
    xj = x[j]
    p = mass_properties(xj, t.mass_per_length_kg_m[: j + 1], [q for q in t.lumped if q[0] < xj])
    q = mass_properties(
        t.length_m - xj, t.mass_per_length_kg_m[j:], [(a - xj, b) for a, b in t.lumped if a > xj]
    )
    a1, a2 = xj - p.cg_m, q.cg_m
    m1, m2, i1, i2 = p.mass_kg, q.mass_kg, p.pitch_inertia_kg_m2, q.pitch_inertia_kg_m2
    mm = np.array(
        [
            [m1 + m2, -m1 * a1, m2 * a2],
            [-m1 * a1, m1 * a1**2 + i1, 0.0],
            [m2 * a2, 0.0, m2 * a2**2 + i2],
        ]
    )

    def rigid_hz(k: float) -> float:
        kk = k * np.array([[0.0, 0, 0], [0, 1, -1], [0, -1, 1]])
        return math.sqrt(scipy.linalg.eigh(kk, mm, eigvals_only=True)[-1]) / (2 * math.pi)

    k_soft = 1e3 * N_M_PER_LBF_IN
    assert t.modes(k_soft, n_modes=1).frequencies_hz[0] == pytest.approx(rigid_hz(k_soft), rel=5e-3)
    assert t.joint_stiffness_n_m_rad == pytest.approx(1e6 * N_M_PER_LBF_IN, rel=1e-12)
    f_joint = t.modes(t.joint_stiffness_n_m_rad).frequencies_hz
    f_rigid = rigid_hz(t.joint_stiffness_n_m_rad)
    f_beam = t.modes().frequencies_hz[0]
    dunkerley = 1.0 / math.sqrt(1.0 / f_rigid**2 + 1.0 / f_beam**2)
    assert dunkerley * (1 - 1e-3) <= f_joint[0] < f_rigid < f_beam


# --------------------------------------------------------------------------------------------
# Input validation
# --------------------------------------------------------------------------------------------

GOOD_M = np.full(11, M_PER_L)
GOOD_EI = np.full(11, EI)


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"length_m": 0.0}, "length_m"),
        ({"length_m": math.nan}, "length_m"),
        ({"mass_per_length_kg_m": [1.0]}, "mass_per_length_kg_m"),
        ({"mass_per_length_kg_m": np.r_[GOOD_M[:-1], -1.0]}, "mass_per_length_kg_m"),
        ({"mass_per_length_kg_m": np.r_[GOOD_M[:-1], math.nan]}, "mass_per_length_kg_m"),
        ({"mass_per_length_kg_m": np.ones((2, 11))}, "mass_per_length_kg_m"),
        ({"ei_n_m2": GOOD_EI[:-1]}, "ei_n_m2"),
        ({"ei_n_m2": np.r_[0.0, GOOD_EI[1:]]}, "ei_n_m2"),
        ({"lumped": [(L + 0.1, 1.0)]}, "lumped"),
        ({"lumped": [(0.5, -1.0)]}, "lumped"),
        ({"lumped": [(0.5,)]}, "lumped"),
        ({"joints": [(0.0, 1.0)]}, "joints"),
        ({"joints": [(L, 1.0)]}, "joints"),
        ({"joints": [(1.0, -5.0)]}, "joints"),
        ({"joints": [(1.0, 5.0), (1.0, 6.0)]}, "joints"),
        ({"n_modes": 0}, "n_modes"),
        ({"n_modes": 2.5}, "n_modes"),
        ({"n_modes": -1}, "n_modes"),
    ],
)
def test_bad_input_raises_naming_argument(kwargs, name):
    """Each bad argument raises ValueError whose one-line message starts with its name."""
    args = {"length_m": L, "mass_per_length_kg_m": GOOD_M, "ei_n_m2": GOOD_EI}
    args.update(kwargs)
    pos = [args.pop("length_m"), args.pop("mass_per_length_kg_m"), args.pop("ei_n_m2")]
    with pytest.raises(ValueError, match=rf"^{name}") as exc:
        beam_modes(*pos, **args)
    assert "\n" not in str(exc.value)


def test_single_element_and_coarse_mesh():
    """Two stations (one element) are valid input: 4 DOF, 2 rigid, so 2 elastic modes come back
    even when more are asked for; a single free-free Hermite element's first frequency is
    sqrt(720) / (2 pi L^2) sqrt(EI/m) from its 4x4 matrices (bL = 720^(1/4) = 5.180, an upper
    bound on 4.730), to 1e-9."""
    md = beam_modes(L, [M_PER_L, M_PER_L], [EI, EI])
    assert md.frequencies_hz.shape == (2,)
    assert md.shapes.shape == (2, 2)
    assert md.frequencies_hz[0] == pytest.approx(math.sqrt(720) * UNIT_HZ, rel=1e-9)


def _table_dict():
    with DEFAULT_STRUCTURE_PATH.open("rb") as fh:
        return tomllib.load(fh)


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda d: d["vehicle"].pop("length_in"), "vehicle.length_in"),
        (lambda d: d["vehicle"]["length_in"].pop("source"), "vehicle.length_in.source"),
        (lambda d: d["mass"][1].update(mass_lb_per_in=[0.35]), "mass[1].mass_lb_per_in"),
        (lambda d: d["mass"][0].update(stations_in=[0.0, 6.5, 12, 18, 24]), "mass[0].stations_in"),
        (lambda d: d["stiffness"][2].update(stations_in=[67.0, 72.0]), "stiffness[2].stations_in"),
        (lambda d: d["lumped"][3].update(mass_lb="heavy"), "lumped[3].mass_lb"),
        (lambda d: d["lumped"][0].pop("source"), "lumped[0].source"),
        (lambda d: d["calibration"]["ei_scale"].update(value=-1.0), "calibration.ei_scale.value"),
        (lambda d: d["joints"][0]["station_in"].update(value=207.0), "joints[0].station_in"),
        (lambda d: d["reference"].update(colour={"value": 1, "source": "x"}), "reference.colour"),
    ],
)
def test_malformed_table_names_field(mutate, field):
    """A malformed table raises ValueError naming the source and the field."""
    d = copy.deepcopy(_table_dict())
    mutate(d)
    with pytest.raises(ValueError, match="^" + re.escape(f"<dict>: field '{field}")):
        load_structure_table(d)


def test_malformed_file_names_path(tmp_path):
    """Unreadable / invalid TOML files raise ValueError naming the path."""
    bad = tmp_path / "broken.toml"
    bad.write_text("[vehicle\nname = 1\n")
    with pytest.raises(ValueError, match=re.escape("broken.toml")):
        load_structure_table(bad)
    with pytest.raises(ValueError, match=re.escape("missing.toml")):
        load_structure_table(tmp_path / "missing.toml")

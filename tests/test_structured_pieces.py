"""The pieces the structured route was made faster with (issue 17, case5), each against
the formula it replaced, on seeded random inputs, bit for bit: the replaced code is
restated here (not imported from the code under test), so a change of a sum's order or
of an operation fails these tests. The states themselves are held to the d94082e
golden by tests/test_integrate_golden.py and to the exact route by
tests/test_structured_kernel.py.

- `sim.moments.RollDirections`: the trigonometry of roll angle + body angle, shared by
  the bent payload's moment and its mass offset's force: each term's own np.cos/np.sin.
- `AttitudeModel.affine_matrices`: its functions written into their rows: the stacked
  list of the functions the earlier code formed (`_old_affine`).
- `sim.structured_kernel.step_kinds`: the numpy rule it replaced (coupling functions
  zero at both Gauss nodes; a cumulative count of the others).
- `sim.structured_kernel._rigid_run`: the recursion in registers: the array version
  it replaced, run as plain Python (the same IEEE operations as the compiled code).
- `sim.structured._ModalPlan`: one sparse pattern for all the chunks' numbers of terms:
  the dense phi-functions it is read from.
"""

from __future__ import annotations

import numpy as np
import pytest

from sim.elastic import ModalCoupling
from sim.model import AttitudeModel, build_model
from sim.moments import (
    BodyFixedMoment,
    CentrifugalMoment,
    Coefficients,
    RollDirections,
    ThrustMisalignmentMoment,
)
from sim.scenario import load_scenario
from sim.structured import _ModalPlan, _PhiCache
from sim.vehicle import load_vehicle


def _model(name: str, **overrides: object) -> AttitudeModel:
    sc = load_scenario(name).with_overrides({"duration_s": 10.0, **overrides})
    return build_model(load_vehicle(sc.vehicle), sc)


def _times(rng: np.random.Generator, n: int = 3001) -> np.ndarray:
    """Sorted random times over the burn and the coast, and past the tables' ends."""
    return np.sort(rng.uniform(0.0, 12.0, n))


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Bit for bit, signed zeros included."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def test_roll_directions_are_each_terms_own_trigonometry():
    rng = np.random.default_rng(17)
    model = _model("case5")
    c = model.coefficients(_times(rng))
    directions = RollDirections(c)
    for angle in (0.0, -0.0, 0.37, -2.9, 1e-300):
        cos_a, sin_a = directions.of(angle)
        a = c.roll_angle_rad + angle
        assert _same(cos_a, np.cos(a)) and _same(sin_a, np.sin(a)), angle
        assert directions.of(angle)[0] is cos_a  # computed once per angle
    # +0.0 and -0.0 are different body angles for a roll angle of -0.0 (x + 0.0 is
    # +0.0 there, x + -0.0 is -0.0, and sin keeps the sign).
    zero = Coefficients(**{**c.__dict__, "roll_angle_rad": np.array([-0.0])})
    shared = RollDirections(zero)
    assert np.signbit(shared.of(-0.0)[1][0]) and not np.signbit(shared.of(0.0)[1][0])
    # The terms with a shared helper give what they give alone, bit for bit.
    for term in (BodyFixedMoment(45.0, 0.37), CentrifugalMoment(0.8, -1.2),
                 ThrustMisalignmentMoment(0.01, 2.1, 0.37)):
        alone, together = term.moment(c), term.moment(c, directions)
        assert all(_same(x, y) for x, y in zip(alone, together, strict=True)), term
    elastic = model.elastic
    assert isinstance(elastic, ModalCoupling) and elastic.mass_offset_kg_m
    C0, f0 = elastic.affine_parts(c, model.layout)
    C1, f1 = elastic.affine_parts(c, model.layout, directions)
    assert _same(C0, C1) and len(f0) == len(f1)
    assert all(_same(a, b) and _same(A, B) for (a, A), (b, B) in zip(f0, f1, strict=True))


def _old_affine(model: AttitudeModel, c: Coefficients) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
    """The affine form as `affine_matrices` built it before (a list of functions, the
    absent ones dropped, the rest stacked): constant, basis, values."""
    lay, v = model.layout, model.vehicle
    d = lay.dim
    constant = np.zeros((d + 1, d + 1))
    functions = []
    i2, i3, w2, w3 = lay.pitch, lay.yaw, lay.pitch_rate, lay.yaw_rate
    k2, k3, m2, m3, gyro = model._rigid_scalars(c)
    constant[i2, w2] = 1.0
    constant[i3, w3] = 1.0
    for (row, col), value in (
            ((w2, i2), k2 / v.iyy_kg_m2), ((w2, w2), -c.damping_n_m_s_rad / v.iyy_kg_m2),
            ((w2, w3), -gyro / v.iyy_kg_m2), ((w3, i3), k3 / v.izz_kg_m2),
            ((w3, w3), -c.damping_n_m_s_rad / v.izz_kg_m2), ((w3, w2), gyro / v.izz_kg_m2),
            ((w2, d), m2 / v.iyy_kg_m2), ((w3, d), m3 / v.izz_kg_m2)):
        unit = np.zeros((d + 1, d + 1))
        unit[row, col] = 1.0
        functions.append((np.broadcast_to(value, c.t_s.shape), unit))
    if model.elastic is not None:
        elastic_constant, elastic_functions = model.elastic.affine_parts(c, lay)
        constant += elastic_constant
        functions.extend(elastic_functions)
    kept = [(f, B) for f, B in functions if f.any()]
    return (constant, np.stack([B for _, B in kept]),
            np.stack([np.asarray(f, dtype=float) for f, _ in kept]))


@pytest.mark.parametrize(("name", "overrides"), [
    ("case5", {}), ("normal", {}), ("rigid-normal", {}), ("lock-in", {}),
    ("case5", {"aeroelastic": "full"}), ("rigid-bent", {})])
def test_affine_rows_are_the_stacked_functions_bit_for_bit(name, overrides):
    rng = np.random.default_rng(5)
    model = _model(name, **overrides)
    c = model.coefficients(_times(rng))
    affine = model.affine_matrices(c)
    assert affine is not None
    constant, basis, values = _old_affine(model, c)
    assert _same(affine.constant, constant)
    assert _same(affine.basis, basis)
    assert _same(affine.values, values)
    assert affine.values.flags.c_contiguous


def _old_step_kinds(F, rows, at1, at2, c, never):
    """The numpy rule step_kinds replaced."""
    F1v, F2v = F[:, at1 : at1 + c], F[:, at2 : at2 + c]
    triangular = ~(np.any(F1v[rows] != 0, axis=0) | np.any(F2v[rows] != 0, axis=0))
    if never:
        triangular[:] = False
    return triangular, (np.cumsum(~triangular) - 1).astype(np.int64)


@pytest.mark.parametrize("never", [False, True])
def test_step_kinds_is_the_numpy_rule(never):
    from sim.structured_kernel import step_kinds

    rng = np.random.default_rng(11)
    K, N, c = 7, 900, 300
    F = rng.standard_normal((K, N))
    F[:, rng.uniform(size=N) < 0.7] = 0.0  # runs of zero columns: triangular steps
    F[3, 50] = np.nan  # not zero: that step is not triangular
    F[5, 410] = -0.0  # zero
    for rows in (np.array([3, 5], dtype=np.int64), np.array([], dtype=np.int64)):
        for at1, at2 in ((0, 300), (17, 555)):
            triangular = np.empty(c, dtype=np.bool_)
            full_at = np.empty(c, dtype=np.int64)
            n_full = step_kinds(F, rows, at1, at2, never, triangular, full_at)
            want_tri, want_at = _old_step_kinds(F, rows, at1, at2, c, never)
            assert np.array_equal(triangular, want_tri)
            assert np.array_equal(full_at, want_at)
            assert n_full == int(np.sum(~want_tri))


def _old_rigid_run(z, rig, om_rr, start, stop, rigid_degree, U, ZR):
    """The array version of the rigid recursion (one piece), in plain Python."""
    NR = 5
    n_u = U.shape[0]
    zr = np.array([z[rig[i]] for i in range(NR)])
    u = np.empty((n_u, NR))
    for s in range(start, stop):
        o = om_rr[s]
        u[0] = zr
        for n in range(1, n_u):
            u[n] = 0.0
            for j in range(NR if n == 1 else NR - 1):
                t = u[n - 1, j]
                for i in range(NR - 1):
                    u[n, i] += o[j, i] * t
        U[:, :, s] = u
        fact = 1.0
        for n in range(1, rigid_degree + 1):
            fact /= n
            for i in range(NR):
                zr[i] += u[n, i] * fact
        ZR[s] = zr


def test_rigid_run_is_the_array_recursion_bit_for_bit():
    from sim.structured_kernel import NR, _rigid_run

    rng = np.random.default_rng(23)
    n, n_u, degree = 40, 9, 7
    omega = rng.standard_normal((n, NR, NR)) * rng.uniform(0.01, 0.4, (n, 1, 1))
    omega[:, NR - 1, :] = 0.0  # the augmented row
    omega[::7, 0, 1] = -0.0  # a signed zero in a few steps
    om_rr = np.ascontiguousarray(omega.transpose(0, 2, 1))  # stored transposed
    z = np.append(rng.standard_normal(8), 1.0)  # four rigid, four modal, the constant
    rig = np.array([0, 1, 2, 3, 8], dtype=np.int64)
    U, ZR = np.full((n_u, NR, n), np.nan), np.full((n, NR), np.nan)
    U0, ZR0 = U.copy(), ZR.copy()
    _rigid_run(z, rig, om_rr, 5, n, degree, 1, U, ZR, np.empty(NR), np.empty(NR))
    _old_rigid_run(z, rig, om_rr, 5, n, degree, U0, ZR0)
    assert _same(U[:, :, 5:], U0[:, :, 5:]) and _same(ZR[5:], ZR0[5:])
    # And it is the Taylor series of exp(Omega) z_r (rounding of a few terms).
    zr = z[rig]
    for s in range(5, n):
        term, want = zr.copy(), zr.copy()
        for k in range(1, degree + 1):
            term = omega[s] @ term / k
            want += term
        assert np.allclose(ZR[s], want, rtol=1e-13, atol=1e-15 * np.abs(want).max())
        zr = want


def test_modal_plan_is_the_dense_phi_functions():
    rng = np.random.default_rng(2)
    K = np.zeros((4, 4))
    for i, (w, zeta) in enumerate(((200.0, 0.02), (620.0, 0.01))):
        K[2 * i : 2 * i + 2, 2 * i : 2 * i + 2] = 1e-3 * np.array(
            [[0.0, 1.0], [-(w**2), -2 * zeta * w]])
    K *= rng.uniform(0.9, 1.1)
    plan, phis = _ModalPlan(), _PhiCache()
    for count in (8, 7, 6, 9):  # the chunks' numbers of terms, a later one larger
        ptr, idx, e_val, phi_val = plan.get(K, count)
        E, phi = phis.get(K, count)
        assert phi_val.shape[0] == count == phi.shape[0]
        rows = np.repeat(np.arange(4), np.diff(ptr))
        dense_E = np.zeros_like(E)
        dense_E[rows, idx] = e_val
        dense_phi = np.zeros_like(phi)
        dense_phi[:, rows, idx] = phi_val
        assert _same(dense_E, E) and _same(dense_phi, phi), count


@pytest.mark.parametrize("name", ["case5", "normal", "lock-in", "rigid-normal"])
def test_initial_state_from_a_tables_first_time_is_the_models(name):
    """The structured route takes the static equilibrium's matrices at t = 0 from its
    coefficient table (t = 0 one of many times) instead of a table of its own: the
    same state, bit for bit."""
    from sim.magnus import _C1, _C2
    from sim.structured import _coefficients_part

    model = _model(name)
    h, n = 1e-3, 500
    t0 = np.arange(n) * h
    c = model.coefficients(np.concatenate([t0 + _C1 * h, t0 + _C2 * h,
                                           np.arange(n + 1) * h]))
    at_zero = _coefficients_part(c, slice(2 * n, 2 * n + 1))
    assert at_zero.t_s.tolist() == [0.0]
    assert _same(model.initial_state(coefficients=at_zero), model.initial_state())


def _old_taylor_action(YT, z, degree, pieces):
    """The one-column-a-pass Taylor action `_taylor_action` had, in plain Python."""
    n = z.size
    nxt = np.empty(n)
    for _ in range(pieces):
        term = z.copy()
        for k in range(1, degree + 1):
            scale = 1.0 / (pieces * k)
            nxt[:] = 0.0
            for j in range(n if k == 1 else n - 1):
                t = term[j] * scale
                for i in range(n - 1):
                    nxt[i] += YT[j, i] * t
            term = nxt.copy()
            for i in range(n):
                z[i] += nxt[i]
    return z


@pytest.mark.parametrize(("n", "degree", "pieces"), [(13, 14, 1), (13, 9, 2), (5, 7, 1),
                                                      (17, 6, 3), (6, 4, 1)])
def test_taylor_action_is_the_column_by_column_sum_bit_for_bit(n, degree, pieces):
    from sim.structured_kernel import _taylor_action

    rng = np.random.default_rng(n * 100 + degree)
    Y = rng.standard_normal((n, n)) * 0.3
    Y[-1] = 0.0  # an augmented exponent
    Y[rng.uniform(size=(n, n)) < 0.4] = 0.0  # structural zeros, as the burn's
    YT = np.ascontiguousarray(Y.T)
    z = np.append(rng.standard_normal(n - 1), 1.0)
    got = z.copy()
    _taylor_action(YT, got, degree, pieces, np.empty(n), np.empty(n))
    assert _same(got, _old_taylor_action(YT, z.copy(), degree, pieces))
    # And it is exp(Y) z to the series' truncation (scipy's expm, a reference): each
    # piece's first left-out term is below (|Y|/s)^(m+1)/(m+1)! e^(|Y|/s) of |z|.
    import math

    import scipy.linalg

    want = scipy.linalg.expm(Y) @ z
    a = np.abs(Y).sum(axis=0).max() / pieces
    bound = pieces * a ** (degree + 1) / math.factorial(degree + 1) * math.exp(a)
    err = np.abs(got - want).max() / (np.abs(z).max() * math.exp(pieces * a))
    assert err <= bound + 1e-13, (err, bound)

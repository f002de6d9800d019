"""sim.pchip_kernel (the compiled PCHIP evaluation of the structured route's tables)
against the numpy evaluation it repeats (sim.profiles.Profile on sim.pchip.Pchip, itself
bit for bit scipy's PchipInterpolator: tests/test_pchip.py): `Profile.compiled` and
`Profile.compiled_integral` equal `Profile.__call__` and `Profile.integral` bit for bit,
on the packaged vehicles' tables and on random ones, with every extrapolation, on
random times in any order, the breakpoints exactly and their neighbouring doubles,
far outside the table, signed zeros, infinities and NaN."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest

from sim import pchip_kernel
from sim.model import build_model
from sim.profiles import Profile, compiled_tables
from sim.scenario import load_scenario, packaged_scenario_names
from sim.vehicle import load_vehicle, packaged_vehicle_names

pytestmark = pytest.mark.skipif(not pchip_kernel.COMPILED,
                                reason="numba absent: Profile.compiled is the numpy path")

EXTRAPOLATIONS = ("hold", "zero", "exponential")


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _times(p: Profile, rng: np.random.Generator, n: int = 20000) -> np.ndarray:
    x = np.asarray(p.time_s)
    span = max(x[-1] - x[0], 1.0)
    edges = np.concatenate([x, np.nextafter(x, np.inf), np.nextafter(x, -np.inf),
                            [0.0, -0.0, x[0] - 1e6 * span, x[-1] + 1e6 * span,
                             np.inf, -np.inf, np.nan, 1e300, -1e300]])
    return np.concatenate([rng.uniform(x[0] - 0.5 * span, x[-1] + 0.5 * span, n), edges])


def _check(p: Profile, t: np.ndarray) -> None:
    with np.errstate(all="ignore"):  # inf - inf, exp overflow: numpy's own warnings
        for times in (t, np.sort(t), t[:7], t.reshape(-1, 1)[:6], np.float64(t[3])):
            assert _same(p.compiled(times), p(times))
            if p.extrapolate != "exponential":
                assert _same(p.compiled_integral(times), p.integral(times))


@pytest.mark.parametrize("vehicle", packaged_vehicle_names())
def test_equals_numpy_on_the_vehicles_tables(vehicle):
    v = load_vehicle(vehicle)
    rng = np.random.default_rng(17)
    for p in (v.restoring_n_m_rad, v.aero_damping_n_m_s_rad, v.jet_damping_n_m_s_rad,
              v.thrust_n, v.roll_rate_rad_s):
        _check(p, _times(p, rng))


@pytest.mark.parametrize("extrapolate", EXTRAPOLATIONS)
def test_equals_numpy_on_random_tables(extrapolate):
    rng = np.random.default_rng(1717)
    for n in (2, 3, 4, 9, 40):
        for _ in range(5):
            x = np.cumsum(rng.uniform(0.01, 3.0, n)) + rng.uniform(-5, 5)
            y = rng.normal(0.0, 10.0, n)
            if extrapolate == "exponential":
                y = np.abs(y) + 0.1 if rng.uniform() < 0.5 else -np.abs(y) - 0.1
            elif rng.uniform() < 0.3:
                y[1:-1:2] = y[0]  # flat runs: zero slopes at the breakpoints
            p = Profile(tuple(x), tuple(y), extrapolate)
            _check(p, _times(p, rng, 3000))


def test_one_million_random_times_on_a_vehicle_curve():
    p = load_vehicle("nitehawk9").restoring_n_m_rad
    t = np.random.default_rng(3).uniform(-2.0, 80.0, 1_000_000)
    assert _same(p.compiled(t), p(t))


def test_constant_profile_is_the_numpy_one():
    p = Profile.constant(2.5)
    t = np.array([-1.0, 0.0, 3.0, np.nan])
    assert _same(p.compiled(t), p(t)) and _same(p.compiled_integral(t), p.integral(t))


def test_one_pass_over_several_profiles_equals_each_numpy_one():
    """compiled_tables: curves sharing breakpoints (one piece search), in any order,
    values and integrals, constants among them, each equal to its own numpy call."""
    rng = np.random.default_rng(29)
    x = (0.0, 0.5, 1.0, 2.5, 4.0)
    a = Profile(x, tuple(rng.uniform(1, 5, 5)), "exponential")
    b = Profile(x, tuple(rng.normal(0, 3, 5)), "zero")
    c = Profile((0.0, 0.5, 0.94), (3.0, 1.0, 2.0), "zero")
    d = Profile((0.0, 6.0), (1.0, -2.0), "hold")
    curves = ((b, True), (c, False), (a, False), (Profile.constant(4.0), True), (d, False),
              (b, False), (d, True), (c, True))
    t = _times(a, rng, 5000)
    with np.errstate(all="ignore"):
        got = compiled_tables(t, curves)
        want = [p.integral(t) if integral else p(t) for p, integral in curves]
    assert len(got) == len(want) and all(_same(g, w) for g, w in zip(got, want, strict=True))


@pytest.mark.parametrize("name", packaged_scenario_names())
def test_model_coefficients_compiled_equal_numpy(name):
    """AttitudeModel.coefficients(compiled=True) (the structured route's tables) equals
    the default evaluation field by field on every packaged scenario, on the structured
    route's kind of times (three ascending runs) and past the tables' ends."""
    sc = load_scenario(name)
    model = build_model(load_vehicle(sc.vehicle), sc, None)
    t0 = np.arange(4000) * 2.5e-3
    t = np.concatenate([t0 + 0.2 * 2.5e-3, t0 + 0.8 * 2.5e-3, np.linspace(0.0, 10.0, 4001)])
    a, b = model.coefficients(t), model.coefficients(t, compiled=True)
    for f in fields(a):
        assert _same(getattr(b, f.name), getattr(a, f.name)), f.name


def test_without_numba_the_numpy_path(monkeypatch):
    """numba absent (sim.jit.COMPILED False): compiled_tables is the numpy evaluation."""
    monkeypatch.setattr(pchip_kernel, "COMPILED", False)
    monkeypatch.setattr(pchip_kernel, "evaluate_many", None)  # a call would raise
    p = load_vehicle("nitehawk9").aero_damping_n_m_s_rad
    t = np.linspace(-1.0, 12.0, 500)
    assert _same(compiled_tables(t, ((p, False),))[0], p(t))


def test_a_wrong_table_is_caught():
    """The comparison can fail: a profile whose values differ in the last bit."""
    p = Profile((0.0, 1.0, 2.0), (1.0, 3.0, 2.0))
    q = Profile((0.0, 1.0, 2.0), (1.0, np.nextafter(3.0, 4.0), 2.0))
    t = np.linspace(0.0, 2.0, 101)
    assert not _same(q.compiled(t), p(t))

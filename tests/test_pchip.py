"""sim.pchip against its reference, scipy.interpolate.PchipInterpolator (the published
implementation whose arithmetic it repeats): values, derivative and antiderivative equal
bit for bit on every profile table of the packaged vehicles and on random tables
(monotone, oscillating, flat runs, repeated values, several columns), inside the table,
on its breakpoints and extrapolated past both ends."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from sim.pchip import Pchip
from sim.profiles import Profile
from sim.vehicle import load_vehicle, packaged_vehicle_names


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def _check(x: np.ndarray, y: np.ndarray, t: np.ndarray) -> None:
    ref = PchipInterpolator(x, y, axis=0, extrapolate=True)
    got = Pchip(x, y)
    for name, r, g in (("value", ref, got), ("derivative", ref.derivative(), got.derivative()),
                       ("antiderivative", ref.antiderivative(), got.antiderivative())):
        for times in (t, np.sort(t), t[:5]):  # any order; ascending (counted); a few
            assert _same(np.asarray(r(times)), g(times)), name


def _probe_times(x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    span = x[-1] - x[0]
    return np.concatenate([rng.uniform(x[0] - 0.2 * span, x[-1] + 0.2 * span, 400), x,
                           np.nextafter(x, np.inf), np.nextafter(x, -np.inf)])


@pytest.mark.parametrize("vehicle", packaged_vehicle_names())
def test_equals_scipy_on_the_vehicles_tables(vehicle):
    v = load_vehicle(vehicle)
    profiles = [f.name for f in dataclasses.fields(v)
                if isinstance(getattr(v, f.name), Profile)]
    assert profiles, "no tables to compare"
    rng = np.random.default_rng(13)
    for name in profiles:
        p: Profile = getattr(v, name)
        if len(p.time_s) < 2:
            continue
        x = np.asarray(p.time_s)
        y = np.asarray(p.values)
        _check(x, y, _probe_times(x, rng))
        if p.extrapolate == "exponential":  # what Profile interpolates for these
            _check(x, np.log(np.abs(y)), _probe_times(x, rng))


@pytest.mark.parametrize("seed", range(40))
def test_equals_scipy_on_random_tables(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 60))
    x = np.cumsum(rng.uniform(1e-3, 2.0, n)) * 10.0 ** float(rng.integers(-3, 4))
    kind = seed % 5
    if kind == 0:
        y = rng.standard_normal(n)
    elif kind == 1:
        y = np.exp(-x / x[-1] * 5) * rng.uniform(0.1, 10)  # monotone decay
    elif kind == 2:
        y = np.round(rng.standard_normal(n), 1)  # zeros, flat runs, sign changes
    elif kind == 3:
        y = rng.standard_normal((n, 4)) * 10.0 ** rng.integers(-5, 5, 4)
    else:
        y = np.sin(x * rng.uniform(1, 5) / x[-1] * 10)
    _check(x, y, _probe_times(x, rng))


def test_two_points_are_the_straight_line():
    # PCHIP of two points is linear (scipy's special case): a closed form to hold it to.
    p = Pchip([1.0, 3.0], [2.0, 6.0])
    t = np.array([0.0, 1.0, 2.0, 2.5, 3.0, 4.0])
    np.testing.assert_array_equal(p(t), 2.0 * t)
    np.testing.assert_array_equal(p.derivative()(t), np.full(t.size, 2.0))


def test_bad_tables_are_refused():
    with pytest.raises(ValueError, match="ascending"):
        Pchip([0.0, 1.0, 1.0], [0.0, 1.0, 2.0])
    with pytest.raises(ValueError, match="at least 2"):
        Pchip([0.0], [1.0])
    with pytest.raises(ValueError, match="finite"):
        Pchip([0.0, 1.0], [0.0, np.nan])

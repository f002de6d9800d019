"""`telemetry.channels.float_reprs`: the recorder's float text from orjson is Python's
repr, byte for byte.

Reference: `repr` itself (CPython's shortest round-trip repr, what json.dumps writes for
a finite float). Cases: every binary exponent of a double with both neighbours and the
negative (subnormals included), every decimal exponent with its neighbours and a few
mantissas, the integers around 2**53 and 1e16 (where repr changes notation), and random
doubles: uniform bit patterns (every exponent) and normal values spread over 1e-12..1e12
(the magnitudes a run records). No tolerance: the bytes must be equal.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from telemetry.channels import float_reprs


def _check(values: list[float]) -> None:
    got = float_reprs(tuple(values))
    assert len(got) == len(values)
    bad = [(repr(v), g) for v, g in zip(values, got, strict=True) if g != repr(v).encode()]
    assert not bad, bad[:5]


def test_every_binary_exponent_and_neighbours():
    xs = []
    for e in range(-1074, 1024):
        p = math.ldexp(1.0, e)
        xs += [p, math.nextafter(p, 0.0), math.nextafter(p, math.inf), -p]
    _check([x for x in xs if math.isfinite(x)])


def test_decimal_exponents_and_notation_boundaries():
    xs = [0.0, -0.0, 5e-324, -5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
          1e-4, 0.00009999999999999999, 9999999999999998.0, 1e16, 1e15, 0.1, 0.3]
    for e in range(-323, 308):
        p = float(f"1e{e}")
        xs += [p, -p, math.nextafter(p, 0.0), math.nextafter(p, math.inf)]
        xs += [float(f"{m}e{e}") for m in ("2", "5", "1.5", "3.3", "9.999999999999999")]
    for k in range(1024):
        xs += [float(2**53 - k), float(2**53 + 2 * k), float(10**16 - 2 * k),
               float(10**15 + k), k / 1000.0, -k / 3.0]
    _check([x for x in xs if math.isfinite(x)])


@pytest.mark.parametrize("seed", [1, 2])
def test_random_doubles(seed):
    rng = np.random.default_rng(seed)
    for _ in range(20):
        bits = rng.integers(0, 2**64, size=10_000, dtype=np.uint64, endpoint=False)
        _check([float(x) for x in bits.view(np.float64) if math.isfinite(x)])
        spread = rng.standard_normal(10_000) * 10.0 ** rng.integers(-12, 12, size=10_000)
        _check(spread.tolist())


def test_a_value_orjson_does_not_write_raises_type_error():
    # The encoder then writes the sample through its general path (json's text).
    with pytest.raises(TypeError):
        float_reprs((1.0, np.float64(2.0)))

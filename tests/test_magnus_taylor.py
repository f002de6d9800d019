"""The Taylor part of the step maps' matrix exponential (sim.magnus).

References: numpy's `tensordot` formulation of the Paterson-Stockmeyer scheme (the code
before issue 17's seventh round, bit for bit: the same BLAS call without the shape work)
and the series sum_k Y^k / k! itself (to 1e-14 relative).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.magnus import _taylor_paterson_stockmeyer


def _reference(Y: np.ndarray, degree: int) -> np.ndarray:
    s = max(1, math.isqrt(degree))
    powers = np.empty((s + 1, *Y.shape))
    powers[0] = np.eye(Y.shape[-1])
    powers[1] = Y
    for i in range(2, s + 1):
        np.matmul(powers[i - 1], Y, out=powers[i])
    coeff = np.array([1.0 / math.factorial(k) for k in range(degree + 1)])
    n_blocks = degree // s
    padded = np.zeros((n_blocks + 1) * s)
    padded[: degree + 1] = coeff[: (n_blocks + 1) * s]
    blocks = padded.reshape(n_blocks + 1, s)
    E = np.tensordot(blocks[n_blocks], powers[:s], axes=1)
    for j in range(n_blocks - 1, -1, -1):
        E = np.tensordot(blocks[j], powers[:s], axes=1) + powers[s] @ E
    return E


@pytest.mark.parametrize("seed", range(4))
def test_the_sums_are_the_tensordot_schemes_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    for _ in range(200):
        n = int(rng.integers(2, 14))
        degree = int(rng.integers(1, 20))
        Y = rng.standard_normal((n, n)) * rng.uniform(0.01, 1.0)
        if rng.random() < 0.3:  # a batch of matrices, as the chunks pass them
            Y = rng.standard_normal((int(rng.integers(2, 5)), n, n)) * 0.3
        got = _taylor_paterson_stockmeyer(Y, degree)
        want = _reference(Y, degree)
        assert got.shape == want.shape and got.tobytes() == want.tobytes()


def test_the_sum_is_the_taylor_series():
    rng = np.random.default_rng(9)
    Y = rng.standard_normal((6, 6)) * 0.2
    series = np.zeros((6, 6))
    term = np.eye(6)
    for k in range(1, 13):
        series += term
        term = term @ Y / k
    series += term
    got = _taylor_paterson_stockmeyer(Y, 12)
    assert np.allclose(got, series, rtol=1e-14, atol=1e-15)

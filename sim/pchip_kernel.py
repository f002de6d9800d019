"""The profiles' PCHIP evaluation compiled by numba (sim.jit), for the structured batch
route's coefficient tables (tens of thousands of times a run, where numpy's dozen
passes over the times and temporaries cost about 0.4 ms a curve).

The same arithmetic as `sim.profiles.Profile` on `sim.pchip.Pchip`, operation for
operation, so the same numbers bit for bit (tests/test_pchip_kernel.py): the clamp to
the table as np.minimum(np.maximum(t, t0), t1) (a NaN stays NaN), the piece as
searchsorted(x[1:-1], t, "right") (a NaN in the last piece), s = t - x[i], then
res = c_K-1 + 0.0 and res += c_k z, z *= s from the constant term up (scipy's
evaluate_poly1). No fastmath: the multiply and add stay two roundings. The
exponential's exp is left to numpy (its SIMD exp is not libm's: not the same bits).
Imported only by the structured route: the exact route and the real-time Stepper keep
the numpy evaluation and never load numba.
"""

from __future__ import annotations

import numpy as np

from sim.jit import COMPILED as COMPILED  # re-exported: sim.profiles asks it
from sim.jit import njit

# What follows the polynomial (Profile's extrapolation): `MODE_HOLD` the value,
# `MODE_ZERO` 0 past the end, `MODE_LOG` the log value plus the last segment's log
# slope past the end (exp taken by the caller), `MODE_INTEGRAL` the antiderivative's
# value less its value at t0, plus the held or zero ends, less the integral at 0.
MODE_HOLD = 0
MODE_ZERO = 1
MODE_LOG = 2
MODE_INTEGRAL = 3


@njit(cache=True)
def evaluate(x: np.ndarray, c: np.ndarray, t: np.ndarray, mode: int, p1: float, p2: float,
             p3: float, p4: float, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """One profile on the times `t` into `out` (same size). `x` the breakpoints, `c`
    (K, n-1) the coefficients (highest power first). p1, p2, p3 by mode: MODE_LOG the
    log slope past the end (p1); MODE_INTEGRAL the antiderivative at t0 (p1), the
    value held before t0 (p2) and after the end (p3), the integral at 0 (p4)."""
    t0 = x[0]
    t1 = x[x.size - 1]
    n_interior = x.size - 2
    k_top = c.shape[0] - 1
    for j in range(t.size):
        tj = t[j]
        # np.maximum then np.minimum: the time kept on ties (-0.0 stays) and NaN.
        tc = tj
        if tc < t0:
            tc = t0
        if tc > t1:
            tc = t1
        # bisect right over the interior breakpoints (a NaN compares false: last piece).
        lo = 0
        hi = n_interior
        while lo < hi:
            mid = (lo + hi) >> 1
            if tc < x[1 + mid]:
                hi = mid
            else:
                lo = mid + 1
        s = tc - x[lo]
        res = c[k_top, lo] + 0.0
        z = s
        for k in range(k_top - 1, -1, -1):
            res += c[k, lo] * z
            if k:
                z = z * s
        if mode == MODE_ZERO:
            if tj > t1:
                res = 0.0
        elif mode == MODE_LOG:
            res = res + (p1 * (tj - t1) if tj > t1 else 0.0)
        elif mode == MODE_INTEGRAL:
            res = res - p1
            res = res + ((tj - t0) * p2 if tj < t0 else 0.0)
            res = res + ((tj - t1) * p3 if tj > t1 else 0.0)
            res = res - p4
        out[j] = res

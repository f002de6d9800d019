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
def evaluate_many(knots: np.ndarray, n_knots: np.ndarray, group: np.ndarray,
                  coefficients: np.ndarray, n_coefficients: np.ndarray, modes: np.ndarray,
                  params: np.ndarray, t: np.ndarray,
                  out: np.ndarray) -> None:  # pragma: no cover - compiled
    """Profiles on the times `t` in one pass, into the rows of `out` (C, n): curve c
    with the breakpoints knots[group[c], :n_knots[group[c]]], the coefficients
    coefficients[c, :n_coefficients[c], :pieces] (highest power first), what follows
    by modes[c], and params[c] (p1..p4): MODE_LOG the log slope past the end (p1);
    MODE_INTEGRAL the antiderivative at t0 (p1), the value held before t0 (p2) and
    after the end (p3), the integral at 0 (p4). Curves of one group (adjacent, sharing
    their breakpoints) share the clamp and the piece search of each time."""
    n_curves = group.size
    n = t.size
    tc = np.empty(n)  # one group's clamped times and pieces at a time
    piece = np.empty(n, dtype=np.int64)
    first = 0
    while first < n_curves:  # group by group (its curves adjacent)
        g = group[first]
        last = first + 1
        while last < n_curves and group[last] == g:
            last += 1
        nk = n_knots[g]
        t0 = knots[g, 0]
        t1 = knots[g, nk - 1]
        for j in range(n):
            # np.maximum then np.minimum: the time kept on ties (-0.0) and NaN.
            tcj = t[j]
            if tcj < t0:
                tcj = t0
            if tcj > t1:
                tcj = t1
            # bisect right over the interior breakpoints (NaN: the last piece).
            lo = 0
            hi = nk - 2
            while lo < hi:
                mid = (lo + hi) >> 1
                if tcj < knots[g, 1 + mid]:
                    hi = mid
                else:
                    lo = mid + 1
            tc[j] = tcj
            piece[j] = lo
        for cv in range(first, last):
            c = coefficients[cv]
            k_top = n_coefficients[cv] - 1
            mode = modes[cv]
            p1, p2, p3, p4 = params[cv, 0], params[cv, 1], params[cv, 2], params[cv, 3]
            row = out[cv]
            for j in range(n):
                lo = piece[j]
                s = tc[j] - knots[g, lo]
                res = c[k_top, lo] + 0.0
                z = s
                if k_top == 3:  # the cubic and its antiderivative written out (faster)
                    res += c[2, lo] * z
                    z = z * s
                    res += c[1, lo] * z
                    z = z * s
                    res += c[0, lo] * z
                elif k_top == 4:
                    res += c[3, lo] * z
                    z = z * s
                    res += c[2, lo] * z
                    z = z * s
                    res += c[1, lo] * z
                    z = z * s
                    res += c[0, lo] * z
                else:
                    for k in range(k_top - 1, -1, -1):
                        res += c[k, lo] * z
                        if k:
                            z = z * s
                tj = t[j]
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
                row[j] = res
        first = last

"""The monotone piecewise-cubic interpolant (PCHIP) in numpy, with scipy's arithmetic.

Why not `scipy.interpolate.PchipInterpolator` itself: importing scipy.interpolate loads
scipy.special, scipy.optimize and scipy.linalg, about 0.2-0.5 s of CPU, more than a
60 s two-body run of `burnout simulate` computes (docs/benchmarks.md). The profiles of
every vehicle need only this one interpolant, so it is here: the same derivative
estimates (Fritsch-Carlson weighted harmonic means with the one-sided three-point ends
of Moler's pchiptx), the same local power-basis coefficients and the same evaluation
order as scipy's PPoly (the terms c_k s^k added from the constant up, s^k by repeated
multiplication), so its values, derivative and antiderivative equal scipy's bit for bit
(tests/test_pchip.py checks that against scipy on the vehicles' tables and random data).

Breakpoints `x` strictly ascending (at least 2); values `y` of shape (n,) or (n, m)
along axis 0. Outside [x[0], x[-1]] the first or last cubic is extrapolated (scipy's
`extrapolate=True`); a NaN time gives NaN.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


class Pchip:
    """A piecewise polynomial in the local power basis: on [x[i], x[i+1]],
    p(t) = sum_k c[K-1-k, i] (t - x[i])^k (scipy's PPoly layout, highest power first)."""

    __slots__ = ("c", "x")

    def __init__(self, x: ArrayLike, y: ArrayLike | None = None, *,
                 coefficients: Array | None = None) -> None:
        xa = np.ascontiguousarray(x, dtype=float)
        if xa.ndim != 1 or xa.size < 2:
            raise ValueError("PCHIP needs a 1-D array of at least 2 breakpoints")
        if not np.all(np.isfinite(xa)) or np.any(np.diff(xa) <= 0):
            raise ValueError("PCHIP breakpoints must be finite and strictly ascending")
        self.x = xa
        if coefficients is not None:
            self.c = np.ascontiguousarray(coefficients, dtype=float)
            return
        ya = np.asarray(y, dtype=float)
        if ya.shape[:1] != xa.shape:
            raise ValueError("PCHIP values must have one row per breakpoint")
        if not np.all(np.isfinite(ya)):
            raise ValueError("PCHIP values must be finite")
        dk = _derivatives(xa, ya)
        # CubicHermiteSpline's coefficients, term for term.
        dx = np.diff(xa).reshape((xa.size - 1,) + (1,) * (ya.ndim - 1))
        slope = np.diff(ya, axis=0) / dx
        t = (dk[:-1] + dk[1:] - 2 * slope) / dx
        self.c = np.ascontiguousarray(
            np.stack((t / dx, (slope - dk[:-1]) / dx - t, dk[:-1], ya[:-1])))

    def __call__(self, t_s: ArrayLike) -> Array:
        """Values at `t_s`: shape t_s.shape + the values' trailing shape."""
        t = np.asarray(t_s, dtype=float)
        flat = t.ravel()
        x, c = self.x, self.c
        i = _pieces(x, flat)
        s = flat - x.take(i)
        if c.ndim > 2:
            s = s.reshape(s.shape + (1,) * (c.ndim - 2))
        # scipy's evaluate_poly1: res = 0; res += c_k z; z *= s, from the constant term up.
        # Every coefficient row gathered in one indexing (few numpy calls: the real-time
        # Stepper calls this on a few dozen nodes at a time, where calls are the cost).
        cc = c.take(i, axis=1)  # (take is several times faster than c[:, i] here)
        res = cc[-1] + 0.0  # 0 + c: a -0.0 constant becomes +0.0, as there
        z = s
        for k in range(c.shape[0] - 2, -1, -1):
            res += cc[k] * z
            if k:
                z = z * s
        return res.reshape(t.shape + c.shape[2:])

    def derivative(self) -> Pchip:
        """The first derivative, itself a piecewise polynomial (PPoly.derivative)."""
        k = self.c.shape[0]
        factor = np.arange(k - 1, 0, -1, dtype=float)  # poch(k-1 .. 1, 1)
        c2 = self.c[:-1].copy()
        c2 *= factor.reshape((k - 1,) + (1,) * (c2.ndim - 1))
        return Pchip(self.x, coefficients=c2)

    def antiderivative(self) -> Pchip:
        """The antiderivative that is 0 at x[0] and continuous (PPoly.antiderivative:
        each interval's constant is the previous piece's value at its end)."""
        k = self.c.shape[0]
        c2 = np.zeros((k + 1, *self.c.shape[1:]))
        c2[:-1] = self.c
        factor = np.arange(k, 0, -1, dtype=float)  # poch(k .. 1, 1)
        c2[:-1] /= factor.reshape((k,) + (1,) * (c2.ndim - 1))
        x = self.x
        # fix_continuity, order 0: sequential, each constant from the piece before it.
        for ip in range(1, x.size - 1):
            s = x[ip] - x[ip - 1]
            res = 0.0 + c2[-1, ip - 1]
            z = s
            for kk in range(k - 1, -1, -1):
                res = res + c2[kk, ip - 1] * z
                if kk:
                    z = z * s
            c2[-1, ip] = res
        return Pchip(x, coefficients=c2)


def _pieces(x: Array, t: Array) -> NDArray[np.intp]:
    """The piece of each time: i with x[i] <= t < x[i+1], the first and last pieces
    extended past the ends (scipy's find_interval), i.e. the number of interior
    breakpoints at or below t. Ascending times (an integrator's nodes, a sample grid) are
    counted in two passes over them instead of a binary search per time."""
    if t.size > 64 and bool(np.all(t[1:] >= t[:-1])):  # False with a NaN
        first = np.searchsorted(t, x[1:-1], side="left")  # first time at or past each
        # Piece p covers the times from first[p-1] to first[p]: its index repeated
        # that many times (one pass; a bincount and cumsum took 6x longer).
        counts = np.diff(first, prepend=0, append=t.size)
        return np.repeat(np.arange(x.size - 1), counts)
    # The count itself: one search over the interior breakpoints (a NaN sorts last,
    # into the last piece, where its value is NaN), no clipping of the piece index.
    return np.searchsorted(x[1:-1], t, side="right")


def _derivatives(x: Array, y: Array) -> Array:
    """PchipInterpolator._find_derivatives: the slopes at the breakpoints."""
    shape = y.shape
    xv = x.reshape((x.size,) + (1,) * max(y.ndim - 1, 1))
    yv = y if y.ndim > 1 else y[:, None]
    hk = xv[1:] - xv[:-1]
    mk = (yv[1:] - yv[:-1]) / hk
    if yv.shape[0] == 2:  # two points: the straight line
        dk = np.zeros_like(yv)
        dk[0] = mk
        dk[1] = mk
        return dk.reshape(shape)
    smk = np.sign(mk)
    condition = (smk[1:] != smk[:-1]) | (mk[1:] == 0) | (mk[:-1] == 0)
    w1 = 2 * hk[1:] + hk[:-1]
    w2 = hk[1:] + 2 * hk[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):  # excluded by `condition`
        whmean = (w1 / mk[:-1] + w2 / mk[1:]) / (w1 + w2)
    dk = np.zeros_like(yv)
    dk[1:-1][condition] = 0.0
    dk[1:-1][~condition] = 1.0 / whmean[~condition]
    dk[0] = _edge(hk[0], hk[1], mk[0], mk[1])
    dk[-1] = _edge(hk[-1], hk[-2], mk[-1], mk[-2])
    return dk.reshape(shape)


def _edge(h0: Array, h1: Array, m0: Array, m1: Array) -> Array:
    """One-sided three-point end slope, kept shape-preserving (Moler, pchiptx.m)."""
    d = ((2 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    mask = np.sign(d) != np.sign(m0)
    mask2 = (np.sign(m0) != np.sign(m1)) & (np.abs(d) > 3. * np.abs(m0))
    mmm = (~mask) & mask2
    d[mask] = 0.
    d[mmm] = 3. * m0[mmm]
    return d

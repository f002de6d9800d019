"""Tabulated functions of time: the paper's coefficient curves (Table 1, f1, roll rate).

Inside the table, values are interpolated by a monotone cubic (PCHIP): it keeps the
shape of the tabulated data (no overshoot) and is continuously differentiable, so a
fourth-order integrator keeps close to its order across breakpoints (sim.pchip: scipy's
PchipInterpolator arithmetic without importing scipy.interpolate). Positive decaying
quantities are interpolated in log space and, past the last point, extrapolated
exponentially: air density, which drives them, falls exponentially with altitude.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.pchip import Pchip

Extrapolation = Literal["hold", "zero", "exponential"]


@dataclass(frozen=True)
class Profile:
    """A function of time given by a table.

    `time_s` ascending; `values` in SI units. `extrapolate` says what happens after the
    last point: hold the last value, drop to zero, or continue the last segment's
    exponential decay (only for strictly positive or strictly negative values).
    Before the first point the first value is held.
    """

    time_s: tuple[float, ...]
    values: tuple[float, ...]
    extrapolate: Extrapolation = "hold"
    _interp: Pchip | None = field(default=None, repr=False, compare=False)
    _log_sign: float = field(default=0.0, repr=False, compare=False)
    _anti: Pchip | None = field(default=None, repr=False, compare=False)
    _deriv: Pchip | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        t = np.asarray(self.time_s, dtype=float)
        v = np.asarray(self.values, dtype=float)
        if t.ndim != 1 or t.shape != v.shape or t.size < 1:
            raise ValueError("profile needs equal-length, non-empty time and value lists")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise ValueError("profile times must be strictly ascending")
        if self.extrapolate == "exponential":
            if not (np.all(v > 0) or np.all(v < 0)) or t.size < 2:
                raise ValueError("exponential extrapolation needs >= 2 values of one sign")
            sign = float(np.sign(v[0]))
            object.__setattr__(self, "_log_sign", sign)
            interp = Pchip(t, np.log(sign * v))
        elif t.size > 1:
            interp = Pchip(t, v)
        else:
            interp = None
        object.__setattr__(self, "_interp", interp)
        # The derivative's polynomial once (it was rebuilt at every call).
        object.__setattr__(self, "_deriv", None if interp is None else interp.derivative())
        if interp is not None and self.extrapolate != "exponential":
            object.__setattr__(self, "_anti", interp.antiderivative())

    @classmethod
    def constant(cls, value: float) -> Profile:
        """A profile equal to `value` at all times."""
        return cls((0.0,), (float(value),), "hold")

    def scaled(self, factor: float) -> Profile:
        """The same profile multiplied by `factor` (factor may not be zero for exponential)."""
        return Profile(self.time_s, tuple(factor * v for v in self.values), self.extrapolate)

    def __call__(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """Evaluate at times `t_s` (s); returns an array of the same shape."""
        t = np.asarray(t_s, dtype=float)
        t0, t1 = self.time_s[0], self.time_s[-1]
        if self._interp is None:
            out = np.full_like(t, self.values[0])
            if self.extrapolate == "zero":
                out = np.where(t > t1, 0.0, out)
            return out
        # np.maximum/np.minimum: np.clip's values (NaN stays NaN) without its
        # per-call argument handling, a few us on the real-time Stepper's small arrays.
        tc = np.minimum(np.maximum(t, t0), t1)
        if self.extrapolate == "exponential":
            # Past the end, continue the log-linear trend of the last segment.
            ts, vs = self.time_s, self.values
            slope = (np.log(abs(vs[-1])) - np.log(abs(vs[-2]))) / (ts[-1] - ts[-2])
            logv = self._interp(tc) + np.where(t > t1, slope * (t - t1), 0.0)
            return self._log_sign * np.exp(logv)
        out = self._interp(tc)
        if self.extrapolate == "zero":
            out = np.where(t > t1, 0.0, out)
        return np.asarray(out, dtype=float)

    def derivative(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """The time derivative (profile units per s): zero where the profile is held."""
        t = np.asarray(t_s, dtype=float)
        if self._interp is None:
            return np.zeros_like(t)
        inside = (t >= self.time_s[0]) & (t <= self.time_s[-1])
        tc = np.minimum(np.maximum(t, self.time_s[0]), self.time_s[-1])
        d = self._deriv(tc) if self._deriv is not None else self._interp.derivative()(tc)
        if self.extrapolate == "exponential":
            return np.where(inside, d * self(t), 0.0)  # interpolated in log space
        return np.where(inside, d, 0.0)

    def integral(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """The integral of the profile from 0 to `t_s` (profile units times s).

        Exact for the interpolant inside the table (PCHIP antiderivative); outside it,
        the held or zero value integrates exactly. Not available for exponential profiles.
        """
        if self.extrapolate == "exponential":
            raise ValueError("integral of an exponential profile is not provided")
        t = np.asarray(t_s, dtype=float)
        if self._interp is None:
            v = self.values[0]
            if self.extrapolate == "zero":
                return v * np.clip(t, None, self.time_s[-1])
            return v * t
        return self._primitive(t) - self._primitive(np.zeros(1))[0]

    def _primitive(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """The integral from t0 to `x` (a PCHIP profile's, not exponential)."""
        anti = self._anti
        assert anti is not None
        t0, t1 = self.time_s[0], self.time_s[-1]
        xc = np.clip(x, t0, t1)
        inner = anti(xc) - anti(t0)
        before = np.where(x < t0, (x - t0) * self.values[0], 0.0)
        after_value = 0.0 if self.extrapolate == "zero" else self.values[-1]
        after = np.where(x > t1, (x - t1) * after_value, 0.0)
        return inner + before + after

    def compiled(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """`self(t_s)` by the compiled kernel (`compiled_tables`: the same numbers)."""
        return compiled_tables(t_s, ((self, False),))[0]

    def compiled_integral(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """`integral(t_s)` by the compiled kernel (`compiled_tables`: the same numbers)."""
        return compiled_tables(t_s, ((self, True),))[0]


def compiled_tables(t_s: ArrayLike, curves: Sequence[tuple[Profile, bool]],
                    ) -> list[NDArray[np.float64]]:
    """Each profile's values (False) or integral (True) on the times `t_s`, by one call of
    the compiled kernel (sim.pchip_kernel: one pass over the times, the piece search
    shared by profiles of the same breakpoints) for the structured batch route's long
    tables: the numbers of `Profile.__call__` and `Profile.integral` bit for bit
    (tests/test_pchip_kernel.py). The numpy evaluation where numba is absent, and for
    constant profiles."""
    from sim import pchip_kernel as kernel

    t = np.asarray(t_s, dtype=float)
    results: list[NDArray[np.float64] | None] = [None] * len(curves)
    packed: list[tuple[int, int, Pchip, int, tuple[float, float, float, float]]] = []
    groups: dict[bytes, int] = {}
    for i, (p, integral) in enumerate(curves):
        poly = p._anti if integral else p._interp
        if not kernel.COMPILED or poly is None:
            results[i] = p.integral(t) if integral else p(t)
            continue
        g = groups.setdefault(poly.x.tobytes(), len(groups))
        params = (0.0, 0.0, 0.0, 0.0)
        if integral:
            mode = kernel.MODE_INTEGRAL
            after_value = 0.0 if p.extrapolate == "zero" else p.values[-1]
            params = (float(poly(p.time_s[0])), p.values[0], after_value,
                      float(p._primitive(np.zeros(1))[0]))
        elif p.extrapolate == "exponential":
            mode = kernel.MODE_LOG
            ts, vs = p.time_s, p.values
            slope = (np.log(abs(vs[-1])) - np.log(abs(vs[-2]))) / (ts[-1] - ts[-2])
            params = (float(slope), 0.0, 0.0, 0.0)
        else:
            mode = kernel.MODE_ZERO if p.extrapolate == "zero" else kernel.MODE_HOLD
        packed.append((g, i, poly, mode, params))
    if packed:
        packed.sort(key=lambda e: e[0])  # a group's curves adjacent (stable: by curve)
        knots = np.zeros((len(groups), max(e[2].x.size for e in packed)))
        n_knots = np.zeros(len(groups), dtype=np.int64)
        for g, _, poly, _, _ in packed:
            knots[g, : poly.x.size] = poly.x
            n_knots[g] = poly.x.size
        n_pieces = max(e[2].c.shape[1] for e in packed)
        coefficients = np.zeros((len(packed), max(e[2].c.shape[0] for e in packed), n_pieces))
        for row, (_, _, poly, _, _) in enumerate(packed):
            coefficients[row, : poly.c.shape[0], : poly.c.shape[1]] = poly.c
        flat = np.ascontiguousarray(t.ravel())
        out = np.empty((len(packed), flat.size))
        kernel.evaluate_many(
            knots, n_knots, np.array([e[0] for e in packed], dtype=np.int64), coefficients,
            np.array([e[2].c.shape[0] for e in packed], dtype=np.int64),
            np.array([e[3] for e in packed], dtype=np.int64),
            np.array([e[4] for e in packed], dtype=float).reshape(len(packed), 4), flat, out)
        for row, (_, i, _, mode, _) in enumerate(packed):
            r = out[row]
            if mode == kernel.MODE_LOG:  # numpy's exp, as Profile.__call__ (not libm's bits)
                r = curves[i][0]._log_sign * np.exp(r)
            results[i] = r.reshape(t.shape)
    return [r for r in results if r is not None]

"""Tabulated functions of time: the paper's coefficient curves (Table 1, f1, roll rate).

Inside the table, values are interpolated by a monotone cubic (PCHIP): it keeps the
shape of the tabulated data (no overshoot) and is continuously differentiable, so a
fourth-order integrator keeps close to its order across breakpoints (sim.pchip: scipy's
PchipInterpolator arithmetic without importing scipy.interpolate). Positive decaying
quantities are interpolated in log space and, past the last point, extrapolated
exponentially: air density, which drives them, falls exponentially with altitude.
"""

from __future__ import annotations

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
        """`self(t_s)` by the compiled kernel (sim.pchip_kernel: one pass over the times,
        the same numbers bit for bit), for the structured batch route's long tables;
        the numpy evaluation where numba is absent or the profile is a constant."""
        from sim import pchip_kernel as kernel

        t = np.asarray(t_s, dtype=float)
        interp = self._interp
        if not kernel.COMPILED or interp is None:
            return self(t)
        flat = np.ascontiguousarray(t.ravel())
        out = np.empty(flat.size)
        if self.extrapolate == "exponential":
            ts, vs = self.time_s, self.values
            slope = (np.log(abs(vs[-1])) - np.log(abs(vs[-2]))) / (ts[-1] - ts[-2])
            kernel.evaluate(interp.x, interp.c, flat, kernel.MODE_LOG, float(slope), 0.0,
                            0.0, 0.0, out)
            return (self._log_sign * np.exp(out)).reshape(t.shape)  # numpy's exp, as there
        mode = kernel.MODE_ZERO if self.extrapolate == "zero" else kernel.MODE_HOLD
        kernel.evaluate(interp.x, interp.c, flat, mode, 0.0, 0.0, 0.0, 0.0, out)
        return out.reshape(t.shape)

    def compiled_integral(self, t_s: ArrayLike) -> NDArray[np.float64]:
        """`integral(t_s)` by the compiled kernel (as `compiled`: the same numbers)."""
        from sim import pchip_kernel as kernel

        anti = self._anti
        if not kernel.COMPILED or anti is None:
            return self.integral(t_s)
        t = np.asarray(t_s, dtype=float)
        flat = np.ascontiguousarray(t.ravel())
        out = np.empty(flat.size)
        after_value = 0.0 if self.extrapolate == "zero" else self.values[-1]
        kernel.evaluate(anti.x, anti.c, flat, kernel.MODE_INTEGRAL,
                        float(anti(self.time_s[0])), self.values[0], after_value,
                        float(self._primitive(np.zeros(1))[0]), out)
        return out.reshape(t.shape)

"""Distributions of scenario fields and the Gaussian copula of correlated draws.

``FIELD=DIST`` on the command line, DIST one of:

- ``normal(mean, sd)``: Gaussian;
- ``uniform(lo, hi)``: uniform on [lo, hi);
- ``lognormal(mu, sigma)``: exp of a Gaussian with mean `mu` and standard deviation
  `sigma` (the parameters of the *underlying normal*, as numpy's): median exp(mu);
- ``[a, b, c]``: one of the listed values, each equally likely (``[true, false]`` for a
  bool field);
- ``bernoulli(p)``: a bool field, true with probability p.

Each distribution draws from a `numpy.random.Generator` passed in (`draw`), or maps a
standard-normal quantile through its inverse CDF (`from_normal`): the copula. Correlated
draws (`correlated_normals`): one standard normal per field from the same Generator,
correlated with the Cholesky factor of the matrix of the correlations, each then mapped
through its field's inverse CDF. RHO is the correlation of those latent normals: exactly
the Pearson correlation of two normal fields, about the rank correlation of others
(Spearman = (6/pi) asin(RHO/2)).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy import stats

Array = NDArray[np.float64]


class DistributionError(ValueError):
    """A malformed distribution; the caller adds the flag and field to the message."""


# ---------------------------------------------------------------------------------------
# Distributions


@dataclass(frozen=True)
class Normal:
    """Gaussian with mean `mean` and standard deviation `sd` (field units)."""

    mean: float
    sd: float

    def draw(self, rng: np.random.Generator) -> float:
        return float(rng.normal(self.mean, self.sd))

    def from_normal(self, z: float) -> float:
        return self.mean + self.sd * z

    def text(self) -> str:
        return f"normal({self.mean!r}, {self.sd!r})"


@dataclass(frozen=True)
class Uniform:
    """Uniform on [lo, hi) (field units)."""

    lo: float
    hi: float

    def draw(self, rng: np.random.Generator) -> float:
        return float(rng.uniform(self.lo, self.hi))

    def from_normal(self, z: float) -> float:
        return self.lo + (self.hi - self.lo) * float(stats.norm.cdf(z))

    def text(self) -> str:
        return f"uniform({self.lo!r}, {self.hi!r})"


@dataclass(frozen=True)
class LogNormal:
    """exp(N(mu, sigma^2)): `mu`, `sigma` are the mean and sd of the underlying normal."""

    mu: float
    sigma: float

    def draw(self, rng: np.random.Generator) -> float:
        return float(rng.lognormal(self.mu, self.sigma))

    def from_normal(self, z: float) -> float:
        return math.exp(self.mu + self.sigma * z)

    def text(self) -> str:
        return f"lognormal({self.mu!r}, {self.sigma!r})"


@dataclass(frozen=True)
class Choice:
    """One of `values`, each with probability 1/len(values)."""

    values: tuple[float | bool, ...]

    def draw(self, rng: np.random.Generator) -> float | bool:
        return self.values[int(rng.integers(len(self.values)))]

    def from_normal(self, z: float) -> float | bool:
        k = int(float(stats.norm.cdf(z)) * len(self.values))
        return self.values[min(k, len(self.values) - 1)]

    def text(self) -> str:
        return "[" + ", ".join(_value_text(v) for v in self.values) + "]"


@dataclass(frozen=True)
class Bernoulli:
    """True with probability `p` (bool fields)."""

    p: float

    def draw(self, rng: np.random.Generator) -> bool:
        return bool(rng.random() < self.p)

    def from_normal(self, z: float) -> bool:
        return bool(float(stats.norm.cdf(z)) < self.p)

    def text(self) -> str:
        return f"bernoulli({self.p!r})"


Distribution = Normal | Uniform | LogNormal | Choice | Bernoulli


def _value_text(v: float | bool) -> str:
    return ("true" if v else "false") if isinstance(v, bool) else repr(v)


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise DistributionError(f"expected a number, got {text.strip()!r}") from None
    if not math.isfinite(v):
        raise DistributionError(f"expected a finite number, got {text.strip()!r}")
    return v


_CALL = re.compile(r"^\s*([a-z]+)\s*\((.*)\)\s*$")
_ARITY = {"normal": 2, "uniform": 2, "lognormal": 2, "bernoulli": 1}


def parse_distribution(text: str) -> Distribution:
    """A distribution from its text: ``normal(1, 0.1)``, ``[a, b]``, ... (see the module)."""
    s = text.strip()
    if s.startswith("[") and s.endswith("]"):
        items = [x.strip() for x in s[1:-1].split(",")]
        if not items or any(not x for x in items):
            raise DistributionError(f"expected a list of values like [1, 2, 3], got {s!r}")
        if all(x.lower() in ("true", "false") for x in items):
            return Choice(tuple(x.lower() == "true" for x in items))
        return Choice(tuple(_number(x) for x in items))
    m = _CALL.match(s)
    if m is None or m.group(1) not in _ARITY:
        raise DistributionError(
            f"expected normal(mean, sd), uniform(lo, hi), lognormal(mu, sigma), "
            f"bernoulli(p) or a list [a, b, ...], got {s!r}")
    name, args = m.group(1), [a for a in m.group(2).split(",")]
    if len(args) != _ARITY[name] or any(not a.strip() for a in args):
        raise DistributionError(f"{name} takes {_ARITY[name]} number(s), got {s!r}")
    a = [_number(x) for x in args]
    if name == "normal":
        if a[1] < 0:
            raise DistributionError(f"normal: sd must be >= 0, got {s!r}")
        return Normal(a[0], a[1])
    if name == "uniform":
        if not a[1] > a[0]:
            raise DistributionError(f"uniform: expected lo < hi, got {s!r}")
        return Uniform(a[0], a[1])
    if name == "lognormal":
        if a[1] < 0:
            raise DistributionError(f"lognormal: sigma must be >= 0, got {s!r}")
        return LogNormal(a[0], a[1])
    if not 0.0 <= a[0] <= 1.0:
        raise DistributionError(f"bernoulli: expected 0 <= p <= 1, got {s!r}")
    return Bernoulli(a[0])



def correlated_normals(cholesky: Array, rng: np.random.Generator) -> Array:
    """One standard normal per field from `rng`, correlated by the lower Cholesky factor
    `cholesky` of their correlation matrix (Gaussian copula)."""
    return cholesky @ rng.standard_normal(cholesky.shape[0])

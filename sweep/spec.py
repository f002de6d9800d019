"""A sweep's definition: which scenario fields vary, how, how many runs, the seed.

`make_spec` parses ``FIELD=DIST`` texts (`parse_vary`, `sweep.distributions`) and
``A,B=RHO`` correlations (`parse_correlation`) against a base scenario. Float fields
take any numeric distribution; int fields take them too, rounded to the nearest integer;
bool fields take a list of true/false or bernoulli(p). Run i draws its values from
``numpy.random.default_rng(numpy.random.SeedSequence([seed, i]))``, one value per
varied field in the order the fields are given (`draw`): run i has the same parameters
whichever chunk, worker or resumed session computes it.

Errors are one-line `InputError`s naming the field and the input it came from. The
inputs are named as the caller calls them (`Origins`: the CLI passes its flags, the
default names are the parameters' own).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import cast

import numpy as np
from numpy.typing import NDArray

from sim.errors import InputError
from sim.scenario import Scenario
from sweep.distributions import (
    Bernoulli,
    Choice,
    Distribution,
    DistributionError,
    correlated_normals,
    parse_distribution,
)

Array = NDArray[np.float64]

# Fields a sweep may not vary: the time grid is shared by every run of a batch.
FIXED_FIELDS = ("duration_s", "rate_hz")


@dataclass(frozen=True)
class Origins:
    """How the caller names each input of a sweep in error messages (the CLI: its
    flags, e.g. ``Origins(n="--n", vary="--vary", ...)``); the defaults are the names
    of the parameters and scenario fields."""

    n: str = "n"
    seed: str = "seed"
    vary: str = "vary"
    correlate: str = "correlate"
    duration_s: str = "duration_s"
    rate_hz: str = "rate_hz"
    out: str = "out"
    chunk: str = "chunk"
    scheduler: str = "scheduler"


@dataclass(frozen=True)
class Vary:
    """One varied scenario field and its distribution. `kind` is the field's type."""

    field: str
    distribution: Distribution
    kind: str  # "float", "int" or "bool"

    def text(self) -> str:
        """Canonical ``FIELD=DIST`` (what a results file stores as the definition)."""
        return f"{self.field}={self.distribution.text()}"

    def draw(self, rng: np.random.Generator) -> float | int | bool:
        return self._typed(self.distribution.draw(rng))

    def from_normal(self, z: float) -> float | int | bool:
        """The value at standard-normal quantile `z` (inverse CDF: correlated draws)."""
        return self._typed(self.distribution.from_normal(z))

    def _typed(self, v: float | bool) -> float | int | bool:
        if self.kind == "int":
            return int(np.rint(v))
        if self.kind == "float":
            return float(v)
        return bool(v)


def parse_vary(text: str, origin: str = "vary", origins: Origins | None = None) -> Vary:
    """``FIELD=DIST`` -> Vary; errors are one-line InputErrors naming `origin` and the field
    (and, for a field shared by every run, where to set it: `origins`)."""
    key, sep, dist_text = text.partition("=")
    key = key.strip()
    if not sep or not key:
        raise InputError(f"{origin}: expected FIELD=DISTRIBUTION, got {text!r}")
    known = {f.name: str(f.type) for f in fields(Scenario)}
    if key not in known:
        raise InputError(f"{origin}: unknown scenario field '{key}' "
                         f"(known: {', '.join(sorted(known))})")
    if key in FIXED_FIELDS:
        raise InputError(f"{origin}: field '{key}' is shared by every run: "
                         f"set it with {getattr(origins or Origins(), key)}")
    kind = known[key]
    if kind not in ("float", "int", "bool"):
        raise InputError(f"{origin}: field '{key}' is not numeric or bool ({kind}): "
                         "it cannot be varied")
    try:
        dist = parse_distribution(dist_text)
    except DistributionError as exc:
        raise InputError(f"{origin}: field '{key}': {exc}") from None
    is_bool_dist = isinstance(dist, Bernoulli) or (
        isinstance(dist, Choice) and all(isinstance(v, bool) for v in dist.values))
    if (kind == "bool") != is_bool_dist:
        want = ("[true, false] or bernoulli(p)" if kind == "bool"
                else "a numeric distribution (bernoulli and true/false lists are for bool fields)")
        raise InputError(f"{origin}: field '{key}' ({kind}): expected {want}, "
                         f"got {dist_text.strip()!r}")
    return Vary(key, dist, kind)


# ---------------------------------------------------------------------------------------
# The sweep and its draws


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: `n` runs of `base` (duration and rate already applied) with `varies` drawn.

    `seed` >= 0 seeds every draw; `label` names the scenario (packaged name or file).
    """

    base: Scenario
    varies: tuple[Vary, ...]
    n: int
    seed: int
    label: str
    # Rank-style (Gaussian copula) correlations between varied fields: ((a, b, rho), ...).
    correlations: tuple[tuple[str, str, float], ...] = ()
    # How the caller names its inputs in errors (not part of the definition).
    origins: Origins = dataclasses.field(default_factory=Origins, compare=False)
    # Each run flies its own trajectory (sweep.trajectory): launch fields varied, or a
    # flight scenario; its results carry the trajectory metrics too.
    trajectory: bool = False

    def definition(self) -> dict[str, object]:
        """What identifies the sweep's results (stored with them; compared on resume)."""
        out: dict[str, object] = {
            "format": "burnout-sweep/1",
            "scenario": self.label,
            "scenario_fields": dataclasses.asdict(self.base),
            "n": self.n,
            "vary": [v.text() for v in self.varies],
            "seed": self.seed,
            "duration_s": self.base.duration_s,
            "rate_hz": self.base.rate_hz,
        }
        if self.correlations:  # absent otherwise: files of uncorrelated sweeps stay as they were
            out["correlate"] = [f"{a},{b}={rho!r}" for a, b, rho in self.correlations]
        if self.trajectory:  # likewise: files of the other sweeps stay as they were
            from sweep.trajectory import TRAJECTORY_METRIC_NAMES

            out["trajectory_metrics"] = list(TRAJECTORY_METRIC_NAMES)
        if self.two_body:  # each body's cone and the bend (sweep.twobody)
            from sweep.twobody import TWO_BODY_METRIC_NAMES

            out["two_body_metrics"] = list(TWO_BODY_METRIC_NAMES)
        return out

    @property
    def two_body(self) -> bool:
        """Whether runs may have the payload on its joint (`two_body` on, or varied)."""
        return not self.trajectory and (self.base.two_body
                                        or any(v.field == "two_body" for v in self.varies))

    @property
    def extra_metrics(self) -> tuple[str, ...]:
        """Metric columns beyond `sweep.metrics.METRIC_NAMES` (the trajectory's, the two
        bodies')."""
        out: tuple[str, ...] = ()
        if self.trajectory:
            from sweep.trajectory import TRAJECTORY_METRIC_NAMES

            out += TRAJECTORY_METRIC_NAMES
        if self.two_body:
            from sweep.twobody import TWO_BODY_METRIC_NAMES

            out += TWO_BODY_METRIC_NAMES
        return out

    @property
    def cholesky(self) -> Array | None:
        """Lower Cholesky factor of the latent normals' correlation matrix (None: independent)."""
        if not self.correlations:
            return None
        pos = {v.field: k for k, v in enumerate(self.varies)}
        C = np.eye(len(self.varies))
        for a, b, rho in self.correlations:
            C[pos[a], pos[b]] = C[pos[b], pos[a]] = rho
        return cast(Array, np.linalg.cholesky(C))

    @property
    def varied_fields(self) -> tuple[str, ...]:
        return tuple(v.field for v in self.varies)


def parse_correlation(text: str, fields_varied: Sequence[str],
                      origins: Origins | None = None) -> tuple[str, str, float]:
    """``A,B=RHO`` -> (A, B, rho); A and B must be varied fields, -1 < rho < 1."""
    o = origins or Origins()
    c = o.correlate
    pair, sep, value = text.partition("=")
    names = [x.strip() for x in pair.split(",")]
    if not sep or len(names) != 2 or not all(names):
        raise InputError(f"{c}: expected FIELD_A,FIELD_B=RHO, got {text!r}")
    for name in names:
        if name not in fields_varied:
            raise InputError(f"{c}: field '{name}' is not varied (add {o.vary} {name}=...)")
    if names[0] == names[1]:
        raise InputError(f"{c}: a field with itself: {text!r}")
    try:
        rho = float(value)
    except ValueError:
        raise InputError(f"{c}: expected a correlation, got {value.strip()!r}") from None
    if not -1.0 < rho < 1.0:
        raise InputError(f"{c}: expected -1 < rho < 1, got {value.strip()!r}")
    return names[0], names[1], rho


def make_spec(base: Scenario, vary_texts: Sequence[str], n: int, seed: int,
              label: str, correlate_texts: Sequence[str] = (),
              origins: Origins | None = None, trajectory: bool | None = None) -> SweepSpec:
    """Parse and check a sweep; InputError (one line, naming the input as `origins` calls
    it) when it is bad.

    `trajectory` (default: when `base` is a flight scenario or a launch field is varied)
    makes each run fly its own trajectory (`sweep.trajectory`). A flight scenario is swept
    by its burnout window: `base` with ``flight`` off, `duration_s` long from burnout."""
    o = origins or Origins()
    c = o.correlate
    if n <= 0:
        raise InputError(f"{o.n}: expected a number of runs > 0, got {n}")
    if seed < 0:
        raise InputError(f"{o.seed}: expected an integer >= 0, got {seed}")
    varies = tuple(parse_vary(t, o.vary, o) for t in vary_texts)
    seen: set[str] = set()
    for v in varies:
        if v.field in seen:
            raise InputError(f"{o.vary}: field '{v.field}' given twice")
        seen.add(v.field)
    names = [v.field for v in varies]
    corr = tuple(parse_correlation(t, names, o) for t in correlate_texts)
    pairs = [frozenset((a, b)) for a, b, _ in corr]
    if len(set(pairs)) != len(pairs):
        raise InputError(f"{c}: a pair of fields given twice")
    from sweep.trajectory import check_trajectory_sweep, wants_trajectory

    if trajectory is None:
        trajectory = wants_trajectory(base, names)
    if trajectory:
        base = dataclasses.replace(base, flight=False)
        check_trajectory_sweep(base, names, o)
    spec = SweepSpec(base, varies, n, seed, label, corr, o, trajectory)
    try:
        spec.cholesky  # noqa: B018 - the check: the matrix must be positive definite
    except np.linalg.LinAlgError:
        raise InputError(f"{c}: the correlations are not consistent (the matrix is not "
                         "positive definite)") from None
    return spec


def draw(spec: SweepSpec, index: int) -> dict[str, float | int | bool]:
    """Run `index`'s parameters: its own Generator, so any subset of runs draws the same."""
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, index]))
    L = spec.cholesky
    if L is None:
        return {v.field: v.draw(rng) for v in spec.varies}
    # Gaussian copula: correlated standard normals, each through its field's inverse CDF.
    z = correlated_normals(L, rng)
    return {v.field: v.from_normal(float(zk)) for v, zk in zip(spec.varies, z, strict=True)}


def run_scenario(spec: SweepSpec, index: int) -> Scenario:
    """Run `index`'s scenario (validated: a draw out of a field's range is an InputError)."""
    values = draw(spec, index)
    try:
        return spec.base.with_overrides(values, origin=f"{spec.origins.vary} (run {index})")  # type: ignore[arg-type]
    except InputError as exc:
        raise InputError(f"{exc}; narrow the distribution") from None


def check_draws(spec: SweepSpec) -> None:
    """Draw and validate every run's scenario up front, so a bad draw fails before any work."""
    for i in range(spec.n):
        run_scenario(spec, i)


"""Monte Carlo dispersion: distributions of scenario fields, seeded draws, batch runs, metrics.

The numeric core of ``burnout sweep`` (no file I/O, no dask: `replay.sweep_cluster`
schedules chunks of runs and `replay.dispersion_report` writes them).

Distributions (``FIELD=DIST`` on the command line, DIST one of):

- ``normal(mean, sd)``: Gaussian;
- ``uniform(lo, hi)``: uniform on [lo, hi);
- ``lognormal(mu, sigma)``: exp of a Gaussian with mean `mu` and standard deviation
  `sigma` (the parameters of the *underlying normal*, as numpy's): median exp(mu);
- ``[a, b, c]``: one of the listed values, each equally likely (``[true, false]`` for a
  bool field);
- ``bernoulli(p)``: a bool field, true with probability p.

Float fields take any of the numeric ones; int fields take them too, rounded to the
nearest integer; bool fields take a list of true/false or bernoulli(p). Run i draws its
values from ``numpy.random.default_rng(numpy.random.SeedSequence([seed, i]))``, one value
per varied field in the order the fields are given: run i has the same parameters
whichever chunk, worker or resumed session computes it.

Correlated draws (``A,B=RHO``, `parse_correlation`): a Gaussian copula. Each run draws
one standard normal per varied field from the same Generator, correlates them with the
Cholesky factor of the matrix of the RHOs (1 on the diagonal, 0 where none is given), and
maps each through its field's inverse CDF. RHO is the correlation of those latent
normals: exactly the Pearson correlation of two normal fields, about the rank
correlation of others (Spearman = (6/pi) asin(RHO/2)).

Per-run metrics (angles in deg, times in s, frequency in Hz; `RunMetrics`):

- ``peak_angle_deg``: the largest total angle sqrt(r2^2 + r3^2) over the run (the coning
  angle), and ``peak_time_s`` when it occurs;
- ``exit_angle_deg``: the total angle at the last sample. The run ends at `duration_s`
  (6 s by default, when f1 has fallen to a few per cent of its burnout value: the
  vehicle is leaving the sensible atmosphere), so this is the angle "as the vehicle
  leaves the atmosphere" in the paper's words, for the duration chosen;
- ``exceed_time_s``: the first time the total angle exceeds the 5 deg specification,
  linearly interpolated between samples (NaN if it never does). The total angle is the
  envelope of the pitch and yaw oscillations (their vector magnitude), so no separate
  envelope filter is needed;
- ``yaw_frequency_hz``: `sim.analysis.oscillation_frequency_hz` of the yaw angle at 2 s
  (zero crossings in a 1 s window), the figure the paper quotes (2.5 Hz rigid); NaN when
  the run is shorter than 2.5 s.

A run *fails* the specification when its peak total angle exceeds 5 deg.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, fields
from typing import Protocol

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from sim.analysis import oscillation_frequency_hz
from sim.errors import InputError
from sim.integrate import (
    Run,
    balancing_scale,
    chain,
    expm_batch,
    magnus_exponents,
    substeps_for,
)
from sim.model import AttitudeModel, Layout, build_model
from sim.scenario import Scenario
from sim.vehicle import Vehicle

Array = NDArray[np.float64]

SPEC_LIMIT_DEG = 5.0  # Nitehawk 9 flight specification: coning within +-5 deg (paper)
FREQUENCY_TIME_S = 2.0  # where the paper quotes the pitch frequency (2.5 Hz at 2 s)
# Bytes of step maps per exponentiation call (runs x steps x (d+1)^2 x 8); expm_batch holds
# a few times this in temporaries. Measured (benchmarks/bench_sweep.py): larger batches
# fall out of cache and run slower, and more runs per batch at a fixed budget means fewer
# samples per time chunk and more Python calls, so a few runs per batch is the best.
MAX_BATCH_BYTES = 4_000_000
RUNS_PER_BATCH = 8
# Fields a sweep may not vary: the time grid is shared by every run of a batch.
FIXED_FIELDS = {"duration_s": "--duration", "rate_hz": "--rate"}
# The fourth-order Magnus step's Gauss nodes and commutator weight (sim.integrate).
_C1 = 0.5 - math.sqrt(3.0) / 6.0
_C2 = 0.5 + math.sqrt(3.0) / 6.0
_COMM = math.sqrt(3.0) / 12.0
METRIC_NAMES = ("peak_angle_deg", "peak_time_s", "exit_angle_deg", "exceed_time_s",
                "yaw_frequency_hz")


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


def parse_vary(text: str, origin: str = "--vary") -> Vary:
    """``FIELD=DIST`` -> Vary; errors are one-line InputErrors naming `origin` and the field."""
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
                         f"set it with {FIXED_FIELDS[key]}")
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
        return np.linalg.cholesky(C)

    @property
    def varied_fields(self) -> tuple[str, ...]:
        return tuple(v.field for v in self.varies)


def parse_correlation(text: str, fields_varied: Sequence[str]) -> tuple[str, str, float]:
    """``A,B=RHO`` -> (A, B, rho); A and B must be varied fields, -1 < rho < 1."""
    pair, sep, value = text.partition("=")
    names = [x.strip() for x in pair.split(",")]
    if not sep or len(names) != 2 or not all(names):
        raise InputError(f"--correlate: expected FIELD_A,FIELD_B=RHO, got {text!r}")
    for name in names:
        if name not in fields_varied:
            raise InputError(f"--correlate: field '{name}' is not varied (add --vary {name}=...)")
    if names[0] == names[1]:
        raise InputError(f"--correlate: a field with itself: {text!r}")
    try:
        rho = float(value)
    except ValueError:
        raise InputError(f"--correlate: expected a correlation, got {value.strip()!r}") from None
    if not -1.0 < rho < 1.0:
        raise InputError(f"--correlate: expected -1 < rho < 1, got {value.strip()!r}")
    return names[0], names[1], rho


def make_spec(base: Scenario, vary_texts: Sequence[str], n: int, seed: int,
              label: str, correlate_texts: Sequence[str] = ()) -> SweepSpec:
    """Parse and check a sweep; InputError (one line, naming the flag) when it is bad."""
    if n <= 0:
        raise InputError(f"--n: expected a number of runs > 0, got {n}")
    if seed < 0:
        raise InputError(f"--seed: expected an integer >= 0, got {seed}")
    varies = tuple(parse_vary(t) for t in vary_texts)
    seen: set[str] = set()
    for v in varies:
        if v.field in seen:
            raise InputError(f"--vary: field '{v.field}' given twice")
        seen.add(v.field)
    names = [v.field for v in varies]
    corr = tuple(parse_correlation(t, names) for t in correlate_texts)
    pairs = [frozenset((a, b)) for a, b, _ in corr]
    if len(set(pairs)) != len(pairs):
        raise InputError("--correlate: a pair of fields given twice")
    spec = SweepSpec(base, varies, n, seed, label, corr)
    try:
        spec.cholesky  # noqa: B018 - the check: the matrix must be positive definite
    except np.linalg.LinAlgError:
        raise InputError("--correlate: the correlations are not consistent (the matrix is not "
                         "positive definite)") from None
    return spec


def draw(spec: SweepSpec, index: int) -> dict[str, float | int | bool]:
    """Run `index`'s parameters: its own Generator, so any subset of runs draws the same."""
    rng = np.random.default_rng(np.random.SeedSequence([spec.seed, index]))
    L = spec.cholesky
    if L is None:
        return {v.field: v.draw(rng) for v in spec.varies}
    # Gaussian copula: correlated standard normals, each through its field's inverse CDF.
    z = L @ rng.standard_normal(len(spec.varies))
    return {v.field: v.from_normal(float(zk)) for v, zk in zip(spec.varies, z, strict=True)}


def run_scenario(spec: SweepSpec, index: int) -> Scenario:
    """Run `index`'s scenario (validated: a draw out of a field's range is an InputError)."""
    values = draw(spec, index)
    try:
        return spec.base.with_overrides(values, origin=f"--vary (run {index})")  # type: ignore[arg-type]
    except InputError as exc:
        raise InputError(f"{exc}; narrow the distribution") from None


def check_draws(spec: SweepSpec) -> None:
    """Draw and validate every run's scenario up front, so a bad draw fails before any work."""
    for i in range(spec.n):
        run_scenario(spec, i)


# ---------------------------------------------------------------------------------------
# Batch integration


def integrate_batch(
    models: Sequence[AttitudeModel],
    duration_s: float,
    rate_hz: float,
    *,
    max_batch_bytes: int = MAX_BATCH_BYTES,
    runs_per_batch: int = RUNS_PER_BATCH,
) -> list[Run]:
    """`sim.integrate.integrate` for several models of one state layout, vectorised over runs.

    Runs go `runs_per_batch` at a time. Per time chunk: the Magnus exponents of every run
    of the batch (`magnus_exponents`, one call per run, vectorised over time), one
    `expm_batch` over all those runs' steps, the substeps of each sample folded, then
    every run chained at once (`sim.integrate.chain` with a run axis). A chunk holds at
    most `max_batch_bytes` of step maps. The same numbers as `integrate` up to rounding
    (tests: 1e-12 relative).
    """
    if not (duration_s > 0 and rate_hz > 0):
        raise ValueError("duration_s and rate_hz must be positive")
    if not models:
        return []
    layout = models[0].layout
    if any(m.layout != layout for m in models):
        raise ValueError("integrate_batch needs models of one state layout")
    if len(models) > runs_per_batch:
        return [run for k in range(0, len(models), runs_per_batch)
                for run in integrate_batch(models[k : k + runs_per_batch], duration_s, rate_hz,
                                           max_batch_bytes=max_batch_bytes,
                                           runs_per_batch=runs_per_batch)]
    R, m = len(models), layout.dim + 1
    dt = 1.0 / rate_hz
    n_samples = round(duration_s * rate_hz)
    sub = substeps_for(dt)
    h = dt / sub
    z = np.stack([np.append(mod.initial_state(), 1.0) for mod in models])
    states = np.empty((R, n_samples + 1, m - 1))
    states[:, 0] = z[:, :-1]
    per_chunk = max(1, min(20000 // sub, max_batch_bytes // (8 * m * m * sub * R)))
    done = 0
    while done < n_samples:
        count = min(per_chunk, n_samples - done)
        t0 = np.arange(done * sub, (done + count) * sub) * h
        omega = np.concatenate([magnus_exponents(mod, t0, h) for mod in models])
        maps = expm_batch(omega).reshape(R, count, sub, m, m)
        folded = maps[:, :, 0]
        for j in range(1, sub):  # fold the substeps of each sample, as _propagate does
            folded = maps[:, :, j] @ folded
        zs = chain(folded, z)
        states[:, done + 1 : done + count + 1] = zs[:, 1:, :-1]
        z = zs[:, -1]
        done += count
    t = np.arange(n_samples + 1) * dt
    return [Run(mod, t, states[r], mod.observe(t, states[r])) for r, mod in enumerate(models)]


# ---------------------------------------------------------------------------------------
# Metrics


@dataclass(frozen=True)
class RunMetrics:
    """The per-run outputs (see the module docstring for the definitions)."""

    peak_angle_deg: float
    peak_time_s: float
    exit_angle_deg: float
    exceed_time_s: float
    yaw_frequency_hz: float


def run_metrics(run: Run, spec_deg: float = SPEC_LIMIT_DEG) -> RunMetrics:
    """Metrics of one run: peak, exit angle (deg), first time above `spec_deg` (s), yaw Hz."""
    obs = run.observation
    return _metrics(obs.t_s, obs.total_angle_deg, obs.yaw_rad, spec_deg)


def _metrics(t: Array, a: Array, yaw: Array, spec_deg: float) -> RunMetrics:
    """The metrics from the total angle `a` (deg) and yaw (rad) on the times `t` (s)."""
    i_peak = int(np.argmax(a))
    above = np.nonzero(a > spec_deg)[0]
    if above.size == 0:
        exceed = math.nan
    elif above[0] == 0:
        exceed = float(t[0])
    else:
        i = int(above[0])
        frac = (spec_deg - a[i - 1]) / (a[i] - a[i - 1])
        exceed = float(t[i - 1] + frac * (t[i] - t[i - 1]))
    freq = (oscillation_frequency_hz(t, yaw, FREQUENCY_TIME_S)
            if t[-1] >= FREQUENCY_TIME_S + 0.5 else math.nan)
    return RunMetrics(float(a[i_peak]), float(t[i_peak]), float(a[-1]), exceed, freq)


@dataclass(frozen=True)
class SweepResults:
    """Results of some runs of a sweep, columnar: run indices, drawn values, metrics.

    `params` maps each varied field to its drawn values as float64 (bools as 0/1).
    """

    index: NDArray[np.int64]
    params: dict[str, Array]
    peak_angle_deg: Array
    peak_time_s: Array
    exit_angle_deg: Array
    exceed_time_s: Array
    yaw_frequency_hz: Array

    def __len__(self) -> int:
        return int(self.index.size)

    def columns(self) -> dict[str, np.ndarray]:
        """Column name -> array: ``run``, the varied fields, then the metrics."""
        out: dict[str, np.ndarray] = {"run": self.index}
        out.update(self.params)
        out.update({name: getattr(self, name) for name in METRIC_NAMES})
        return out

    @staticmethod
    def from_columns(cols: dict[str, np.ndarray], param_fields: Sequence[str]) -> SweepResults:
        return SweepResults(
            index=np.asarray(cols["run"], dtype=np.int64),
            params={f: np.asarray(cols[f], dtype=float) for f in param_fields},
            **{name: np.asarray(cols[name], dtype=float) for name in METRIC_NAMES},
        )

    @staticmethod
    def concat(parts: Sequence[SweepResults], param_fields: Sequence[str]) -> SweepResults:
        """All `parts` in one, sorted by run index (duplicates: the first part wins)."""
        if not parts:
            return SweepResults.from_columns(
                {"run": np.zeros(0, np.int64), **{f: np.zeros(0) for f in param_fields},
                 **{k: np.zeros(0) for k in METRIC_NAMES}}, param_fields)
        cols = {k: np.concatenate([p.columns()[k] for p in parts])
                for k in parts[0].columns()}
        _, first = np.unique(cols["run"], return_index=True)  # sorted unique indices
        return SweepResults.from_columns({k: v[first] for k, v in cols.items()}, param_fields)


def run_chunk(spec: SweepSpec, vehicle: Vehicle, indices: Sequence[int],
              *, method: str = "fast", max_batch_bytes: int = MAX_BATCH_BYTES,
              runs_per_batch: int = RUNS_PER_BATCH) -> SweepResults:
    """Integrate the runs `indices` of `spec` and measure them.

    `method` "fast" (the default, `fast_metrics`): coarse steps after burnout, many runs
    at once, the angles only. "exact": `integrate_batch` of each run's model, batched by
    state layout, every state at the output rate: the single-run numbers to rounding.
    """
    idx = np.asarray(indices, dtype=np.int64)
    scenarios = [run_scenario(spec, int(i)) for i in idx]
    if method == "fast":
        done = fast_metrics(spec, vehicle, scenarios)
    elif method == "exact":
        done = _exact_metrics(spec, vehicle, scenarios, max_batch_bytes, runs_per_batch)
    else:
        raise ValueError(f"method must be 'fast' or 'exact', got {method!r}")
    params = {v.field: np.array([float(getattr(sc, v.field)) for sc in scenarios])
              for v in spec.varies}
    return SweepResults(
        index=idx, params=params,
        **{name: np.array([getattr(mt, name) for mt in done]) for name in METRIC_NAMES},
    )


def _exact_metrics(spec: SweepSpec, vehicle: Vehicle, scenarios: Sequence[Scenario],
                   max_batch_bytes: int, runs_per_batch: int) -> list[RunMetrics]:
    models = [build_model(vehicle, sc) for sc in scenarios]
    metrics: list[RunMetrics | None] = [None] * len(models)
    groups: dict[object, list[int]] = {}
    for k, mod in enumerate(models):  # n_modes or rigid may vary: one batch per layout
        groups.setdefault(mod.layout, []).append(k)
    for members in groups.values():
        runs = integrate_batch([models[k] for k in members], spec.base.duration_s,
                               spec.base.rate_hz, max_batch_bytes=max_batch_bytes,
                               runs_per_batch=runs_per_batch)
        for k, run in zip(members, runs, strict=True):
            metrics[k] = run_metrics(run)
    return [mt for mt in metrics if mt is not None]


# ---------------------------------------------------------------------------------------
# The sweep's fast path: coarse Magnus steps, many runs at once, metrics on the fly
#
# What makes it fast (each property is checked where it is used, not assumed):
# - Runs whose varied fields are floats entering A(t), b(t) affinely (the restoring,
#   damping and roll-rate scales, the initial state) share one set of coefficient
#   tables: every run's augmented matrix is X = B0(t) + sum_f (theta_f - theta0_f) B_f(t),
#   one small matrix product per step for all runs instead of a model build and a
#   coefficient evaluation per run (build_model of the elastic vehicle alone costs about
#   1 ms). The tables come from build_model at the sweep's base scenario and one probe
#   per field (at its distribution's 99.9 % quantile). Each chunk compares the
#   prediction with build_model of three of its own runs (matrices on every 8th node,
#   and the initial state; AFFINE_RTOL) and, if it differs, builds one model per run
#   instead (`PerRunCoefficients`), each run with its own plan.
# - Once the thrust is gone the modes no longer act on the rigid rows (A[rigid, modal] is
#   exactly zero with Eqs. (5)-(6) as the paper writes them): from then on only the rigid
#   states are integrated. The reduced step is exactly the rigid block of the full step
#   (the Magnus exponent of block-triangular matrices is block triangular); the zero
#   block is checked on the nodes actually used.
# - Up to that point: one Magnus step per output interval (at most FINE_MAX_STEP_S),
#   the full state. The step is exact for the constant modal stiffness, so the 32 and
#   99 Hz modes need no 1 ms steps. After it: steps of several output intervals, from
#   the fastest rate in the rigid coefficients (COARSE_STEP_RAD), with the angles at
#   the output samples in between from cubic Hermite interpolation (the angles and
#   their rates are both states).
# - exp(Omega) is never formed: its action on the state vector is a Taylor polynomial
#   in a balanced basis (as in Al-Mohy and Higham, SIAM J. Sci. Comput. 33 (2011) 488),
#   one matrix-vector product per term, vectorised over the runs.
# Accuracy against the single-run path (sim.integrate.integrate at the same output rate):
# docs/sweep.md and tests/test_sweep_dispersion.py.

FAST_RUNS_PER_BATCH = 512  # runs integrated together (affine path)
PER_RUN_BATCH = 32  # runs together when each has its own model (fallback)
FINE_MAX_STEP_S = 5e-3  # largest step while the modes act on the rigid motion (measured)
COARSE_STEP_RAD = 0.5  # coarse step times the fastest rigid rate, rad (measured: docs/sweep.md)
COARSE_MAX_STEP_S = 0.05
AFFINE_RTOL = 1e-9  # affine prediction vs build_model, relative to each entry's size
_CHUNK_BYTES = 1_000_000  # matrices per time chunk: two workers then stay within L3 (measured)
_RIGID = ("pitch", "yaw", "pitch_rate", "yaw_rate")
_THETA_ACTION = {m: (math.factorial(m + 1) * 2.0**-53) ** (1.0 / (m + 1)) for m in range(4, 41)}


def _taylor_plan(norm: float) -> tuple[int, int]:
    """(degree m, pieces s) for exp(Y) v as s Taylor polynomials of Y/s: the first
    neglected term (norm/s)^(m+1)/(m+1)! below 2^-53, with the fewest products s m."""
    best = (math.inf, 4, 1)
    for m, theta in _THETA_ACTION.items():
        s = max(1, math.ceil(norm / theta))
        if s * m < best[0]:
            best = (s * m, m, s)
    return best[1], best[2]


def _expm_action(omega: Array, z: Array, norm: float, bufs: tuple[Array, ...] = ()) -> Array:
    """exp(omega[:, :, r]) z[:, r] for every run r: omega (m, m, R) in a balanced basis,
    z (m, R), `norm` the largest 1-norm of the omegas (one degree for the batch).

    Runs last: numpy's einsum then runs its inner loop over the runs, several times
    faster for these 5x5 and 13x13 matrices than a stacked matmul (measured). The terms
    and the sum go to reused buffers (`bufs`: three arrays like z, none of them z; the
    result is the third): a fresh array per product costs page faults whenever the
    allocator hands freed memory back to the system at once, as in dask's workers
    (MALLOC_TRIM_THRESHOLD_=65536: twice the run time, measured)."""
    degree, pieces = _taylor_plan(norm)
    Y = omega * (1.0 / pieces) if pieces > 1 else omega
    t0, t1, acc = bufs or (np.empty_like(z), np.empty_like(z), np.empty_like(z))
    for _ in range(pieces):
        np.copyto(acc, z)  # a no-op from the second piece on (z is acc then)
        term = z
        for k in range(1, degree + 1):
            nxt = t1 if term is t0 else t0
            np.einsum("ijr,jr->ir", Y, term, out=nxt)
            nxt *= 1.0 / k
            acc += nxt
            term = nxt
        z = acc
    return z


def _magnus_omega(X1: Array, X2: Array, h_s: Array, out: Array | None = None,
                  work: Array | None = None) -> Array:
    """The fourth-order Magnus exponents (as `sim.integrate.magnus_exponents`) of steps of
    lengths `h_s` (n,) from the matrices at their two Gauss nodes, X1, X2 (R, n, m, m).

    `out` and `work` (both like X1) are reused buffers: see `_expm_action` on why."""
    h = h_s[:, None, None]
    out = np.empty_like(X1) if out is None else out
    work = np.empty_like(X1) if work is None else work
    np.matmul(X2, X1, out=out)
    np.matmul(X1, X2, out=work)
    out -= work
    out *= _COMM * h**2
    np.add(X1, X2, out=work)
    work *= 0.5 * h
    out += work
    return out


def _gauss_times(t0_s: Array, h_s: Array) -> Array:
    """The two Gauss-Legendre nodes of each step (n,), as (2n,): t0 + c1 h, t0 + c2 h, ..."""
    return np.stack([t0_s + _C1 * h_s, t0_s + _C2 * h_s], axis=1).reshape(-1)


def _balance(M: Array) -> Array:
    """ratio[i, j] = s_j / s_i of a Parlett-Reinsch balancing of |M| (X * ratio = D^-1 X D)."""
    scale = balancing_scale(np.abs(M))
    return scale[None, :] / scale[:, None]


def _rigid_set(layout: Layout) -> NDArray[np.int64]:
    """The rigid states and the augmented constant, in state order."""
    return np.array(sorted({getattr(layout, n) for n in _RIGID} | {layout.dim}))


@dataclass(frozen=True)
class FastPlan:
    """Time grid of a fast batch: fine steps up to output sample `split`, coarse after.

    `n_samples` output intervals of `dt_s` (s); `fine_sub` Magnus steps per interval
    before the split; after it, steps of `coarse` intervals (the last may be shorter) on
    the rigid states alone. `split == n_samples`: the full state throughout.
    """

    n_samples: int
    dt_s: float
    fine_sub: int
    split: int
    coarse: int

    def fine_steps(self) -> tuple[Array, Array]:
        """Start times and lengths (s) of the fine steps."""
        h = self.dt_s / self.fine_sub
        k = np.arange(self.split * self.fine_sub)
        return k * h, np.full(k.size, h)

    def coarse_steps(self) -> tuple[Array, Array]:
        """Start times and lengths (s) of the coarse steps."""
        k = np.arange(self.split, self.n_samples, self.coarse)
        ends = np.minimum(k + self.coarse, self.n_samples)
        return k * self.dt_s, (ends - k) * self.dt_s


def make_fast_plan(layout: Layout, duration_s: float, rate_hz: float,
                   tables: Iterable[Array]) -> FastPlan:
    """The plan for runs whose matrices are combinations of `tables`.

    Each table is (2 n, d+1, d+1) on the Gauss nodes of the output intervals (`n` of them,
    one step each): a run's X, or a term of the affine model. The split is the first
    output sample after which no table lets the rigid rows read a modal state; the coarse
    step is COARSE_STEP_RAD over the fastest rate after it: the balanced norm of the rigid
    block (its natural frequency) or the fastest relative change of a coefficient.
    """
    dt = 1.0 / rate_hz
    n = round(duration_s * rate_hz)
    sub = max(1, math.ceil(dt / FINE_MAX_STEP_S - 1e-9))
    rigid = _rigid_set(layout)
    pattern: NDArray[np.bool_] | None = None
    blocks = []
    for X in tables:
        nz = (X != 0).reshape(n, 2, *X.shape[-2:]).any(axis=1)
        pattern = nz if pattern is None else (pattern | nz)
        blocks.append(X[:, rigid[:, None], rigid[None, :]])
    assert pattern is not None, "no tables"
    others = np.setdiff1d(np.arange(layout.dim + 1), rigid)
    reads = np.any(pattern[:, rigid[:, None], others[None, :]], axis=(1, 2))  # (n,)
    later = np.nonzero(reads)[0]
    split = int(later[-1]) + 1 if later.size else 0
    if split >= n:
        return FastPlan(n, dt, sub, n, 1)
    blk = np.stack(blocks)[:, 2 * split:]  # (F, nodes, 5, 5)
    M = np.max(np.abs(blk), axis=(0, 1))
    rate_norm = float(np.max(np.sum(M * _balance(M), axis=0)))
    change = np.abs(np.diff(blk, axis=1)) / (dt / 2)  # nodes about dt/2 apart
    size = np.max(np.abs(blk), axis=1, keepdims=True)
    rate_change = float(np.max(np.divide(change, size, out=np.zeros_like(change),
                                         where=size > 0), initial=0.0))
    h = min(COARSE_MAX_STEP_S, COARSE_STEP_RAD / max(rate_norm, rate_change, 1e-9))
    return FastPlan(n, dt, sub, split, max(1, int(h / dt + 1e-9)))


class NodeMatrices(Protocol):
    """Every run's augmented matrices on a fixed set of nodes, in a balanced basis."""

    ratio: Array  # X_balanced = X * ratio, ratio[i, j] = s_j / s_i

    def get(self, lo: int, hi: int, out: Array) -> None:
        """Nodes lo .. hi-1 of every run, balanced, into `out` (R, hi - lo, m, m)."""
        ...


class Coefficients(Protocol):
    """The augmented matrices [[A, b], [0, 0]] of every run of a batch."""

    def on(self, t_s: Array, rows: NDArray[np.int64] | None = None) -> NodeMatrices:
        """On the times `t_s`: all of X, or the block `rows` x `rows` (after checking that
        those rows read no other state: NotReducibleError)."""
        ...


class NotReducibleError(Exception):
    """The rigid rows read a modal state on a coarse node: integrate the full state."""


def _block(X: Array, rows: NDArray[np.int64] | None) -> Array:
    if rows is None:
        return X
    others = np.setdiff1d(np.arange(X.shape[-1]), rows)
    if np.any(X[..., rows[:, None], others[None, :]]):
        raise NotReducibleError
    return X[..., rows[:, None], rows[None, :]]


@dataclass(frozen=True)
class _AffineNodes:
    tables: Array  # (1 + F, n, m, m), balanced
    weights: Array  # (R, 1 + F)
    ratio: Array

    def get(self, lo: int, hi: int, out: Array) -> None:
        B = self.tables[:, lo:hi]
        # einsum rather than a matmul: a BLAS call here spawns threads that compete
        # with the sweep's workers (3-10 times slower on the shared 2-core host).
        np.einsum("rf,fk->rk", self.weights, B.reshape(B.shape[0], -1),
                  out=out.reshape(out.shape[0], -1), optimize=False)


@dataclass(frozen=True)
class AffineCoefficients:
    """X(t) = B0(t) + sum_f theta_f B_f(t) for every run: `models[0]` at the base values,
    `models[1 + f]` at field f moved by `steps[f]`; `theta` (R, F) the runs' offsets."""

    models: tuple[AttitudeModel, ...]
    steps: Array
    theta: Array
    # The last tables computed, (times, tables): a request for a prefix of those times
    # (the fine steps are a prefix of the plan's nodes) is a slice, not a re-evaluation.
    _cache: list[tuple[Array, Array]] = dataclasses.field(
        default_factory=list, repr=False, compare=False)

    def tables(self, t_s: Array) -> Array:
        """B0, B_1 .. B_F at `t_s`: (1 + F, n, d+1, d+1)."""
        for t_all, B_all in self._cache:
            if t_s.size <= t_all.size and np.array_equal(t_all[: t_s.size], t_s):
                return B_all[:, : t_s.size]
        X = np.stack([m.augmented_matrices(t_s) for m in self.models])
        X[1:] = (X[1:] - X[0]) / self.steps[:, None, None, None]
        self._cache[:] = [*self._cache[-3:], (t_s, X)]  # plan and coarse nodes, t = 0
        return X

    def restricted(self, fields_kept: NDArray[np.int64]) -> AffineCoefficients:
        """The same model with only the fields `fields_kept` (the others' tables are zero)."""
        out = AffineCoefficients(
            (self.models[0], *(self.models[1 + f] for f in fields_kept)),
            self.steps[fields_kept], self.theta[:, fields_kept])
        out._cache[:] = [(t, B[np.concatenate([[0], 1 + fields_kept])]) for t, B in self._cache]
        return out

    def on(self, t_s: Array, rows: NDArray[np.int64] | None = None) -> _AffineNodes:
        B = _block(self.tables(t_s), rows)
        # Balancing from a bound on every run's entries: |B0| + sum_f max|theta_f| |B_f|.
        reach = np.concatenate([[1.0], np.max(np.abs(self.theta), axis=0, initial=0.0)])
        ratio = _balance(np.max(np.tensordot(reach, np.abs(B), axes=1), axis=0))
        w = np.concatenate([np.ones((self.theta.shape[0], 1)), self.theta], axis=1)
        return _AffineNodes(B * ratio, w, ratio)

    def runs(self, t_s: Array) -> Array:
        """Every run's X at `t_s`, unbalanced: (R, n, d+1, d+1)."""
        nodes = self.on(t_s)
        out = np.empty((self.theta.shape[0], t_s.size, *nodes.ratio.shape))
        nodes.get(0, t_s.size, out)
        return out / nodes.ratio


@dataclass(frozen=True)
class _PerRunNodes:
    X: Array  # (R, n, m, m), balanced
    ratio: Array

    def get(self, lo: int, hi: int, out: Array) -> None:
        out[...] = self.X[:, lo:hi]


@dataclass(frozen=True)
class PerRunCoefficients:
    """Each run's own model (any field varied)."""

    models: tuple[AttitudeModel, ...]

    def on(self, t_s: Array, rows: NDArray[np.int64] | None = None) -> _PerRunNodes:
        X = np.stack([_block(m.augmented_matrices(t_s), rows) for m in self.models])
        ratio = _balance(np.max(np.abs(X), axis=(0, 1)))
        return _PerRunNodes(X * ratio, ratio)


def _advance(nodes: NodeMatrices, h_s: Array, z: Array,
             record: Callable[[int, Array], None]) -> Array:
    """Magnus steps of lengths `h_s` from the balanced states z (m, R), the step maps'
    nodes from `nodes` (two per step); `record(j, z)` after step j. The chunk arrays are
    allocated once and reused (see `_expm_action`)."""
    m, R = z.shape
    per = min(h_s.size, max(1, _CHUNK_BYTES // (16 * m * m * R)))
    X = np.empty((R, per, 2, m, m))
    omega = np.empty((R, per, m, m))
    work = np.empty((R, per, m, m))
    last = np.empty((per, m, m, R))
    absb = np.empty((per, m, m, R))
    bufs = [np.empty((m, R)) for _ in range(4)]  # two terms, two sums (in turn: z, result)
    for a in range(0, h_s.size, per):
        hh = h_s[a : a + per]
        c = hh.size
        Xc = X[:, :c]
        nodes.get(2 * a, 2 * (a + c), Xc.reshape(R, 2 * c, m, m))
        om = _magnus_omega(Xc[:, :, 0], Xc[:, :, 1], hh, omega[:, :c], work[:, :c])
        np.copyto(last[:c], om.transpose(1, 2, 3, 0))  # runs last, for _expm_action
        norms = np.max(np.sum(np.abs(last[:c], out=absb[:c]), axis=1), axis=(1, 2))
        for j in range(c):
            acc = bufs[2] if z is not bufs[2] else bufs[3]
            z = _expm_action(last[j], z, float(norms[j]), (bufs[0], bufs[1], acc))
            record(a + j, z)
    return z


def integrate_angles(plan: FastPlan, x0: Array, coeffs: Coefficients,
                     layout: Layout) -> tuple[Array, Array]:
    """Pitch and yaw (rad) of every run on the output grid, (R, n+1) each, from initial
    states `x0` (R, d): fine steps on the full state, then coarse ones on the rigid states
    with the output samples between coarse nodes by cubic Hermite interpolation."""
    R = x0.shape[0]
    n = plan.n_samples
    pitch = np.empty((R, n + 1))
    yaw = np.empty((R, n + 1))
    ip, iy = layout.pitch, layout.yaw
    pitch[:, 0], yaw[:, 0] = x0[:, ip], x0[:, iy]
    z = np.concatenate([x0, np.ones((R, 1))], axis=1).T  # (m, R): runs last
    t0, h = plan.fine_steps()
    if t0.size:
        nodes = coeffs.on(_gauss_times(t0, h))
        s = nodes.ratio[0][:, None]  # s_j / s_0: the balancing D up to a constant factor
        sub = plan.fine_sub

        def fine(j: int, zj: Array) -> None:
            if (j + 1) % sub == 0:
                k = (j + 1) // sub
                pitch[:, k], yaw[:, k] = zj[ip] * s[ip], zj[iy] * s[iy]

        z = _advance(nodes, h, z / s, fine) * s
    if plan.split >= n:
        return pitch, yaw
    keep = _rigid_set(layout)
    col = {int(q): i for i, q in enumerate(keep)}
    out4 = np.array([col[ip], col[iy], col[layout.pitch_rate], col[layout.yaw_rate]])
    t0, h = plan.coarse_steps()
    nodes = coeffs.on(_gauss_times(t0, h), keep)
    s = nodes.ratio[0][:, None]
    at = np.empty((t0.size + 1, 4, R))  # pitch, yaw and their rates at the coarse nodes
    at[0] = z[keep[out4]]

    def coarse(j: int, zj: Array) -> None:
        at[j + 1] = zj[out4] * s[out4]

    _advance(nodes, h, z[keep] / s, coarse)
    # Output samples from the coarse nodes: cubic Hermite in the angle and its rate.
    k = np.arange(plan.split, n + 1)
    step = np.minimum((k - plan.split) // plan.coarse, t0.size - 1)
    hs = h[step]
    u = (k * plan.dt_s - t0[step]) / hs
    h00, h01 = (1 + 2 * u) * (1 - u) ** 2, u * u * (3 - 2 * u)
    h10, h11 = u * (1 - u) ** 2 * hs, u * u * (u - 1) * hs
    w = [x[:, None] for x in (h00, h10, h01, h11)]
    for c, out in ((0, pitch), (1, yaw)):
        out[:, plan.split:] = (w[0] * at[step, c] + w[1] * at[step, c + 2]
                               + w[2] * at[step + 1, c] + w[3] * at[step + 1, c + 2]).T
    return pitch, yaw


def metrics_from_angles(t_s: Array, pitch_rad: Array, yaw_rad: Array,
                        spec_deg: float = SPEC_LIMIT_DEG) -> list[RunMetrics]:
    """`run_metrics` of every run from its pitch and yaw (rad) on the times `t_s` (s):
    the same definitions, on (R, n) arrays."""
    a = np.degrees(np.hypot(pitch_rad, yaw_rad))
    return [_metrics(t_s, a[r], yaw_rad[r], spec_deg) for r in range(a.shape[0])]


PROBE_QUANTILE_Z = 3.09  # probes at the 99.9 % quantile of each field's distribution


def _probe_value(vary: Vary, value: float) -> float:
    """Where to probe a field whose base value is `value`: its distribution's 99.9 %
    quantile, so the plan's coarse step sees the fastest rates the sweep will draw; 10 %
    above the base (0.01 at zero) when that quantile is the base value itself."""
    v = float(vary.from_normal(PROBE_QUANTILE_Z))
    if abs(v - value) > 1e-6 * max(abs(value), 1e-3):
        return v
    return value + (0.1 * abs(value) if value != 0 else 0.01)


def _initial_states(models: Sequence[AttitudeModel], scenarios: Sequence[Scenario],
                    coeffs: AffineCoefficients) -> Array:
    """`AttitudeModel.initial_state` of every run at once: the scenario's angles and rates;
    with the static modal start, the modes' q'' = 0 rows of each run's A(0) x + b(0) solved
    for q. `models[0]` stands for every run's elastic model (checked on three runs)."""
    lay, el = models[0].layout, models[0].elastic
    x = np.zeros((len(scenarios), lay.dim))
    for name in _RIGID:
        x[:, getattr(lay, name)] = [getattr(sc, f"{name}_rad" if name in ("pitch", "yaw")
                                            else f"{name}_rad_s") for sc in scenarios]
    if el is not None and getattr(el, "initial", "rest") == "static":
        X0 = coeffs.runs(np.zeros(1))[:, 0]
        d = lay.dim
        rows = np.arange(lay.modal_rate.start, lay.modal_rate.stop)
        cols = np.arange(lay.modal.start, lay.modal.stop)
        rhs = -(np.einsum("rij,rj->ri", X0[:, rows, :d], x) + X0[:, rows, d])
        q = np.linalg.solve(X0[:, rows[:, None], cols[None, :]], rhs[..., None])[..., 0]
        x[:, cols] = q * getattr(el, "initial_scale", 1.0)
    return x


@dataclass(frozen=True)
class _AffineSetup:
    """What the affine path shares between the chunks of one sweep: the probe models
    (base first, then the fields that enter A, b), their steps and tables, the plan."""

    key: str
    vehicle: Vehicle
    coeffs: AffineCoefficients  # theta empty: each batch supplies its own
    fields_kept: NDArray[np.int64]
    plan: FastPlan


# The last sweep's setup in this process: a worker computes the probe tables once, not
# once per chunk (they depend on the sweep, not on the runs). A list: threads may race to
# fill it, which only repeats the work.
_SETUP: list[_AffineSetup] = []


def _affine_setup(spec: SweepSpec, vehicle: Vehicle, nodes_s: Array) -> _AffineSetup | None:
    """The probes of the affine model of `spec` (None when a varied field is not a float
    or a probe is not a valid scenario)."""
    if not spec.varies or any(v.kind != "float" for v in spec.varies):
        return None
    key = json.dumps(spec.definition(), sort_keys=True, default=str)
    for st in _SETUP:
        if st.key == key and st.vehicle is vehicle:
            return st
    base = spec.base
    names = spec.varied_fields
    theta0 = np.array([float(getattr(base, f)) for f in names])
    probes = np.array([_probe_value(v, x) for v, x in zip(spec.varies, theta0, strict=True)])
    steps = probes - theta0
    try:
        models = [build_model(vehicle, base)] + [
            build_model(vehicle, base.with_overrides({f: float(x)}))
            for f, x in zip(names, probes, strict=True)]
    except InputError:  # a probe outside a field's range
        return None
    if any(m.layout != models[0].layout for m in models):
        return None
    full = AffineCoefficients(tuple(models), steps, np.zeros((0, len(names))))
    B = full.tables(nodes_s)
    # Fields that do not enter A, b (the initial angles and rates) have zero tables.
    kept = np.nonzero(np.any(B[1:] != 0, axis=(1, 2, 3)))[0]
    coeffs = full.restricted(kept)
    layout = models[0].layout
    # The plan from the probe scenarios' own matrices (B0 + step B_f): real magnitudes.
    B = coeffs.tables(nodes_s)
    plan = make_fast_plan(layout, base.duration_s, base.rate_hz,
                          [B[0], *(B[0] + B[1 + k] * steps[f] for k, f in enumerate(kept))])
    setup = _AffineSetup(key, vehicle, coeffs, kept, plan)
    _SETUP[:] = [setup]
    return setup


def _affine_batch(spec: SweepSpec, vehicle: Vehicle, scenarios: Sequence[Scenario],
                  nodes_s: Array) -> tuple[AffineCoefficients, Array, FastPlan] | None:
    """The affine coefficients, initial states and plan of `scenarios`, or None when the
    varied fields do not enter affinely (checked against build_model on three runs)."""
    setup = _affine_setup(spec, vehicle, nodes_s)
    if setup is None:
        return None
    names = spec.varied_fields
    theta0 = np.array([float(getattr(spec.base, f)) for f in names])
    theta = np.array([[float(getattr(sc, f)) for f in names] for sc in scenarios]) - theta0
    base = setup.coeffs
    coeffs = AffineCoefficients(base.models, base.steps, theta[:, setup.fields_kept],
                                _cache=base._cache)
    B = coeffs.tables(nodes_s)
    x0 = _initial_states(coeffs.models, scenarios, coeffs)
    R = len(scenarios)
    check = slice(None, None, 8)  # every 8th node: a nonaffine field shows on all of them
    for k in sorted({0, R // 2, R - 1}):
        ref = build_model(vehicle, scenarios[k])
        if ref.layout != coeffs.models[0].layout:
            return None
        X = ref.augmented_matrices(nodes_s[check])
        w = np.concatenate([[1.0], coeffs.theta[k]])
        pred = np.tensordot(w, B[:, check], axes=1)
        size = np.max(np.abs(X), axis=0)
        x_ref = ref.initial_state()
        if (np.any(np.abs(pred - X) > AFFINE_RTOL * size)
                or np.any(np.abs(x0[k] - x_ref) > AFFINE_RTOL * np.max(np.abs(x_ref)))):
            return None
    return coeffs, x0, setup.plan


def _integrate_planned(plan: FastPlan, coeffs: Coefficients, x0: Array,
                       layout: Layout) -> tuple[Array, Array]:
    try:
        return integrate_angles(plan, x0, coeffs, layout)
    except NotReducibleError:  # a run's rigid rows read the modes on a coarse node
        full = dataclasses.replace(plan, split=plan.n_samples, coarse=1)
        return integrate_angles(full, x0, coeffs, layout)


def fast_metrics(spec: SweepSpec, vehicle: Vehicle, scenarios: Sequence[Scenario],
                 ) -> list[RunMetrics]:
    """The metrics of every run of `scenarios` (drawn from `spec`) by the fast path."""
    duration, rate = spec.base.duration_s, spec.base.rate_hz
    n = round(duration * rate)
    t = np.arange(n + 1) * (1.0 / rate)  # as sim.integrate.integrate: the same samples
    nodes = _gauss_times(t[:-1], np.full(n, 1.0 / rate))  # the fine steps when sub = 1
    out: list[RunMetrics | None] = [None] * len(scenarios)
    for a in range(0, len(scenarios), FAST_RUNS_PER_BATCH):
        batch = scenarios[a : a + FAST_RUNS_PER_BATCH]
        affine = _affine_batch(spec, vehicle, batch, nodes)
        if affine is not None:
            coeffs, x0, plan = affine
            pitch, yaw = _integrate_planned(plan, coeffs, x0, coeffs.models[0].layout)
            for k, mt in enumerate(metrics_from_angles(t, pitch, yaw)):
                out[a + k] = mt
            continue
        # One model per run, each with its own plan (so a run's numbers do not depend on
        # which runs share its chunk); runs of one layout and plan integrate together.
        models = [build_model(vehicle, sc) for sc in batch]
        groups: dict[tuple[Layout, FastPlan], list[int]] = {}
        for k, mod in enumerate(models):
            plan = make_fast_plan(mod.layout, duration, rate, [mod.augmented_matrices(nodes)])
            groups.setdefault((mod.layout, plan), []).append(k)
        for (layout, plan), members in groups.items():
            for b in range(0, len(members), PER_RUN_BATCH):
                part = members[b : b + PER_RUN_BATCH]
                mods = tuple(models[k] for k in part)
                pitch, yaw = _integrate_planned(
                    plan, PerRunCoefficients(mods),
                    np.stack([mod.initial_state() for mod in mods]), layout)
                for k, mt in zip(part, metrics_from_angles(t, pitch, yaw), strict=True):
                    out[a + k] = mt
    return [mt for mt in out if mt is not None]


# ---------------------------------------------------------------------------------------
# Summary statistics


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (Wilson, JASA 22 (1927) 209-212).

    (p + z^2/2n -+ z sqrt(p(1-p)/n + z^2/4n^2)) / (1 + z^2/n), p = successes/n, z the
    two-sided normal quantile of `confidence`. Unlike p -+ z sqrt(p(1-p)/n) it stays in
    [0, 1] and does not collapse to zero width at 0 or n successes.
    """
    if n <= 0:
        return (math.nan, math.nan)
    z = float(stats.norm.ppf(0.5 + confidence / 2.0))
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class Correlation:
    """Spearman rank correlation of one varied field with the peak angle (NaN if constant)."""

    field: str
    rho: float
    p_value: float


@dataclass(frozen=True)
class Summary:
    """Sweep statistics. Fractions in [0, 1], angles in deg."""

    n: int
    n_fail: int
    spec_deg: float
    fraction_fail: float
    ci_low: float
    ci_high: float
    confidence: float
    peak_percentiles_deg: dict[int, float]  # 5th, 50th, 95th percentile of the peak angle
    exit_percentiles_deg: dict[int, float]
    max_peak_deg: float
    correlations: tuple[Correlation, ...]  # by decreasing |rho|

    @property
    def most_influential(self) -> str | None:
        """The varied field whose rank correlation with the peak angle is largest."""
        finite = [c for c in self.correlations if math.isfinite(c.rho)]
        return finite[0].field if finite else None


PERCENTILES = (5, 50, 95)


def summarize(results: SweepResults, spec_deg: float = SPEC_LIMIT_DEG,
              confidence: float = 0.95) -> Summary:
    """Fraction above `spec_deg` with its Wilson interval, percentiles, rank correlations."""
    peak = results.peak_angle_deg
    n = int(peak.size)
    n_fail = int(np.count_nonzero(peak > spec_deg))
    lo, hi = wilson_interval(n_fail, n, confidence)

    def pct(x: Array) -> dict[int, float]:
        return {q: (float(np.percentile(x, q)) if n else math.nan) for q in PERCENTILES}

    corr = []
    for name, values in results.params.items():
        if n < 3 or np.ptp(values) == 0 or np.ptp(peak) == 0:
            corr.append(Correlation(name, math.nan, math.nan))
            continue
        res = stats.spearmanr(values, peak)
        corr.append(Correlation(name, float(res.statistic), float(res.pvalue)))
    corr.sort(key=lambda c: -abs(c.rho) if math.isfinite(c.rho) else 1.0)
    return Summary(
        n=n, n_fail=n_fail, spec_deg=spec_deg,
        fraction_fail=n_fail / n if n else math.nan,
        ci_low=lo, ci_high=hi, confidence=confidence,
        peak_percentiles_deg=pct(peak), exit_percentiles_deg=pct(results.exit_angle_deg),
        max_peak_deg=float(np.max(peak)) if n else math.nan,
        correlations=tuple(corr),
    )

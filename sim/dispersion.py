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
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from sim.analysis import oscillation_frequency_hz
from sim.errors import InputError
from sim.integrate import Run, chain, expm_batch, magnus_exponents, substeps_for
from sim.model import AttitudeModel, build_model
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
    t, a = obs.t_s, obs.total_angle_deg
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
    freq = (oscillation_frequency_hz(t, obs.yaw_rad, FREQUENCY_TIME_S)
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
              *, max_batch_bytes: int = MAX_BATCH_BYTES,
              runs_per_batch: int = RUNS_PER_BATCH) -> SweepResults:
    """Integrate the runs `indices` of `spec` (batched by state layout) and measure them."""
    idx = np.asarray(indices, dtype=np.int64)
    scenarios = [run_scenario(spec, int(i)) for i in idx]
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
    done = [mt for mt in metrics if mt is not None]
    params = {v.field: np.array([float(getattr(sc, v.field)) for sc in scenarios])
              for v in spec.varies}
    return SweepResults(
        index=idx, params=params,
        **{name: np.array([getattr(mt, name) for mt in done]) for name in METRIC_NAMES},
    )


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

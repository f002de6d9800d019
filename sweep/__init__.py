"""Monte Carlo dispersion of a scenario: the numeric core and the orchestration of
`burnout sweep`.

Imports only `sim`. Modules, by concern (the numeric core first, the orchestration and
the report on top of it):

- `sweep.distributions`: distributions of scenario fields, the Gaussian copula;
- `sweep.spec`: a sweep's definition (`make_spec`, `SweepSpec`) and each run's draws;
- `sweep.metrics`: per-run metrics and the columnar `SweepResults`;
- `sweep.batch`: the exact batch path (each run's model through `sim.integrate`);
- `sweep.coefficients`, `sweep.fast`: the fast path (shared coefficient tables, coarse
  steps after burnout; its probe tables kept in an explicit `ProbeCache`);
- `sweep.trajectory`: the trajectory sweep (launch fields varied, or a flight scenario):
  each run's trajectory (`sim.trajectory_batch`) and its burnout window on its own f1, f2;
- `sweep.chunk`: one task, `run_chunk`;
- `sweep.stats`: the failed fraction, its Wilson interval, percentiles, correlations;
- `sweep.storage`: results files (CSV, Parquet), resume, `read_results`;
- `sweep.cluster`: chunks as tasks, in process or on dask (`run_sweep`);
- `sweep.report`: the summary table and figure.

Library use::

    from sim.scenario import load_scenario
    from sim.vehicle import load_vehicle
    from sweep import make_spec, run_sweep, summarize

    spec = make_spec(load_scenario("case5"), ["roll_rate_scale=normal(1, 0.05)"], 64, 0, "case5")
    outcome = run_sweep(spec, load_vehicle("nitehawk9"), "case5.csv", in_process=True)
    print(summarize(outcome.results).fraction_fail)

A results file written by `burnout sweep` is read back with `read_results(path)`.
"""

from sweep.chunk import run_chunk
from sweep.cluster import SweepOutcome, run_sweep
from sweep.fast import ProbeCache
from sweep.metrics import METRIC_NAMES, SPEC_LIMIT_DEG, RunMetrics, SweepResults, run_metrics
from sweep.spec import Origins, SweepSpec, make_spec
from sweep.stats import Summary, summarize, wilson_interval
from sweep.storage import read_results

__all__ = [
    "METRIC_NAMES",
    "SPEC_LIMIT_DEG",
    "Origins",
    "ProbeCache",
    "RunMetrics",
    "Summary",
    "SweepOutcome",
    "SweepResults",
    "SweepSpec",
    "make_spec",
    "read_results",
    "run_chunk",
    "run_metrics",
    "run_sweep",
    "summarize",
    "wilson_interval",
]

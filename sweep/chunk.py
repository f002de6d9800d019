"""One task of a sweep: the runs `indices` of a spec, integrated and measured together."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from sim.vehicle import Vehicle
from sweep.batch import MAX_BATCH_BYTES, RUNS_PER_BATCH, exact_metrics
from sweep.fast import ProbeCache, fast_metrics
from sweep.metrics import SweepResults
from sweep.spec import SweepSpec, run_scenario


def run_chunk(spec: SweepSpec, vehicle: Vehicle, indices: Sequence[int] | NDArray[np.int64],
              *, method: str = "fast", cache: ProbeCache | None = None,
              max_batch_bytes: int = MAX_BATCH_BYTES,
              runs_per_batch: int = RUNS_PER_BATCH) -> SweepResults:
    """Integrate the runs `indices` of `spec` and measure them.

    `method` "fast" (the default, `sweep.fast.fast_metrics`): coarse steps after burnout,
    many runs at once, the angles and rates only; `cache` keeps its probe tables between the chunks
    of one sweep (pass the same `ProbeCache` to every chunk; None: built for this chunk).
    "exact": `sweep.batch.integrate_batch` of each run's model, batched by state layout,
    every state at the output rate: the single-run numbers to rounding.
    """
    idx = np.asarray(indices, dtype=np.int64)
    if spec.trajectory:  # each run flies its own trajectory
        from sweep.trajectory import trajectory_chunk

        return trajectory_chunk(spec, vehicle, idx, cache)
    scenarios = [run_scenario(spec, int(i)) for i in idx]
    if method == "fast" and not any(sc.two_body for sc in scenarios):  # no fast two-body path
        done = fast_metrics(spec, vehicle, scenarios, cache)
    elif method in ("exact", "fast"):
        done = exact_metrics(vehicle, scenarios, spec.base.duration_s, spec.base.rate_hz,
                             max_batch_bytes=max_batch_bytes, runs_per_batch=runs_per_batch)
    else:
        raise ValueError(f"method must be 'fast' or 'exact', got {method!r}")
    params = {v.field: np.array([float(getattr(sc, v.field)) for sc in scenarios])
              for v in spec.varies}
    extra = None
    if spec.two_body:  # each body's cone and the bend; NaN for a run without the joint
        extra = {name: np.array([float(getattr(mt, name, np.nan)) for mt in done])
                 for name in spec.extra_metrics}
    return SweepResults.from_runs(idx, params, done, extra)

"""The exact batch path: each run's own model through sim's integrator, several at once.

`integrate_batch` is `sim.integrate.integrate_models` (the single-run integrator with a
run axis) in groups of `runs_per_batch` runs and `max_batch_bytes` of step maps per time
chunk; `exact_metrics` measures every run of a chunk that way, batched per state layout.
The single-run numbers to rounding (1e-12 relative), about as fast as the single-run
loop: the sweep's default is the fast path (`sweep.fast`).
"""

from __future__ import annotations

from collections.abc import Sequence

from sim.integrate import AttitudeSolution, integrate_models
from sim.model import AttitudeModel, Layout, build_model
from sim.scenario import Scenario
from sim.vehicle import Vehicle
from sweep.metrics import RunMetrics, run_metrics

# Bytes of step maps per exponentiation call (runs x steps x (d+1)^2 x 8); expm_batch holds
# a few times this in temporaries. Measured (benchmarks/bench_sweep.py): larger batches
# fall out of cache and run slower, and more runs per batch at a fixed budget means fewer
# samples per time chunk and more Python calls, so a few runs per batch is the best.
MAX_BATCH_BYTES = 4_000_000
RUNS_PER_BATCH = 8


def integrate_batch(
    models: Sequence[AttitudeModel],
    duration_s: float,
    rate_hz: float,
    *,
    max_batch_bytes: int = MAX_BATCH_BYTES,
    runs_per_batch: int = RUNS_PER_BATCH,
) -> list[AttitudeSolution]:
    """`sim.integrate.integrate` for several models of one state layout, vectorised over runs.

    Runs go `runs_per_batch` at a time (`sim.integrate.integrate_models`: the Magnus
    exponents of every run of the batch, one `expm_batch` over all those runs' steps, the
    substeps of each sample folded, every run chained at once), with at most
    `max_batch_bytes` of step maps per time chunk. The same numbers as `integrate` up to
    rounding (tests: 1e-12 relative).
    """
    if not (duration_s > 0 and rate_hz > 0):
        raise ValueError("duration_s and rate_hz must be positive")
    if any(m.layout != models[0].layout for m in models):
        raise ValueError("integrate_batch needs models of one state layout")
    return [run for k in range(0, len(models), runs_per_batch)
            for run in integrate_models(models[k : k + runs_per_batch], duration_s, rate_hz,
                                      max_chunk_bytes=max_batch_bytes)]


def exact_metrics(vehicle: Vehicle, scenarios: Sequence[Scenario], duration_s: float,
                  rate_hz: float, *, max_batch_bytes: int = MAX_BATCH_BYTES,
                  runs_per_batch: int = RUNS_PER_BATCH) -> list[RunMetrics]:
    """`run_metrics` of every scenario's own model, integrated by `integrate_batch` in
    groups of one state layout (rigid and elastic runs, or several n_modes, may mix);
    two-body runs (`two_body = true`) by `sweep.twobody.two_body_metrics`."""
    metrics: list[RunMetrics | None] = [None] * len(scenarios)
    two = [k for k, sc in enumerate(scenarios) if sc.two_body]
    if two:  # the payload on its joint: sweep.twobody (the compiled two-body kernel)
        from sweep.twobody import two_body_metrics

        done = two_body_metrics(vehicle, [scenarios[k] for k in two], duration_s, rate_hz)
        for k, mt in zip(two, done, strict=True):
            metrics[k] = mt
    models = {k: build_model(vehicle, sc) for k, sc in enumerate(scenarios) if not sc.two_body}
    groups: dict[Layout, list[int]] = {}
    for k, mod in models.items():
        groups.setdefault(mod.layout, []).append(k)
    for members in groups.values():
        runs = integrate_batch([models[k] for k in members], duration_s, rate_hz,
                               max_batch_bytes=max_batch_bytes, runs_per_batch=runs_per_batch)
        for k, run in zip(members, runs, strict=True):
            metrics[k] = run_metrics(run)
    return [mt for mt in metrics if mt is not None]

"""The exact batch path (sweep.batch): sim.integrate's integrator with a run axis
against the single-run integrator and simulate, run by run."""

from __future__ import annotations

import numpy as np
import pytest
from sweep_cases import sweep_of

from sim.integrate import integrate
from sim.model import build_model
from sim.simulation import simulate
from sweep.batch import integrate_batch
from sweep.chunk import run_chunk
from sweep.metrics import run_metrics
from sweep.spec import run_scenario

# Batch vs single run: the same arithmetic in another grouping (the exponentials' scaling
# is chosen per batch), so only rounding differs: 1e-12 of the largest state component.
BATCH_RTOL = 1e-12



@pytest.mark.parametrize(("rigid", "duration"), [(True, 6.0), (False, 1.0)])
@pytest.mark.slow
def test_batch_equals_single_run(nitehawk, rigid, duration):
    """integrate_batch over R models equals sim.integrate.integrate of each model, with the
    batch split over runs (runs_per_batch=3) and over time (a small byte budget)."""
    spec = sweep_of("case5", ["joint_stiffness_scale=lognormal(0, 0.5)",
                           "roll_rate_scale=normal(1, 0.05)", "restoring_scale=uniform(0.8, 1.2)"],
                 4, duration=duration, rigid=rigid)
    models = [build_model(nitehawk, run_scenario(spec, i)) for i in range(spec.n)]
    runs = integrate_batch(models, duration, 200.0, max_batch_bytes=200_000, runs_per_batch=3)
    for model, run in zip(models, runs, strict=True):
        ref = integrate(model, duration, 200.0)
        scale = np.max(np.abs(ref.states))
        np.testing.assert_array_equal(run.t_s, ref.t_s)
        assert np.max(np.abs(run.states - ref.states)) <= BATCH_RTOL * scale
        np.testing.assert_allclose(run.observation.total_angle_deg,
                                   ref.observation.total_angle_deg, rtol=0, atol=1e-10)


def test_run_chunk_matches_simulate_across_layouts(nitehawk):
    """run_chunk's exact path (batched per state layout: rigid and elastic runs mixed) gives,
    run by run, the metrics of sim.simulation.simulate on the same drawn scenario."""
    spec = sweep_of("case5", ["rigid=[true, false]", "damping_scale=normal(1, 0.1)"], 4,
                 duration=2.6)
    res = run_chunk(spec, nitehawk, range(spec.n), method="exact")
    assert sorted(set(res.params["rigid"])) == [0.0, 1.0]  # both layouts were drawn
    for k in range(spec.n):
        sc = run_scenario(spec, k)
        m = run_metrics(simulate(sc, vehicle=nitehawk))
        assert res.params["damping_scale"][k] == sc.damping_scale
        assert res.peak_angle_deg[k] == pytest.approx(m.peak_angle_deg, rel=1e-12)
        assert res.exit_angle_deg[k] == pytest.approx(m.exit_angle_deg, rel=1e-10)
        assert res.yaw_frequency_hz[k] == pytest.approx(m.yaw_frequency_hz, rel=1e-9)


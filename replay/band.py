"""A simulated envelope band: N simulations with scenario fields drawn (``--vary``), and
the 5-95 % band of their gyro traces per axis.

Each run is simulated as ``burnout simulate`` would (ideal instruments at the vehicle's
stations, `replay.load.simulated_gyro`), resampled onto the first run's time base, and
the 5th and 95th percentiles taken sample by sample across the runs (numpy's linear
interpolation between order statistics). With a handful of runs the percentiles are
rough: the run count is part of the band's label.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence

import numpy as np

from replay.align import resample
from replay.common import GYRO
from replay.load import simulated_gyro
from replay.session import Band
from sim.errors import InputError
from telemetry.trace import Trace

LO_PCT, HI_PCT = 5.0, 95.0


def simulate_band(scenario: str, vary_texts: Sequence[str], runs: int, seed: int) -> Band:
    """The band of `runs` draws of `scenario` (packaged name or .toml)."""
    from replay.vary import varied_scenarios
    from sim.scenario import load_scenario
    from sim.simulation import simulate
    from sim.vehicle import load_vehicle
    from telemetry.fault_spec import SCENARIO_KEYS

    if runs < 2:
        raise InputError(f"a band needs at least 2 runs, got {runs}", origin="runs")
    base = load_scenario(scenario, claim=SCENARIO_KEYS)  # link_faults: the wire's
    traces = []
    for sc in varied_scenarios(base, vary_texts, runs, seed, scenario):
        obs = simulate(sc, vehicle=load_vehicle(sc.vehicle)).observation
        meta = {"scenario": json.dumps(dataclasses.asdict(sc), sort_keys=True)}
        traces.append(simulated_gyro(Trace.from_columns(obs.columns(), meta)))
    return band_of(traces, f"{scenario}: {runs} runs, {', '.join(vary_texts)}")


def band_of(traces: list[Trace], label: str) -> Band:
    """The 5-95 % band (and median) of gyro traces, on the first one's time base."""
    t = traces[0].t_s
    lo, hi, med = {}, {}, {}
    for c in GYRO:
        if not all(c in tr.channels for tr in traces):
            continue
        stack = np.vstack([resample(tr, t).channels[c] if tr is not traces[0]
                           else tr.channels[c] for tr in traces])
        ax = c.split("_")[1]
        lo[ax], med[ax], hi[ax] = np.nanpercentile(stack, [LO_PCT, 50.0, HI_PCT], axis=0)
    return Band(t, lo, hi, med, len(traces), label)

"""The sweep's two-body path: runs of a scenario with `two_body = true` (sim.twobody).

Each run is the payload on its joint integrated by the compiled kernel
(sim.twobody_kernel; a 60 s flight is 24 000-54 000 RK4 steps, 0.1-0.2 s of CPU: the
two-body phase has no closed form, docs/benchmarks.md). The sweep's metrics come from the
instrument body's Observation (sim.twobody_stepper: the body the vehicle file puts the
gyros in), with the rigid sweep's definitions (`sweep.metrics.metrics_from_angles`: peak
and exit total angle, first time above the specification, yaw frequency, the exo cone
atan(I w_t / (Ixx p)) of the roll-period-mean transverse rate once the restoring and
damping moments are below 1e-4 of their burnout values, its growth, the paper's
extrapolation), so the +-5 deg fraction is about the cone the instruments see. Beside
them, per run, each body's cone about the total angular momentum and the bend angle
(last-second means at the end of the run, deg) and the largest bend.

Samples for the metrics are taken at `METRIC_RATE_HZ` at most (the step is set by the
joint's frequencies, not by the sample rate; the cone and the angles are resolved at
100 Hz: a roll period is 20-30 samples).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from sim import twobody_kernel as kernel
from sim.scenario import Scenario
from sim.twobody import (
    AeroTables,
    TwoBodyModel,
    aerodynamic_tables,
    initial_state,
    readings,
    step_for,
    two_body_params,
)
from sim.twobody_stepper import TwoBodyObserver
from sim.vehicle import Vehicle
from sweep.metrics import SPEC_LIMIT_DEG, ConeInputs, RunMetrics, metrics_from_angles

METRIC_RATE_HZ = 100.0
TWO_BODY_METRIC_NAMES = ("main_cone_deg", "payload_cone_deg", "bend_deg", "max_bend_deg")


@dataclass(frozen=True)
class TwoBodyMetrics(RunMetrics):
    """RunMetrics of the instrument body, and each body's cone and the bend (deg, means over
    the last second) with the largest bend of the run."""

    main_cone_deg: float = float("nan")
    payload_cone_deg: float = float("nan")
    bend_deg: float = float("nan")
    max_bend_deg: float = float("nan")


def two_body_metrics(vehicle: Vehicle, scenarios: Sequence[Scenario], duration_s: float,
                     rate_hz: float = METRIC_RATE_HZ,
                     spec_deg: float = SPEC_LIMIT_DEG) -> list[TwoBodyMetrics]:
    """The metrics of each scenario's two-body run of `duration_s` from burnout."""
    rate = min(rate_hz, METRIC_RATE_HZ)
    n = round(duration_s * rate)
    t = np.asarray(np.arange(n + 1) * (1.0 / rate), dtype=np.float64)
    out = []
    tables: dict[tuple[object, ...], AeroTables] = {}  # runs that share their aerodynamics
    for sc in scenarios:
        model, y, h, per = _setup(vehicle, sc, rate, tables)
        states = np.empty((n + 1, kernel.STATE))
        states[0] = y
        kernel.rk4(y, h, 0, n * per, per, model.packed, model.tables, states[1:])
        obs = TwoBodyObserver(vehicle, sc, model).observe(t, states)
        cone = ConeInputs(obs.roll_rate_rad_s[None], obs.stiffness_n_m_rad[None],
                          obs.damping_n_m_s_rad[None], vehicle.ixx_kg_m2, vehicle.iyy_kg_m2)
        base = metrics_from_angles(t, obs.pitch_rad[None], obs.yaw_rad[None], spec_deg,
                                   rates_rad_s=(obs.pitch_rate_rad_s[None],
                                                obs.yaw_rate_rad_s[None]), cone=cone)[0]
        run = readings(model, t, states)
        main, payload, bend = run.final()
        out.append(TwoBodyMetrics(**vars(base), main_cone_deg=main, payload_cone_deg=payload,
                                  bend_deg=bend, max_bend_deg=float(run.bend_deg.max())))
    return out


def _setup(vehicle: Vehicle, sc: Scenario, rate_hz: float,
           tables: dict[tuple[object, ...], AeroTables]):
    """sim.twobody_stepper.two_body_setup with the aerodynamic tables (600 s at 100 Hz, a
    tenth of a flight's cost) shared by the runs whose fields they read are equal."""
    key = (sc.restoring_scale, sc.damping_scale, sc.arbitrary_moment, sc.arbitrary_moment_law)
    aero = tables.get(key)
    if aero is None:
        aero = tables[key] = aerodynamic_tables(vehicle, sc)
    params = two_body_params(vehicle, sc)
    y0 = initial_state(vehicle, sc)
    h, per = step_for(params, y0, rate_hz)
    return TwoBodyModel(params, aero), y0.flat(), h, per

"""The sweep's exo-cone columns (issue 13) against independent references.

- The single-run path: `sim.simulation.simulate` of each drawn scenario and
  `sim.coning.exo_cone_of` of its observation (every state at the output rate, the
  model's own coefficients), against the sweep's fast path (coarse steps on the rigid
  states after burnout, rates from the Hermite interpolant, coefficients from the affine
  model) and its exact path. Tolerance 1e-4 deg on the cone and the 6 s extrapolation,
  1e-5 /s on the growth rate: the fast path's measured error is at most 2.2e-5 deg and
  1.5e-6 /s over 30 s case5, normal and lock-in sweeps (docs/sweep.md).
- Closed form: a torque-free symmetric rigid body (no restoring or damping moment, a
  constant roll rate p, rigid, nothing else acting) keeps |w_t| from its initial rates, so
  its cone is atan(I |w_t| / (Ixx p)) for ever (the rate vector turns at Ixx p / I; the
  roll-period mean shrinks it by sinc(pi Ixx / I) = 1 - 6e-5 here: tolerance 1e-3
  relative), with zero growth.
"""

from __future__ import annotations

import math

import pytest
from conftest import constant_vehicle, quiet
from sweep_cases import sweep_of

from sim.coning import exo_cone_of
from sim.simulation import simulate
from sweep.chunk import run_chunk
from sweep.spec import make_spec, run_scenario

CONE_TOL_DEG = 1e-4
GROWTH_TOL_PER_S = 1e-5


def _dispersed_case5():
    return sweep_of("case5", ["restoring_scale=normal(1,0.1)", "damping_scale=normal(1,0.1)",
                              "roll_rate_scale=normal(1,0.05)"], 4, duration=30.0, seed=5)


@pytest.fixture(scope="module")
def single_run_cones(nitehawk) -> list:
    """exo_cone_of(simulate(scenario)) of each run of the sweep below: the reference of
    both methods, computed once (it depends on neither)."""
    spec = _dispersed_case5()
    return [exo_cone_of(simulate(run_scenario(spec, k), vehicle=nitehawk).observation,
                        nitehawk.ixx_kg_m2, nitehawk.iyy_kg_m2) for k in range(spec.n)]


@pytest.mark.slow
@pytest.mark.parametrize("method", ["fast", "exact"])
def test_sweep_exo_cone_equals_the_single_run_path(nitehawk, single_run_cones, method):
    """Four case5 runs to 30 s (vacuum at about 24.5 s) with the restoring, damping and
    roll-rate scales dispersed: every run reaches vacuum and each exo-cone column equals
    exo_cone_of(simulate(scenario)) within the tolerances above. The cones differ from
    run to run by far more than the tolerance, so a wrong run order or a shared
    coefficient would show."""
    spec = _dispersed_case5()
    res = run_chunk(spec, nitehawk, range(spec.n), method=method)
    cones = []
    assert len(single_run_cones) == spec.n
    for k, ref in enumerate(single_run_cones):
        assert ref.reached and res.vacuum_reached[k] == 1.0
        assert abs(res.exo_cone_deg[k] - ref.cone_deg) <= CONE_TOL_DEG
        assert abs(res.paper_extrapolation_deg[k] - ref.paper_extrapolation_deg) <= CONE_TOL_DEG
        assert abs(res.cone_growth_per_s[k] - ref.growth_per_s) <= GROWTH_TOL_PER_S
        cones.append(ref.cone_deg)
    assert max(cones) - min(cones) > 100 * CONE_TOL_DEG


@pytest.mark.parametrize("method", ["fast", "exact"])
def test_torque_free_sweep_has_the_closed_form_cone(nitehawk, method):
    """Vacuum (stiffness and damping zero), constant roll rate 27.7 rad/s times the drawn
    roll_rate_scale, drawn initial pitch and yaw rates: each run's exo cone is
    atan(I hypot(w2, w3) / (Ixx p)) of its own draws (1e-3 relative), its growth zero
    (1e-6 /s), vacuum reached at once; and the peak total angle, what the sweep used to
    measure, is not that cone."""
    p0 = 27.7
    veh = constant_vehicle(nitehawk, stiffness=0.0, damping=0.0, roll_rate=p0)
    base = quiet(duration_s=20.0, rate_hz=200.0, pitch_rad=0.0, yaw_rad=0.0)
    spec = make_spec(base, ["pitch_rate_rad_s=uniform(0.002,0.02)",
                            "yaw_rate_rad_s=uniform(-0.01,0.01)",
                            "roll_rate_scale=uniform(0.9,1.1)"], 5, 11, "torque-free")
    res = run_chunk(spec, veh, range(spec.n), method=method)
    for k in range(spec.n):
        sc = run_scenario(spec, k)
        w_t = math.hypot(sc.pitch_rate_rad_s, sc.yaw_rate_rad_s)
        p = p0 * sc.roll_rate_scale
        closed = math.degrees(math.atan(veh.iyy_kg_m2 * w_t / (veh.ixx_kg_m2 * p)))
        assert res.vacuum_reached[k] == 1.0
        assert res.exo_cone_deg[k] == pytest.approx(closed, rel=1e-3)
        assert abs(res.cone_growth_per_s[k]) < 1e-6
        # Starting at zero angle, the axis traces a circle through the origin: the peak
        # total angle is its diameter, 2 tan(cone), not the cone.
        assert res.peak_angle_deg[k] > 1.5 * closed

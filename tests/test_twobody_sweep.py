"""The sweep's two-body path (sweep.twobody) and its hook in `burnout sweep`.

References: the torque-free cone of a symmetric spinner, theta = atan(I w_t / (Ixx p))
with the initial transverse rate w_t and spin p (constant in vacuum: the angular
momentum is conserved and, with a stiff undamped joint, the vehicle stays one body); the
whirl's closed-form sign, zeta (p - w_j) (sim.twobody.whirl_growth_per_s): the soft joint
above its critical speed bends, the stiff one does not.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from burnout.cli import main
from sim.scenario import Scenario, load_scenario
from sweep.storage import read_results
from sweep.twobody import TWO_BODY_METRIC_NAMES, two_body_metrics


def test_vacuum_cone_is_the_torque_free_closed_form(nitehawk):
    """Vacuum (restoring_scale = 0), stiff undamped joint (1e6 lb-in/rad), p = 27.7 rad/s,
    w_t = 0.02 rad/s (a 7 deg cone): every body's cone and the instruments' exo cone equal
    atan(I w_t / (Ixx p)) within 1 % (the bend's share of the inertia is below that), the
    bend stays under 0.05 deg, and the cone does not grow (|growth| < 1e-3 /s)."""
    sc = Scenario(vehicle="nitehawk9", two_body=True, restoring_scale=0.0, damping_scale=0.0,
                  pitch_rad=0.0, yaw_rad=0.0, pitch_rate_rad_s=0.02, yaw_rate_rad_s=0.0)
    p0 = float(nitehawk.roll_rate_rad_s(np.zeros(1))[0])
    closed = math.degrees(math.atan(nitehawk.iyy_kg_m2 * 0.02 / (nitehawk.ixx_kg_m2 * p0)))
    (m,) = two_body_metrics(nitehawk, [sc], 3.0)
    assert m.vacuum_reached == 1.0
    for cone in (m.exo_cone_deg, m.main_cone_deg, m.payload_cone_deg):
        assert cone == pytest.approx(closed, rel=1e-2)
    assert m.max_bend_deg < 0.05
    assert abs(m.cone_growth_per_s) < 1e-3


@pytest.mark.slow
def test_soft_joint_whirls_and_stiff_does_not(nitehawk):
    """Vacuum, 5 % joint damping, roll x1.1: at 7.6e4 lb-in/rad (w_j = 23 rad/s below
    p = 30.5) the whirl grows (closed form zeta (p - w_j) > 0): after 30 s the bend exceeds
    1 deg and the payload cones wider than the main body; at 1e6 lb-in/rad (w_j above p)
    the bend stays below 0.05 deg."""
    base = dict(vehicle="nitehawk9", two_body=True, restoring_scale=0.0, damping_scale=0.0,
                joint_damping_ratio=0.05, roll_rate_scale=1.1, pitch_rate_rad_s=0.3)
    soft, stiff = two_body_metrics(nitehawk, [Scenario(**base, joint_stiffness_scale=0.076),
                                              Scenario(**base, joint_stiffness_scale=1.0)], 30.0)
    assert soft.bend_deg > 1.0 and soft.payload_cone_deg > soft.main_cone_deg
    assert stiff.max_bend_deg < 0.05


@pytest.mark.slow
def test_burnout_sweep_of_a_two_body_scenario_uses_the_two_body_model(tmp_path, capsys,
                                                                      nitehawk):
    """`burnout sweep` of a two-body scenario (fast and exact methods alike) gives each run
    the two-body metrics of its drawn scenario, not the modal model's."""
    path = tmp_path / "tb.toml"
    path.write_text('format = "burnout-scenario/1"\nname = "tb"\nvehicle = "nitehawk9"\n'
                    "two_body = true\nbent_payload = true\njoint_stiffness_scale = 0.076\n"
                    "joint_damping_ratio = 0.05\npitch_rate_rad_s = 0.882\nyaw_rad = 0.035\n")
    out = tmp_path / "r.csv"
    assert main(["sweep", str(path), "--n", "2", "--duration", "2", "--in-process", "--quiet",
                 "--vary", "roll_rate_scale=normal(1,0.05)", "--out", str(out)]) == 0
    definition, res = read_results(out)
    sc = load_scenario(str(path))
    drawn = [sc.with_overrides({"roll_rate_scale": float(v), "duration_s": 2.0})
             for v in res.params["roll_rate_scale"]]
    expect = two_body_metrics(nitehawk, drawn, 2.0, float(definition["rate_hz"]))
    np.testing.assert_allclose(res.peak_angle_deg, [m.peak_angle_deg for m in expect],
                               rtol=1e-9)
    # the modal model's peak for the same draws differs (the payload bends on the joint)
    assert not np.allclose(res.peak_angle_deg, 2.23, atol=0.05)
    # Each body's cone and the bend are columns of the results file (issue 13: reported in
    # the sweep), the two-body run's own, read back from the file.
    assert definition["two_body_metrics"] == list(TWO_BODY_METRIC_NAMES)
    for name in TWO_BODY_METRIC_NAMES:
        np.testing.assert_allclose(res.extra[name], [getattr(m, name) for m in expect],
                                   rtol=1e-9)
    assert np.all(res.extra["max_bend_deg"] >= res.extra["bend_deg"])  # max over the run
    assert np.all(res.extra["bend_deg"] > 0)

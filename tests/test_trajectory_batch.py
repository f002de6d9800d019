"""The batched trajectory (sim.trajectory_batch) against closed forms and the single path.

References: the vacuum parabola x0 + v0 t, z0 + w0 t - g t^2 / 2 under constant gravity
and its apogee and impact times (as tests/test_trajectory.py checks the single path);
Tsiolkovsky's rocket equation v = s ve ln(m0 / m) - g (t - t_lift) for a vertical burn
in vacuum (a thrust scale s scales the impulse at the same mass flow, so the exhaust
speed), t_lift the root of thrust = weight found here on a fine grid; and
`sim.trajectory.fly` (scipy DOP853, rtol 1e-9) for the same inputs: apogee altitude
within 1e-4 relative (the issue's 0.1 % with margin), event times within 10 ms (one
sample of a 100 Hz whole-flight run), states at the samples within 1 m and 0.05 m/s
(1e-5 of their scale), thrust scales on both sides of 1.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.launch import LaunchConditions, Wind
from sim.launch_vehicle import load_launch_vehicle
from sim.trajectory import fly
from sim.trajectory_batch import fly_batch, geodetic, ground_range_m
from sim.units import G0_M_S2

VACUUM = dict(earth="flat", gravity="constant", drag=False)


@pytest.fixture(scope="module")
def nitehawk_lv():
    return load_launch_vehicle("nitehawk9")


CASES = [
    LaunchConditions(elevation_deg=85.0, pad_hold_s=2.0),
    LaunchConditions(elevation_deg=80.0, azimuth_deg=30.0, wind=Wind.constant(10.0, -5.0),
                     thrust_scale=0.97, pad_hold_s=2.0),
    LaunchConditions(elevation_deg=89.0, azimuth_deg=200.0, thrust_scale=1.05,
                     wind=Wind.constant(-4.0, 7.0), pad_hold_s=2.0),
    LaunchConditions(elevation_deg=75.0, rail_length_m=12.0, pad_hold_s=2.0,
                     wind=Wind((0.0, 5000.0, 12000.0), (2.0, 15.0, 30.0), (0.0, -3.0, 5.0))),
]


@pytest.mark.slow
def test_batch_agrees_with_the_single_path(nitehawk_lv):
    # One layered wind among constant ones: give every run the same layer altitudes.
    layers = CASES[3].wind.altitude_m
    conds = [c if c.wind.altitude_m == layers else LaunchConditions(
        **{**c.__dict__, "wind": Wind(layers, (c.wind.east_m_s[0],) * 3,
                                      (c.wind.north_m_s[0],) * 3)}) for c in CASES]
    t_s = np.arange(21.6, 60.0, 0.05)
    bf = fly_batch(nitehawk_lv, conds, sample_times_s=t_s)
    for r, c in enumerate(conds):
        tr = fly(nitehawk_lv, c)
        for name in ("rail_exit", "atmosphere_exit", "apogee", "impact"):
            assert bf.events[name][r] == pytest.approx(tr.event_time(name), abs=0.01), name
        apo = tr.sample([tr.event_time("apogee")])
        _, _, alt = geodetic(bf, bf.event_states["apogee"])
        assert alt[r] == pytest.approx(apo.alt_msl_m[0], rel=1e-4)
        y, _ = tr.states(t_s)
        assert np.max(np.abs(bf.samples[:3, r] - y[:3])) < 1.0
        assert np.max(np.abs(bf.samples[3:, r] - y[3:])) < 0.05
        dense = tr.sample(np.arange(0.0, tr.end_s, 0.005))
        assert bf.max_mach[r] == pytest.approx(float(np.max(dense.mach)), rel=1e-4)
        end = tr.sample([tr.event_time("impact")])
        lat, lon, _ = geodetic(bf, bf.event_states["impact"])
        assert (lat[r], lon[r]) == pytest.approx((end.lat_deg[0], end.lon_deg[0]), abs=1e-4)


def test_a_run_is_the_same_whichever_batch_flies_it(nitehawk_lv):
    """Each run has its own step control: its numbers do not depend on the other runs of
    its batch (to rounding), so a sweep's run does not depend on its chunk."""
    conds = [LaunchConditions(elevation_deg=e, thrust_scale=s, pad_hold_s=2.0)
             for e, s in ((84.0, 1.0), (86.5, 0.97), (88.0, 1.02))]
    t_s = np.linspace(22.0, 40.0, 7)
    together = fly_batch(nitehawk_lv, conds, sample_times_s=t_s)
    alone = fly_batch(nitehawk_lv, conds[1:2], sample_times_s=t_s)
    for name in ("apogee", "impact", "atmosphere_exit"):
        assert together.events[name][1] == pytest.approx(alone.events[name][0], rel=1e-12)
    np.testing.assert_allclose(together.samples[:, 1], alone.samples[:, 0], rtol=1e-9,
                               atol=1e-9)


def test_vacuum_coast_is_the_parabola():
    lv = load_launch_vehicle("single-stage-check")
    conds = [LaunchConditions(elevation_deg=el, azimuth_deg=az, **VACUUM)
             for el, az in ((70.0, 30.0), (85.0, 250.0))]
    t0 = lv.stages[0].burn_end_s  # thrust ends: from here only gravity acts
    t = np.linspace(t0, t0 + 60.0, 200)
    bf = fly_batch(lv, conds, sample_times_s=t)
    for r in range(2):
        y0 = bf.samples[:, r, 0]
        dt = t - t0
        expect = y0[:3, None] + y0[3:, None] * dt
        expect[2] -= 0.5 * G0_M_S2 * dt**2
        scale = float(np.max(np.abs(bf.samples[:3, r])))
        assert np.max(np.abs(bf.samples[:3, r] - expect)) / scale < 1e-6
        w0, z0 = float(y0[5]), float(y0[2])
        assert bf.events["apogee"][r] == pytest.approx(t0 + w0 / G0_M_S2, rel=1e-6)
        t_imp = t0 + (w0 + math.sqrt(w0**2 + 2 * G0_M_S2 * z0)) / G0_M_S2
        assert bf.events["impact"][r] == pytest.approx(t_imp, rel=1e-6)
        # On a flat Earth the range is the horizontal distance of the parabola's end.
        x_imp = y0[:2] + y0[3:5] * (t_imp - t0)
        assert ground_range_m(bf, bf.event_states["impact"])[r] == pytest.approx(
            float(np.hypot(*x_imp)), rel=1e-6)


def test_vertical_vacuum_burn_follows_the_rocket_equation():
    lv = load_launch_vehicle("single-stage-check")
    st = lv.stages[0]
    scales = (1.0, 0.9, 1.1)
    # Liftoff: where thrust first exceeds the weight (a fine grid, independent of the
    # integrator, which lifts off by itself when the rail stops holding the vehicle).
    grid = np.linspace(0.0, st.burn_end_s, 400001)
    t = np.linspace(0.5, st.burn_end_s, 40)
    bf = fly_batch(lv, [LaunchConditions(elevation_deg=90.0, thrust_scale=s, **VACUUM)
                        for s in scales], sample_times_s=t)
    for r, s in enumerate(scales):
        t_lift = grid[np.argmax(lv.thrust_n(grid, s) > lv.mass_kg(grid) * G0_M_S2)]
        m_lift = float(lv.mass_kg(t_lift))
        v = s * st.exhaust_speed_m_s * np.log(m_lift / lv.mass_kg(t)) - G0_M_S2 * (t - t_lift)
        assert bf.samples[5, r] == pytest.approx(np.where(t > t_lift, v, 0.0), rel=1e-5,
                                                 abs=1e-3)


def test_shared_fields_must_be_shared(nitehawk_lv):
    with pytest.raises(ValueError, match="pad_hold_s"):
        fly_batch(nitehawk_lv, [LaunchConditions(pad_hold_s=0.0),
                                LaunchConditions(pad_hold_s=2.0)])

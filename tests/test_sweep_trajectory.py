"""The trajectory sweep (sweep.trajectory): launch fields varied, each run on its own
trajectory and its own trajectory-derived f1, f2.

References: the single-run path for the same inputs, `sim.flight_aero.fly_scenario`
(scipy DOP853) for the trajectory and `sim.model.build_model` of the trajectory
scenario through `sim.integrate.integrate` and `sweep.metrics.run_metrics` for the
burnout window. Tolerances: apogee 1e-4 relative, event times 10 ms (one sample of a
100 Hz flight), impact point 1e-4 deg; the attitude metrics within the fast path's own
tolerances against the single-run path (docs/sweep.md: 1e-3 deg, 1e-3 Hz here, over a
33 s window with 20-40 deg angles), the vacuum time within one output sample.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from burnout.cli import main
from sim.coning import exo_cone_of
from sim.flight_aero import fly_scenario
from sim.integrate import integrate
from sim.model import build_model
from sim.scenario import load_scenario
from sweep import ProbeCache, make_spec, run_chunk, run_sweep
from sweep.metrics import run_metrics
from sweep.storage import read_results
from sweep.trajectory import TRAJECTORY_METRIC_NAMES

WINDOW_S = 33.0  # the flight scenario's vacuum window (burnout sweep's default)
RATE_HZ = 200.0


@pytest.fixture(scope="module")
def window():
    sc = load_scenario("flight")
    return sc.with_overrides({"flight": False, "duration_s": WINDOW_S, "rate_hz": RATE_HZ})


def _main(capsys, *args: str) -> tuple[int, str, str]:
    try:
        code = main(list(args))
    except SystemExit as exc:
        code = int(exc.code or 0)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


@pytest.mark.slow
def test_zero_spread_reproduces_the_single_run(window, nitehawk):
    """A degenerate distribution (sd 0) of the launch fields: every run is the nominal
    flight, and its metrics are the single-run path's."""
    sc = window.with_overrides({"launch_elevation_deg": 84.0, "thrust_scale": 0.98,
                                "wind_east_m_s": 6.0})
    spec = make_spec(sc, ["launch_elevation_deg=normal(84,0)", "thrust_scale=normal(0.98,0)",
                          "wind_east_m_s=normal(6,0)"], 3, 0, "flight")
    assert spec.trajectory
    res = run_chunk(spec, nitehawk, [0, 1, 2])
    cols = res.columns()
    # The attitude: the trajectory scenario's model, one run at a time.
    run = integrate(build_model(nitehawk, sc), WINDOW_S, RATE_HZ)
    ref = run_metrics(run)
    # 1e-3 deg, or 2e-4 of the angle: this window cones to 24-26 deg, where the sweep's
    # path (batched trajectory, its tables, the fast path) measured 0.7-1.6e-4 of the
    # angle from the single run (1.9e-3 deg at thrust scale 1, 3.8e-3 at 0.98); the 1e-4
    # deg of docs/sweep.md is for the paper windows' 2 deg angles, 5e-5 of them.
    for r in range(3):
        assert cols["peak_angle_deg"][r] == pytest.approx(ref.peak_angle_deg, abs=1e-3, rel=2e-4)
        assert cols["exit_angle_deg"][r] == pytest.approx(ref.exit_angle_deg, abs=1e-3, rel=2e-4)
        assert cols["exo_cone_deg"][r] == pytest.approx(ref.exo_cone_deg, abs=1e-3, rel=2e-4)
        assert cols["yaw_frequency_hz"][r] == pytest.approx(ref.yaw_frequency_hz, abs=1e-3)
        assert cols["vacuum_reached"][r] == ref.vacuum_reached
    # The trajectory: scipy's, one run.
    tr = fly_scenario(nitehawk, sc)
    apo = tr.sample([tr.event_time("apogee")])
    imp = tr.sample([tr.event_time("impact")])
    burn = tr.sample([tr.burnout_s])
    dense = tr.sample(np.arange(0.0, tr.end_s, 0.005))
    expect = {"apogee_time_s": (tr.event_time("apogee"), 0.01, 0),
              "atmosphere_exit_time_s": (tr.event_time("atmosphere_exit"), 0.01, 0),
              "impact_time_s": (tr.event_time("impact"), 0.01, 0),
              "burnout_time_s": (tr.burnout_s, 1e-9, 0),
              "apogee_alt_m": (apo.alt_msl_m[0], 0, 1e-4),
              "burnout_alt_m": (burn.alt_msl_m[0], 0, 1e-4),
              "burnout_mach": (burn.mach[0], 0, 1e-4),
              "max_mach": (float(np.max(dense.mach)), 0, 1e-4),
              "impact_lat_deg": (imp.lat_deg[0], 1e-4, 0),
              "impact_lon_deg": (imp.lon_deg[0], 1e-4, 0)}
    for name, (value, abs_tol, rel_tol) in expect.items():
        np.testing.assert_allclose(cols[name], value, atol=abs_tol, rtol=rel_tol, err_msg=name)
    # The impact range against the haversine distance of the single path's impact point
    # (on a sphere of the site's radius: the ellipsoid's latitudes put 0.5 % within it).
    site = tr.conditions.site
    p1, p2 = math.radians(site.latitude_deg), math.radians(imp.lat_deg[0])
    dl = math.radians(imp.lon_deg[0] - site.longitude_deg)
    hav = math.sin((p2 - p1) / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    arc = 2 * site.earth_radius_m * math.asin(math.sqrt(hav))
    np.testing.assert_allclose(cols["impact_range_m"], arc, rtol=5e-3)
    # Vacuum: the single run's exo cone says when, from burnout.
    cone = exo_cone_of(run.observation, nitehawk.ixx_kg_m2, nitehawk.iyy_kg_m2)
    np.testing.assert_allclose(cols["vacuum_time_s"], tr.burnout_s + cone.t_vacuum_s,
                               atol=1.0 / RATE_HZ + 1e-9)


@pytest.mark.slow
def test_runs_differ_and_follow_the_physics(window, nitehawk):
    """Dispersed launch angle and thrust: every run its own trajectory. A steeper launch
    flies higher and lands nearer (the ballistic range falls as the elevation nears 90
    deg); more thrust flies higher."""
    spec = make_spec(window, ["launch_elevation_deg=uniform(80,89)",
                              "thrust_scale=uniform(0.96,1.0)"], 24, 3, "flight")
    res = run_chunk(spec, nitehawk, np.arange(24))
    el, ts = res.params["launch_elevation_deg"], res.params["thrust_scale"]
    apo, rng = res.extra["apogee_alt_m"], res.extra["impact_range_m"]
    # Rank correlations: apogee rises with both; range falls with the elevation.
    from scipy.stats import spearmanr

    assert spearmanr(el, rng).statistic < -0.8
    # Apogee, corrected for thrust to first order, rises with the elevation.
    fit = np.linalg.lstsq(np.column_stack([el, ts, np.ones_like(el)]), apo, rcond=None)[0]
    assert fit[0] > 0 and fit[1] > 0
    assert np.unique(np.round(res.exo_cone_deg, 6)).size > 1  # the attitude differs too


@pytest.mark.slow
def test_deterministic_with_the_seed_whatever_the_chunks(window, nitehawk):
    varies = ["launch_elevation_deg=normal(85,1)", "thrust_scale=normal(1,0.02)",
              "wind_north_m_s=normal(0,5)"]
    spec = make_spec(window, varies, 6, 11, "flight")
    cache = ProbeCache()
    whole = run_chunk(spec, nitehawk, np.arange(6), cache=cache).columns()
    part = run_chunk(spec, nitehawk, [4, 5], cache=cache).columns()
    for name in ("launch_elevation_deg", "thrust_scale", "apogee_alt_m", "impact_time_s",
                 "exo_cone_deg", "peak_angle_deg"):
        np.testing.assert_allclose(part[name], whole[name][4:], rtol=1e-9, err_msg=name)
    other = run_chunk(make_spec(window, varies, 6, 12, "flight"), nitehawk, [4, 5]).columns()
    assert not np.allclose(other["apogee_alt_m"], part["apogee_alt_m"])


@pytest.mark.slow
def test_results_file_carries_the_trajectory_columns_and_resumes(window, nitehawk, tmp_path):
    spec = make_spec(window, ["launch_elevation_deg=normal(85,0.5)"], 4, 0, "flight")
    out = tmp_path / "r.csv"
    first = run_sweep(spec, nitehawk, out, chunk=2, in_process=True, max_chunks=1,
                      progress=None)
    assert first.computed == 2 and not first.complete
    again = run_sweep(spec, nitehawk, out, chunk=2, in_process=True, progress=None)
    assert again.skipped == 2 and again.computed == 2 and again.complete
    definition, res = read_results(out)
    assert definition["trajectory_metrics"] == list(TRAJECTORY_METRIC_NAMES)
    assert tuple(res.extra) == TRAJECTORY_METRIC_NAMES
    assert np.all(res.extra["apogee_alt_m"] > 2e5)  # hundreds of km: a real flight
    header = out.read_text().splitlines()[1].split(",")
    assert header[-len(TRAJECTORY_METRIC_NAMES):] == list(TRAJECTORY_METRIC_NAMES)


def test_sweeps_without_launch_fields_keep_their_columns(nitehawk):
    spec = make_spec(load_scenario("case5"), ["roll_rate_scale=normal(1,0.05)"], 2, 0, "case5")
    assert not spec.trajectory and "trajectory_metrics" not in spec.definition()


@pytest.mark.slow
def test_flight_sweep_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "f.csv"
    code, stdout, _ = _main(capsys, "sweep", "flight", "--n", "3", "--in-process", "--quiet",
                            "--vary", "launch_elevation_deg=normal(85,1)",
                            "--vary", "thrust_scale=normal(1,0.02)",
                            "--vary", "wind_east_m_s=normal(0,5)", "--out", str(out))
    assert code == 0
    assert "sweep flight: 3 runs, 33 s at 200 Hz" in stdout  # the window reaches vacuum
    assert "trajectory (p5, median, p95):" in stdout and "apogee" in stdout
    definition, res = read_results(out)
    assert definition["scenario_fields"]["flight"] is False  # type: ignore[index]
    assert len(res) == 3 and np.all(np.isfinite(res.extra["impact_range_m"]))


@pytest.mark.parametrize("vary, words", [
    ("launch_elevation_deg=normal(95,1)", ("--vary", "launch_elevation_deg", "90 deg")),
    ("thrust_scale=normal(-1,0.1)", ("--vary", "thrust_scale", "above 0")),
    ("pad_hold_s=normal(2,0.1)", ("--vary", "pad_hold_s", "shared")),
])
def test_bad_trajectory_input_is_one_line_exit_2(capsys, vary, words):
    code, stdout, stderr = _main(capsys, "sweep", "flight", "--n", "4", "--in-process",
                                 "--quiet", "--duration", "2", "--vary", vary)
    assert code == 2 and stdout == ""
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and all(w in lines[0] for w in words), stderr


def test_trajectory_sweep_of_a_window_scenario_needs_no_flight_flag(window):
    # A launch field varied on a burnout-window scenario: a trajectory sweep too.
    sc = dataclasses.replace(window, aero_source="trajectory")
    assert make_spec(sc, ["wind_north_m_s=normal(0,3)"], 2, 0, "x").trajectory

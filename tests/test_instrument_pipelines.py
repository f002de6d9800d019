"""One scenario with sensor faults through every path that produces instrument readings:
`burnout simulate --out`, `burnout run --speed max` recorded to MCAP, and `burnout replay
--scenario` (replay.load.simulate_scenario, what that command runs). The readings must be
equal bit for bit, with and without a sensor preset. (The sweep produces no instrument
readings: it compares attitude metrics only.)

The regression this guards: with a scenario's ``gyro.y:bias=1`` and ``--sensors
mems-typical``, `simulate` reported the bias and `replay --scenario` silently did not.
The bias's size is checked against the same run without faults (independent of how the
readings are produced: a constant step of exactly 1 rad/s on gyro y and nothing else).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from burnout.cli import main
from replay.load import simulate_scenario
from telemetry.mcap_reader import read_messages
from telemetry.npz_log import read_npz

FAULTS = ("gyro.y:bias=1@0-; accel.x:dropout@0.05-0.07; gyro.z:stuck@0.1-0.12; "
          "yaw_gyro:nan@0.15-0.16; accel:saturate=20@0.17-")
NAMES = ("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s", "accel_x_m_s2", "accel_y_m_s2",
         "accel_z_m_s2", "yaw_gyro_rad")
MCAP_KEYS = {"/imu/gyro": ("x_rad_s", "y_rad_s", "z_rad_s", "yaw_gyro_rad"),
             "/imu/accel": ("x_m_s2", "y_m_s2", "z_m_s2")}
N = 201  # 0.2 s at 1 kHz, both ends


def _scenario(tmp_path, faults: str) -> str:
    path = tmp_path / f"faulty{len(faults)}.toml"
    path.write_text('format = "burnout-scenario/1"\nname = "faulty"\nduration_s = 0.2\n'
                    f'seed = 11\nsensor_faults = "{faults}"\n')
    return str(path)


def _matrix(columns) -> np.ndarray:
    return np.column_stack([np.asarray(columns[n], dtype=float) for n in NAMES])


def _simulate(tmp_path, scenario: str, preset: str | None) -> np.ndarray:
    out = tmp_path / "sim.npz"
    extra = ["--sensors", preset] if preset else []
    assert main(["simulate", scenario, "--out", str(out), *extra]) == 0
    return _matrix(read_npz(out).channels)


def _run(tmp_path, scenario: str, preset: str | None) -> np.ndarray:
    out = tmp_path / "run.mcap"
    extra = ["--sensors", preset] if preset else []
    assert main(["run", scenario, "--speed", "max", "--no-mavlink", "--mcap", str(out),
                 *extra]) == 0
    rows: dict[str, list[list[float]]] = {topic: [] for topic in MCAP_KEYS}
    for topic, _t, d in read_messages(out):
        if topic in MCAP_KEYS:
            # JSON has no NaN: the recorder writes null for a NaN or dropped reading
            rows[topic].append([math.nan if d[k] is None else d[k] for k in MCAP_KEYS[topic]])
    g, a = np.array(rows["/imu/gyro"]), np.array(rows["/imu/accel"])
    return np.column_stack([g[:, 0:3], a, g[:, 3]])


def _replay(scenario: str, preset: str | None) -> np.ndarray:
    return _matrix(simulate_scenario(scenario, preset).channels)


@pytest.mark.parametrize("preset", ["mems-typical", None])
@pytest.mark.slow
def test_every_path_gives_the_same_faulted_readings(tmp_path, preset):
    scenario = _scenario(tmp_path, FAULTS)
    sim = _simulate(tmp_path, scenario, preset)
    run = _run(tmp_path, scenario, preset)
    replay = _replay(scenario, preset)
    assert sim.shape == run.shape == replay.shape == (N, 7)
    np.testing.assert_array_equal(run, sim)  # NaN where NaN, every bit elsewhere
    np.testing.assert_array_equal(replay, sim)
    # the faults are there (not only equal): NaN in the dropout and the nan windows
    assert np.isnan(sim[50:70, 3]).all() and not np.isnan(sim[:50, 3]).any()
    assert np.isnan(sim[150:160, 6]).all() and not np.isnan(sim[:150, 6]).any()
    assert (sim[100:120, 2] == sim[99, 2]).all()
    assert np.nanmax(np.abs(sim[170:, 3:6])) <= 20.0


@pytest.mark.slow
def test_the_scenario_bias_reaches_replay(tmp_path):
    """The reported bug: `replay --scenario` with a preset dropped the scenario's
    gyro.y bias that `simulate` applied. Against the same scenario without faults
    (same seed, so the same noise): exactly +1 rad/s on gyro y, nothing else changed."""
    clean = _replay(_scenario(tmp_path, ""), "mems-typical")
    biased = _replay(_scenario(tmp_path, "gyro.y:bias=1@0-"), "mems-typical")
    np.testing.assert_array_equal(biased[:, 1], clean[:, 1] + 1.0)
    # a fault acts on its channel's output only: the yaw-gyro trace is its own channel
    np.testing.assert_array_equal(biased[:, [0, 2, 3, 4, 5, 6]], clean[:, [0, 2, 3, 4, 5, 6]])

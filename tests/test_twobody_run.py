"""The two-body joint model in `burnout simulate` and `burnout run` (sim.twobody_stepper).

References: `burnout simulate --out` of the same scenario (the run's recorded gyro must
equal it bit for bit: one integrator, one instrument pipeline); the two-body run's own
states (a strapdown gyro's reading has the norm of its body's inertial angular velocity,
|R^T w| = |w|, whatever the frame mapping); the paced loop's sample count (k = 0..n,
every sample sent: count-based, no timing assertion).
"""

from __future__ import annotations

import socket

import numpy as np
import pytest

from burnout.cli import main
from sim.scenario import load_scenario
from sim.twobody import instrument_body
from sim.twobody_stepper import TwoBodyStepper, two_body_flight
from telemetry.mcap_reader import read_messages
from telemetry.npz_log import read_npz

GYRO = ("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s")


def _scenario(tmp_path, duration_s: float = 0.5) -> str:
    """Case 5 on the soft joint (7.6e4 lb-in/rad, the table's 1e6 times 0.076), 5 % joint
    damping, the payload given a bend by the initial rates."""
    path = tmp_path / "twobody.toml"
    path.write_text('format = "burnout-scenario/1"\nname = "twobody"\nvehicle = "nitehawk9"\n'
                    f"duration_s = {duration_s}\nbent_payload = true\ntwo_body = true\n"
                    "joint_stiffness_scale = 0.076\njoint_damping_ratio = 0.05\n"
                    "pitch_rate_rad_s = 0.882\nyaw_rad = 0.035\n")
    return str(path)


def test_stepper_in_chunks_equals_the_whole_run_bit_for_bit(nitehawk, tmp_path):
    """Chunked stepping (lookahead 7, peeks in between) continues the RK4 from the step
    index, so every sample equals the whole-run integration exactly."""
    sc = load_scenario(_scenario(tmp_path, 0.2))
    _, whole = two_body_flight(nitehawk, sc)
    st = TwoBodyStepper(nitehawk, sc, 1.0 / sc.rate_hz, lookahead=7, prefetch=True)
    try:
        got = [st.observe()]
        for k in range(200):
            if k % 13 == 0:
                st.peek(3)
            got.append(st.advance())
    finally:
        st.close()
    for name in ("body_rate_x_rad_s", "body_rate_y_rad_s", "body_rate_z_rad_s", "yaw_rad",
                 "pitch_accel_rad_s2", "specific_force_y_m_s2"):
        assert np.array_equal([getattr(o, name) for o in got], getattr(whole, name)), name
    with pytest.raises(ValueError):
        st.model.retuned(restoring_scale=2.0)


def test_gyro_is_the_instrument_body_of_the_vehicle_file(nitehawk, tmp_path):
    """The gyros sit forward of the joint in nitehawk9 (the payload): the gyro truth's norm
    is the payload's |w| (1e-12), and differs from the main body's once the joint bends
    (the soft joint's whirl makes the two bodies' rates differ by more than 1e-3 rad/s)."""
    assert instrument_body(nitehawk) == "payload"
    sc = load_scenario(_scenario(tmp_path, 0.5))
    run, obs = two_body_flight(nitehawk, sc)
    gyro = np.column_stack([obs.body_rate_x_rad_s, obs.body_rate_y_rad_s, obs.body_rate_z_rad_s])
    w_payload = np.linalg.norm(run.states[:, 11:14], axis=1)
    w_main = np.linalg.norm(run.states[:, 8:11], axis=1)
    np.testing.assert_allclose(np.linalg.norm(gyro, axis=1), w_payload, rtol=1e-12)
    assert np.abs(w_payload - w_main).max() > 1e-3


def _gyro_from_mcap(path) -> np.ndarray:
    keys = ("x_rad_s", "y_rad_s", "z_rad_s")
    return np.array([[d[k] for k in keys] for topic, _t, d in read_messages(path)
                     if topic == "/imu/gyro"])


@pytest.mark.slow
def test_run_at_max_speed_gives_the_simulated_gyro(tmp_path):
    """`burnout run --speed max` of a two-body scenario records the gyro `burnout simulate`
    writes, every bit (ideal sensors and the mems-typical preset, its seeded noise), and
    `burnout replay --scenario` compares against the same."""
    scenario = _scenario(tmp_path, 0.5)
    for extra in ([], ["--sensors", "mems-typical"]):
        npz, mcap = tmp_path / "sim.npz", tmp_path / "run.mcap"
        assert main(["simulate", scenario, "--out", str(npz), *extra]) == 0
        # Ideal sensors: simulate writes no instrument columns; the gyro truth is the body
        # rates (no elastic part in the two-body model).
        names = GYRO if extra else ("body_rate_x_rad_s", "body_rate_y_rad_s",
                                    "body_rate_z_rad_s")
        sim = np.column_stack([read_npz(npz).channels[n] for n in names])
        assert main(["run", scenario, "--speed", "max", "--no-mavlink", "--mcap", str(mcap),
                     *extra]) == 0
        run = _gyro_from_mcap(mcap)
        assert run.shape == sim.shape == (501, 3)
        np.testing.assert_array_equal(run, sim)
        # and `burnout replay --scenario` simulates the same (replay.load.simulate_scenario)
        from replay.load import simulate_scenario

        rep = simulate_scenario(scenario, extra[1] if extra else None).channels
        np.testing.assert_array_equal(np.column_stack([rep[n] for n in GYRO]), sim)


@pytest.mark.slow
def test_paced_run_at_1khz_sends_every_sample(tmp_path):
    """Paced at 1 kHz (speed 1) on loopback: every sample k = 0..300 goes out as a plain
    UDP datagram and into the recording, none skipped (counts, not timing)."""
    from telemetry import udp_plain
    from telemetry.run_config import RunConfig
    from telemetry.runner import Runner

    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 22)
    sock.bind(("127.0.0.1", 0))
    sock.settimeout(5.0)
    sc = load_scenario(_scenario(tmp_path, 0.3))
    mcap = tmp_path / "paced.mcap"
    cfg = RunConfig(sc, mavlink=(), speed=1.0, status="off", mcap=str(mcap),
                    udp=f"127.0.0.1:{sock.getsockname()[1]}")
    summary = Runner(cfg).run()
    grams = [sock.recv(4096) for _ in range(301)]
    sock.close()
    assert summary.samples == 301 and not summary.interrupted
    t = [udp_plain.decode(g).t_s for g in grams]
    np.testing.assert_allclose(t, np.arange(301) / 1000.0, atol=1e-9)
    assert _gyro_from_mcap(mcap).shape == (301, 3)

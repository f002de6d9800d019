"""The command line: round trips through the files it writes, and its bad-input contract."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
from helpers.cli import burnout

from burnout.cli import main
from sim.analysis import oscillation_frequency_hz
from sim.scenario import load_scenario
from sim.simulation import simulate
from telemetry.csv_log import read_csv
from telemetry.npz_log import read_npz

ROOT = Path(__file__).resolve().parent.parent

REQUIRED = [
    "t_s",
    "pitch_rad",
    "yaw_rad",
    "pitch_rate_rad_s",
    "yaw_rate_rad_s",
    "roll_rate_rad_s",
    "roll_angle_rad",
    "total_angle_deg",
]


@pytest.mark.slow
def test_csv_round_trip_columns_units_and_values(tmp_path, capsys):
    out = tmp_path / "run.csv"
    assert main(["simulate", "case1", "--duration", "2", "--rate", "500", "--out", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header[:1] == ["t_s"] and set(REQUIRED) <= set(header)
    tr = read_csv(out)
    assert len(tr) == 1001
    assert tr.t_s[-1] == pytest.approx(2.0)
    # Values: the same as the library's, exactly (repr round-trips floats).
    lib = simulate(load_scenario("case1").with_overrides({"duration_s": 2, "rate_hz": 500}))
    for name in REQUIRED[1:]:
        assert np.array_equal(tr.channels[name], getattr(lib.observation, name)), name
    # Units, independently of the code's labels: angles in rad and rates in rad/s mean the
    # rate column is the time derivative of the angle column; total angle is in degrees.
    dyaw = np.gradient(tr.channels["yaw_rad"], tr.t_s)
    assert np.max(np.abs(dyaw[5:-5] - tr.channels["yaw_rate_rad_s"][5:-5])) < 2e-3
    total = np.degrees(np.hypot(tr.channels["pitch_rad"], tr.channels["yaw_rad"]))
    assert np.allclose(total, tr.channels["total_angle_deg"])
    assert tr.units["pitch_rate_rad_s"] == "rad/s"
    assert "peak total angle" in capsys.readouterr().out


@pytest.mark.slow
def test_npz_keeps_metadata(tmp_path):
    out = tmp_path / "run.npz"
    assert (
        main(
            [
                "simulate",
                "case8-f1",
                "--duration",
                "1",
                "--set",
                "bent_payload=true",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    tr = read_npz(out)
    sc = json.loads(tr.metadata["scenario"])
    assert sc["name"] == "case8-f1" and sc["restoring_scale"] == 0.8 and sc["bent_payload"]
    assert len(tr) == 1001


@pytest.mark.slow
def test_rigid_flag_and_set_reach_the_model(tmp_path):
    """--set restoring_scale changes the run the way the physics says (lower frequency)."""
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    assert main(["simulate", "--duration", "3", "--out", str(a)]) == 0
    assert (
        main(
            [
                "simulate",
                "--duration",
                "3",
                "--rigid",
                "--set",
                "restoring_scale=0.5",
                "--out",
                str(b),
            ]
        )
        == 0
    )
    fa = oscillation_frequency_hz(read_npz(a).t_s, read_npz(a).channels["yaw_rad"], 2.0)
    fb = oscillation_frequency_hz(read_npz(b).t_s, read_npz(b).channels["yaw_rad"], 2.0)
    assert fb / fa == pytest.approx(np.sqrt(0.5), rel=0.02)
    assert json.loads(read_npz(b).metadata["scenario"])["rigid"] is True


@pytest.mark.slow
def test_plot_writes_a_picture(tmp_path):
    """The PNG exists, is a PNG, and is not blank (the traces drew pixels of their colour)."""
    import matplotlib.image as mpimg

    png = tmp_path / "yaw.png"
    assert main(["simulate", "lock-in", "--duration", "4", "--plot", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    img = mpimg.imread(png)
    blue = (img[..., 2] > 0.6) & (img[..., 0] < 0.3)  # matplotlib's default first colour
    assert blue.sum() > 2000


def test_scenarios_json_lists_the_catalogue(capsys):
    assert main(["scenarios", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["name"] for r in rows} >= {"normal", "lock-in", "case7", "rigid-arbitrary"}
    assert next(r for r in rows if r["name"] == "normal")["figure"] == "Fig. 5a"


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "burnout", *args], capture_output=True, text=True, timeout=120
    )


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["simulate", "nosuch"], "scenario 'nosuch': no such scenario"),
        (["simulate", "--set", "bogus=1"], "unknown scenario field 'bogus'"),
        (
            ["simulate", "--set", "restoring_scale=abc"],
            "field 'restoring_scale': expected a number",
        ),
        (["simulate", "--set", "novalue"], "expected FIELD=VALUE"),
        (
            ["simulate", "--duration", "-2"],
            "argument --duration: expected a duration in seconds > 0",
        ),
        (["simulate", "--rate", "abc"], "argument --rate: expected a sample rate in Hz"),
        (["simulate", "--out", "x.txt"], "--out: expected a file name ending in .csv or .npz"),
        (["simulate", "--vehicle", "missing.toml"], "missing.toml: cannot read vehicle file"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, tmp_path, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)  # nothing the command might write lands in the tree
    res = burnout(capsys, *args)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert needle in lines[0]
    assert "Traceback" not in res.stderr


@pytest.mark.slow
def test_bad_input_through_the_real_process():
    """The same contract through `python -m burnout` (the cases above run in process):
    one line, exit status 2, no traceback."""
    res = _run("simulate", "--set", "bogus=1")
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "unknown scenario field 'bogus'" in res.stderr
    assert "Traceback" not in res.stderr


def test_malformed_scenario_and_vehicle_files_on_the_command_line(tmp_path, capsys):
    sc = tmp_path / "mine.toml"
    sc.write_text('format = "burnout-scenario/1"\nrestoring_scale = "lots"\n')
    res = burnout(capsys, "simulate", str(sc))
    assert res.returncode == 2
    assert res.stderr.strip() == (
        f"burnout: error: {sc}: field 'restoring_scale': expected a number, got 'lots'"
    )
    veh = tmp_path / "veh.toml"
    good = resources.files("sim").joinpath("data/vehicles/nitehawk9.toml").read_text()
    veh.write_text(re.sub(r"^weight_lb = .*$", "weight_lb = 3", good, flags=re.MULTILINE))
    res = burnout(capsys, "simulate", "--vehicle", str(veh))
    assert res.returncode == 2
    assert res.stderr.strip() == (
        f"burnout: error: {veh}: field 'mass.weight_lb': expected an "
        "inline table with 'value' and 'source'"
    )


def _readme_commands() -> list[str]:
    text = (ROOT / "README.md").read_text()
    return re.findall(r"```sh\n(.+?)\n```", text)


def test_readme_commands_and_ci_agree():
    """The README opens with the two commands (install + main job, install + tests); the
    main job is `burnout run` on its defaults (tests/test_run_cli.py runs that path), and
    .ci/run calls the README's test command exactly."""
    first, second = _readme_commands()[:2]
    assert first.endswith("&& .venv/bin/burnout run")
    assert "pip install -e '.[test]'" in second and "pytest" in second
    assert second in (ROOT / ".ci" / "run").read_text()


def test_read_csv_reports_line_and_column(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,yaw_rad\n0.0,0.1\n0.001,oops\n")
    with pytest.raises(ValueError, match=r"bad\.csv: line 3, column 'yaw_rad': expected a number"):
        read_csv(bad)


@pytest.mark.slow
def test_modes_command(tmp_path, capsys):
    """burnout modes: the continuous vehicle at its calibration target (the paper's measured
    32 Hz, within 0.5 %), the loose joint lower, a softer joint lower still (a spring in
    series can only lower the frequency); the plot is a non-blank PNG."""
    assert main(["modes", "--json", "--count", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    cont = out["continuous"]["frequencies_hz"]
    loose = out["loose joint"]["frequencies_hz"]
    assert cont[0] == pytest.approx(32.0, rel=0.005)
    assert loose[0] < cont[0]
    assert out["loose joint"]["joint_stiffness_lb_in_rad"] == pytest.approx(1e6)
    assert main(["modes", "--json", "--joint-stiffness", "1e5"]) == 0
    softer = json.loads(capsys.readouterr().out)["loose joint"]["frequencies_hz"]
    assert softer[0] < loose[0]
    png = tmp_path / "modes.png"
    assert main(["modes", "--plot", str(png)]) == 0
    import matplotlib.image as mpimg

    img = mpimg.imread(png)
    assert img.std() > 0.05


@pytest.mark.parametrize(("args", "needle"), [
    (["modes", "--joint-stiffness", "0"], "argument --joint-stiffness: expected a joint"),
    (["modes", "--count", "99"], "--count: expected 1 to 12"),
    (["modes", "--plot", "m.jpg"], "--plot: expected a file name ending in .png"),
])
def test_modes_bad_input(capsys, args, needle):
    res = burnout(capsys, *args)
    assert res.returncode == 2 and needle in res.stderr and len(res.stderr.splitlines()) == 1

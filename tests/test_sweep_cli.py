"""`burnout sweep`: a small sweep end to end, and the one-line bad-input contract (exit 2)."""

from __future__ import annotations

import subprocess
import sys

import pytest

from burnout.cli import main
from sweep.storage import read_results


def _main(capsys, *args: str) -> tuple[int, str, str]:
    try:
        code = main(list(args))
    except SystemExit as exc:  # argparse errors
        code = int(exc.code or 0)
    cap = capsys.readouterr()
    return code, cap.out, cap.err


TINY = ["sweep", "case5", "--n", "4", "--duration", "1", "--in-process", "--quiet"]


@pytest.mark.slow
def test_sweep_writes_results_summary_and_plot(tmp_path, capsys):
    out, png = tmp_path / "r.csv", tmp_path / "r.png"
    code, stdout, _ = _main(capsys, *TINY, "--vary", "roll_rate_scale=normal(1,0.05)",
                            "--vary", "rigid=[true,false]", "--out", str(out),
                            "--plot", str(png))
    assert code == 0
    # 1 s is far from vacuum (about 24.5 s): the spec line says so instead of a fraction.
    assert "above the 5 deg spec (exo cone): no run reached vacuum in 1 s" in stdout
    assert "max 2.2" in stdout and "above 5 deg: 0/4" in stdout  # the peak angle, reported
    assert "Spearman rank correlation with the peak angle:" in stdout  # no exo cone here
    assert png.stat().st_size > 10_000
    definition, res = read_results(out)
    assert definition["vary"] == ["roll_rate_scale=normal(1.0, 0.05)", "rigid=[true, false]"]
    assert definition["rate_hz"] == 200.0 and definition["duration_s"] == 1.0
    assert list(res.index) == [0, 1, 2, 3]
    # Run again on the same file: everything is there already, nothing is recomputed.
    code, stdout, _ = _main(capsys, *TINY, "--vary", "roll_rate_scale=normal(1,0.05)",
                            "--vary", "rigid=[true,false]", "--out", str(out))
    assert code == 0 and "4 runs already there, 0 computed" in stdout


@pytest.mark.slow
def test_default_duration_reaches_vacuum(tmp_path, capsys):
    """Without --duration the sweep runs past vacuum (the paper's vehicle: restoring and
    damping below 1e-4 of their burnout values at about 24.5 s, docs/paper-comparison.md
    rows 7-9), so every run has an exo cone and the fraction is over all of them."""
    out = tmp_path / "r.csv"
    code, stdout, _ = _main(capsys, "sweep", "case5", "--n", "3", "--in-process", "--quiet",
                            "--vary", "restoring_scale=normal(1,0.05)", "--out", str(out))
    assert code == 0
    definition, res = read_results(out)
    assert 25.0 <= float(definition["duration_s"]) <= 35.0  # type: ignore[arg-type]
    assert list(res.vacuum_reached) == [1.0, 1.0, 1.0]
    assert "above the 5 deg spec (exo cone, runs that reached vacuum): 0/3 = 0.0 %" in stdout


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--vary", "nosuch=normal(1,1)"], "--vary: unknown scenario field 'nosuch'"),
        (["--vary", "restoring_scale=normal(1)"], "field 'restoring_scale': normal takes 2"),
        (["--vary", "restoring_scale=gauss(1,2)"], "field 'restoring_scale': expected normal("),
        (["--vary", "restoring_scale=normal(1,x)"], "expected a number, got 'x'"),
        (["--vary", "restoring_scale=uniform(2,1)"], "uniform: expected lo < hi"),
        (["--vary", "restoring_scale"], "--vary: expected FIELD=DISTRIBUTION"),
        (["--vary", "restoring_scale=[true,false]"], "field 'restoring_scale' (float): expected"),
        (["--vary", "rigid=normal(1,1)"], "field 'rigid' (bool): expected [true, false]"),
        (["--vary", "vibratory=[1,2]"], "field 'vibratory' is not numeric or bool"),
        (["--vary", "duration_s=normal(6,1)"], "set it with --duration"),
        (["--vary", "restoring_scale=normal(0,1)"], "field 'restoring_scale'"),  # negative draws
        (["--vary", "n_modes=[1,2]", "--vary", "n_modes=[3]"], "field 'n_modes' given twice"),
        (["--out", "r.txt"], "--out: expected a file name ending in .csv or .parquet"),
        (["--plot", "r.pdf"], "--plot: expected a file name ending in .png"),
        (["--chunk", "0"], "argument --chunk: expected a number of runs per task >= 1"),
        (["--vary", "restoring_scale=normal(1,0.1)", "--correlate", "restoring_scale,rigid=0.5"],
         "--correlate: field 'rigid' is not varied"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, args, needle):
    code, _, err = _main(capsys, *TINY, *args)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert needle in lines[0]


@pytest.mark.parametrize("n", ["0", "-3", "many"])
def test_n_must_be_a_positive_integer(capsys, n):
    code, _, err = _main(capsys, "sweep", "case5", "--n", n, "--in-process")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "argument --n: expected a number of runs" in err


@pytest.mark.slow
def test_bad_input_through_the_real_entry_point():
    """The installed command, not just main(): one line on stderr, exit 2, no traceback."""
    res = subprocess.run([sys.executable, "-m", "burnout", "sweep", "case5", "--n", "2",
                          "--vary", "bogus=normal(1,1)", "--in-process"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "Traceback" not in res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    assert res.stderr.startswith("burnout: error: --vary: unknown scenario field 'bogus' (known: ")

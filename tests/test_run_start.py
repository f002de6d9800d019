"""What a user sees when `burnout` starts (issue 12): no heavy import for the quick
commands, --version, the help of `burnout run`, the start line, and a rate the loop
cannot hold refused in one line."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from burnout.cli import main
from telemetry.mavlink_streams import STREAMS
from telemetry.pacing import PACED_CEILING_HZ, check_paced_rate

ROOT = Path(__file__).resolve().parent.parent
HEAVY = ("scipy.signal", "scipy.stats", "scipy.interpolate", "dask", "rerun", "matplotlib")


def _modules_after(argv: list[str]) -> list[str]:
    """Heavy modules imported by running the tool with `argv` in a fresh interpreter."""
    code = ("import sys, contextlib, io\n"
            "from burnout.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            "    try:\n"
            f"        main({argv!r})\n"
            "    except SystemExit:\n"
            "        pass\n"
            f"print(__import__('json').dumps([m for m in {HEAVY!r} if m in sys.modules]))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=dict(os.environ, PYTHONPATH=str(ROOT)), cwd=ROOT)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("argv", [["--help"], ["scenarios"], ["run", "--help"],
                                  ["scenarios", "--json"]])
@pytest.mark.slow
def test_quick_commands_import_no_heavy_library(argv):
    assert _modules_after(argv) == []


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    from importlib.metadata import version

    assert capsys.readouterr().out.strip() == f"burnout {version('burnout')}"


def test_run_help_lists_presets_and_streams_with_rates(capsys):
    with pytest.raises(SystemExit):
        main(["run", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    presets = sorted(p.stem for p in (ROOT / "sim" / "data" / "sensors").glob("*.toml"))
    assert presets and all(p in text for p in presets)
    for s in STREAMS:
        assert f"{s.name} {s.default_hz:g}" in text
    assert "--streamrate -1" in text and "late" in text


@pytest.mark.parametrize("argv", [
    ["--rate", "1e9"], ["--rate", "1000", "--speed", f"{PACED_CEILING_HZ / 1000 + 1:g}"]])
def test_a_rate_the_loop_cannot_hold_is_refused_in_one_line(capsys, argv):
    assert main(["run", "--no-mcap", "--no-mavlink", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert err.startswith("burnout: error: --rate:") and "docs/benchmarks.md" in err
    assert "or run unpaced (--speed max)" in err  # the library's `speed=max`, as the flag
    assert f"{PACED_CEILING_HZ:g}" in err


def test_the_ceiling_applies_to_paced_runs_only():
    check_paced_rate(PACED_CEILING_HZ, 1.0)  # at the ceiling: allowed
    check_paced_rate(1e9, None)  # --speed max is not paced
    with pytest.raises(ValueError):
        check_paced_rate(PACED_CEILING_HZ / 2, 2.5)


@pytest.mark.slow
def test_start_line_names_what_runs_and_how_to_watch(tmp_path, capsys):
    rc = main(["run", "--duration", "0.05", "--speed", "max", "--mcap", str(tmp_path / "a.mcap"),
               "--mavlink", "udpout:127.0.0.1:14599", "--mavlink", "tcpin:127.0.0.1:0"])
    assert rc == 0
    err = capsys.readouterr().err.splitlines()
    start = err[0]
    assert start.startswith("burnout: run normal: 0.05 s at 1000 Hz")
    assert "udpout:127.0.0.1:14599" in start and "tcpin:127.0.0.1:0" in start
    assert str(tmp_path / "a.mcap") in start
    assert "mavproxy.py --streamrate -1 --master=udpin:127.0.0.1:14599" in start
    assert "QGroundControl" in start
    assert "--foxglove" in start and "--rerun" in start  # live viewers off: how to have them

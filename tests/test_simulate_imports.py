"""`burnout simulate` imports only what its path and outputs need (issue 13's wall time:
at start-up the imports were most of a 60 s run's 2 s). Counted in a fresh interpreter
from sys.modules after the command: the viewers, the wire and the cluster never load;
numba only for the two-body model; scipy.signal (the instruments' filters) only with
instruments; scipy.interpolate never (sim.pchip has the profiles' interpolant)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
NEVER = ("scipy.interpolate", "scipy.stats", "scipy.optimize", "dask", "rerun", "matplotlib",
         "pymavlink", "mcap", "foxglove", "sim.trajectory")


def _modules_after(argv: list[str], watch: tuple[str, ...], cwd: Path) -> list[str]:
    code = ("import sys, contextlib, io\n"
            "from burnout.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    assert main({argv!r}) == 0\n"
            f"print(__import__('json').dumps([m for m in {watch!r} if m in sys.modules]))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env=dict(os.environ, PYTHONPATH=str(ROOT)), cwd=cwd)
    return json.loads(out.stdout.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.parametrize("argv, also_absent", [
    (["simulate", "case5", "--duration", "1", "--rigid"], ("numba", "scipy.signal")),
    (["simulate", "case5", "--duration", "1", "--set", "two_body=true", "--out", "tb.csv"],
     ("scipy.signal",)),
    (["simulate", "normal", "--duration", "1", "--out", "n.npz"], ("numba", "scipy.signal")),
])
def test_simulate_imports_only_what_its_path_needs(tmp_path, argv, also_absent):
    assert _modules_after(argv, NEVER + also_absent, tmp_path) == []


@pytest.mark.slow
def test_the_watch_sees_an_import_when_there_is_one(tmp_path):
    # The same count finds the modules a path does need (the test could fail).
    argv = ["simulate", "case5", "--duration", "1", "--set", "two_body=true",
            "--sensors", "mems-typical"]
    assert _modules_after(argv, ("numba", "scipy.signal"), tmp_path) == ["numba", "scipy.signal"]


def test_the_quick_exit_is_only_for_the_program(monkeypatch, capsys):
    # burnout.cli.main freezes the heap (no full collection at exit) only when it runs as
    # the program, never for a caller of main(argv) whose process goes on.
    import gc

    from burnout.cli import main

    frozen: list[bool] = []
    monkeypatch.setattr(gc, "freeze", lambda: frozen.append(True))
    argv = ["simulate", "rigid-normal", "--duration", "0.2"]
    assert main(argv) == 0
    assert frozen == []
    monkeypatch.setattr("sys.argv", ["burnout", *argv])
    assert main() == 0
    assert frozen == [True]
    capsys.readouterr()

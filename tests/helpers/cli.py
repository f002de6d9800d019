"""`burnout ARGS` run in the test's own process: what the command prints and its exit
status, without a Python start-up and the imports per call (seconds on a loaded
machine). The same `burnout.cli.main` that `python -m burnout` calls; the real process
is exercised by the tests that start it (tests/test_cli.py keeps one bad-input case)."""

from __future__ import annotations

from dataclasses import dataclass

import pytest

from burnout.cli import main


@dataclass(frozen=True)
class Result:
    """Like subprocess.CompletedProcess: `returncode`, `stdout`, `stderr`."""

    returncode: int
    stdout: str
    stderr: str


def burnout(capsys: pytest.CaptureFixture[str], *args: str) -> Result:
    """Run `burnout *args` in process; argparse's own errors exit through SystemExit."""
    capsys.readouterr()  # what the test printed before is not the command's
    try:
        code = main(list(args))
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    out = capsys.readouterr()
    return Result(code, out.out, out.err)

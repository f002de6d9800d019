"""The documents that quote the model's numbers are regenerated from it, not typed."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "docs" / "paper_comparison.py"


@pytest.mark.slow
def test_paper_comparison_is_current(paper_check):
    """docs/paper-comparison.md equals what docs/paper_comparison.py measures now: a change to
    the model that moves a quoted figure or flips a computed verdict fails here until the
    doc is regenerated. The script runs as the README runs it (`--check`), started in the
    background when the session collected this test (tests/conftest.py)."""
    out, err = paper_check.communicate(timeout=1800)
    assert paper_check.returncode == 0, f"{' '.join(map(str, paper_check.args))}: {err}{out}"
    assert out == "" and err == ""  # current: nothing to say


def test_verdicts_are_computed_not_typed():
    """Every Row's verdict (its fourth argument) is an expression evaluated from measured
    numbers and stated thresholds, never a bare string literal: so the freshness test
    above guards the verdicts as well as the numbers."""
    rows = []
    for path in (SCRIPT, *sorted((ROOT / "docs" / "comparison").glob("*.py"))):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        rows += [(path.name, n) for n in ast.walk(tree)
                 if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "Row"]
    assert len(rows) >= 20
    for file, call in rows:
        verdict = call.args[3] if len(call.args) > 3 else next(
            k.value for k in call.keywords if k.arg == "verdict")
        assert not (isinstance(verdict, ast.Constant) and isinstance(verdict.value, str)), (
            f"{file}:{call.lineno}: verdict is a literal {verdict.value!r}")
        assert not isinstance(verdict, ast.JoinedStr) or any(
            isinstance(v, ast.FormattedValue) for v in verdict.values), (
            f"{file}:{call.lineno}: verdict is an f-string with nothing computed in it")

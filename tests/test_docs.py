"""The documents that quote the model's numbers are regenerated from it, not typed."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_paper_comparison_is_current():
    """docs/paper-comparison.md equals what docs/paper_comparison.py measures now: a change to
    the model that moves a quoted figure fails here until the doc is regenerated."""
    spec = importlib.util.spec_from_file_location("paper_comparison",
                                                  ROOT / "docs" / "paper_comparison.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    spec.loader.exec_module(mod)
    assert mod.main(["--check"]) == 0

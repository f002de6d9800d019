"""Independent anchor: RocketPy flies the same single-stage vehicle (docs/trajectory_comparison.py
builds both flights): apogee, time to apogee and maximum Mach within 2 %."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

pytest.importorskip("rocketpy", reason="RocketPy is in the test extra")

ROOT = Path(__file__).resolve().parents[1]


def _comparison_module():
    spec = importlib.util.spec_from_file_location("trajectory_comparison",
                                                  ROOT / "docs" / "trajectory_comparison.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up while the class is built
    spec.loader.exec_module(mod)
    return mod


def test_apogee_time_and_max_mach_agree_with_rocketpy_within_2_percent():
    tc = _comparison_module()
    c = tc.compare()
    for name, ours, theirs, rel, ok in c.rows():
        assert ok, f"{name}: burnout {ours:.5g}, RocketPy {theirs:.5g} ({rel:+.2%})"
    # The comparison means something only if the flight is not trivial.
    assert c.rp_apogee_m > 5000.0 and c.rp_max_mach > 1.5

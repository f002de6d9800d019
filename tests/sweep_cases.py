"""Sweeps the tests of the sweep package share (a module of helpers, no tests)."""

from __future__ import annotations

from sim.scenario import load_scenario
from sweep.spec import SweepSpec, make_spec


def sweep_of(name: str, varies: list[str], n: int, *, duration: float,
             rigid: bool | None = None, seed: int = 3) -> SweepSpec:
    """`n` runs of the packaged scenario `name` at 200 Hz for `duration` s."""
    over: dict[str, object] = {"duration_s": duration, "rate_hz": 200.0}
    if name == "lock-in":  # the growing case: the 195 lb-ft held (issue 13's sensitivity;
        over["bent_payload_law"] = "constant"  # with m e l p^2 it stays below 5 deg)
    if rigid is not None:
        over["rigid"] = rigid
    base = load_scenario(name).with_overrides(over)  # type: ignore[arg-type]
    return make_spec(base, varies, n, seed, name)

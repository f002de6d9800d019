"""Refactoring regression oracle: `burnout sweep` computes, bit for bit, what it computed
before the sweep moved out of sim/dispersion.py into the `sweep` package (issue 16).

The expected files in tests/data/sweep_golden/ were produced by commit b79e154's code
(README.md there), before any of the restructuring; they are not values produced by the
code under test, and not a physics reference (the physics of these numbers is checked
against the single-run path and closed forms in test_sweep_fast.py, test_sweep_batch.py
and test_dynamics.py). Using the old code's output as the oracle is legitimate here
because the change must not change any number: a refactoring is correct exactly when the
outputs are identical. The cases cover each route of the sweep (the affine fast path on
the elastic vehicle, one model per run with correlated draws, mixed state layouts over
two chunks, the static modal start), the summary table, and the exact batch path.

A change meant to change the numbers regenerates the files (make_golden.py) and says so.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from burnout.cli import main
from sim.scenario import load_scenario
from sweep import make_spec, run_chunk

GOLDEN = Path(__file__).parent / "data" / "sweep_golden"


def _load_cases() -> dict[str, list[str]]:
    import importlib.util

    spec = importlib.util.spec_from_file_location("make_golden", GOLDEN / "make_golden.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.CASES


CASES = _load_cases()


def _split(path: Path) -> tuple[dict, list[str]]:
    first, *rows = path.read_text().splitlines()
    return json.loads(first.partition(" ")[2].partition(" ")[2]), rows


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_sweep_output_is_bit_for_bit_the_old_codes(name, tmp_path, capsys):
    """Results rows (17 significant digits: every bit of every float64), the definition
    and the printed summary equal the b79e154 output. Scenario fields added since are
    ignored in the definition (another change's concern); the golden's own must match."""
    out = tmp_path / f"{name}.csv"
    assert main(["sweep", *CASES[name], "--in-process", "--quiet", "--out", str(out)]) == 0
    stdout = [ln for ln in capsys.readouterr().out.splitlines() if not ln.startswith("wrote ")]
    assert "\n".join(stdout) + "\n" == (GOLDEN / f"{name}.txt").read_text()
    got_def, got_rows = _split(out)
    want_def, want_rows = _split(GOLDEN / f"{name}.csv")
    assert got_rows == want_rows
    fields_now = got_def.pop("scenario_fields")
    fields_then = want_def.pop("scenario_fields")
    # link_faults left sim.Scenario for telemetry (issue 16): the wire's, never a sweep input.
    fields_then.pop("link_faults", None)
    assert got_def == want_def
    assert {k: fields_now[k] for k in fields_then} == fields_then


@pytest.mark.slow
def test_exact_path_is_bit_for_bit_the_old_codes(nitehawk):
    """run_chunk(method="exact") (each run's model through sim.integrate's batch) on the
    case5_layouts sweep equals b79e154's, every column as repr(float)."""
    base = load_scenario("case5").with_overrides({"duration_s": 2.6, "rate_hz": 200.0})
    spec = make_spec(base, ["rigid=[true,false]", "joint_stiffness_scale=lognormal(0,0.5)",
                            "restoring_scale=uniform(0.9,1.1)"], 4, 3, "case5")
    res = run_chunk(spec, nitehawk, range(4), method="exact")
    got = {k: [repr(float(x)) for x in v] for k, v in res.columns().items()}
    assert got == json.loads((GOLDEN / "case5_layouts_exact.json").read_text())

"""The one place replay reads ``--vary FIELD=DIST`` specs: through the sweep's own
parser and seeded draws (`make_spec`, `run_scenario`), so a band drawn here uses the
same distributions and the same run-i parameters as ``burnout sweep``."""

from __future__ import annotations

from collections.abc import Sequence

from sim.dispersion import make_spec, run_scenario
from sim.scenario import Scenario


def varied_scenarios(base: Scenario, vary_texts: Sequence[str], runs: int, seed: int,
                     label: str) -> list[Scenario]:
    """`runs` scenarios of `base` with the `vary_texts` fields drawn (run i from
    SeedSequence([seed, i])); InputError naming --vary on a bad spec or draw."""
    spec = make_spec(base, vary_texts, runs, seed, label)
    return [run_scenario(spec, i) for i in range(runs)]

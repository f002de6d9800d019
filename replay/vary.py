"""The one place replay reads ``--vary FIELD=DIST`` specs: through the sweep's own
parser and seeded draws (`sweep.make_spec`, `sweep.spec.run_scenario`), so a band drawn
here uses the same distributions and the same run-i parameters as ``burnout sweep``."""

from __future__ import annotations

from collections.abc import Sequence

from sim.scenario import Scenario
from sweep.spec import Origins, make_spec, run_scenario

# The band's inputs as `simulate_band` names them, as argument references (sim.errors.argument)
# that the command line writes as its flags.
REPLAY_ORIGINS = Origins(n="`runs`", seed="`seed`", vary="`vary`")


def varied_scenarios(base: Scenario, vary_texts: Sequence[str], runs: int, seed: int,
                     label: str) -> list[Scenario]:
    """`runs` scenarios of `base` with the `vary_texts` fields drawn (run i from
    SeedSequence([seed, i])); InputError naming `vary` on a bad spec or draw."""
    spec = make_spec(base, vary_texts, runs, seed, label, origins=REPLAY_ORIGINS)
    return [run_scenario(spec, i) for i in range(runs)]

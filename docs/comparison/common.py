"""What every row of the paper comparison shares: the `Row`, the runs (10 s of a packaged
scenario, the rigid exo cone), the envelope and the stated thresholds that every verdict
is computed from (none is typed per row)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.analysis import running_max
from sim.coning import ExoCone, exo_cone_of
from sim.model import Observation
from sim.scenario import load_scenario, packaged_scenario_names
from sim.simulation import simulate
from sim.vehicle import load_vehicle

DURATION_S = 10.0
ENVELOPE_WINDOW_S = 0.8  # two periods of the slowest pitch oscillation in the window


@dataclass(frozen=True)
class Row:
    claim: str
    where: str
    ours: str
    verdict: str
    why: str


def paper_cases() -> list[str]:
    """The packaged scenarios that are cases of the paper (not the whole-flight one)."""
    return [n for n in packaged_scenario_names() if not load_scenario(n).flight]


def run(name: str, **overrides: object) -> Observation:
    sc = load_scenario(name).with_overrides({"duration_s": DURATION_S, **overrides})
    return simulate(sc).observation


def yaw_trace(o: Observation) -> tuple[np.ndarray, np.ndarray]:
    return o.t_s, o.yaw_rad


def envelope(o: Observation) -> np.ndarray:
    return running_max(o.t_s, o.total_angle_deg, ENVELOPE_WINDOW_S)


def at(o: Observation, values: np.ndarray, t_s: float) -> float:
    return float(values[int(np.searchsorted(o.t_s, t_s))])


# ---------------------------------------------------------------------------------- thresholds
# Every verdict below is computed from these stated thresholds (none is typed per row).
LITTLE_EFFECT_DEG = 0.5  # "very little / no noticeable effect": a quarter of the 2.2 deg start
SLIGHT_DECAY_FACTOR = 2.0  # "damps slightly": the envelope falls by less than this factor
DIVERGES_FACTOR = 2.0  # "highly divergent" / "diverge": the envelope grows by this factor
CASE5_CONE_DEG = (10.0, 15.0)  # the paper's 10-15 deg exo cone (Cases 5 and 6)
CASE7_CONE_DEG = (25.0, 35.0)  # "about 30 deg" read as 30 +- 5 (Case 7, flight 152-45)
FREQUENCY_REL_TOL = 0.03  # a frequency "matches" within 3 %
NEGLIGIBLE_DEG = 1e-3  # "negligible": below a thousandth of a degree
STIFFENING_FACTOR = 2.0  # "greatly reduced": the cone falls by at least this factor
EXO_RUN_S = 40.0  # rigid runs for the exo cone: vacuum (1e-4 of burnout) is reached at 24.5 s
TWO_BODY_RUN_S = 60.0  # two-body runs from burnout: the whirl needs tens of seconds
LBIN = 0.11298482902761668  # N m/rad per lb-in/rad


def within(value: float, band: tuple[float, float], yes: str = "matches",
           no: str = "not reproduced") -> str:
    return yes if band[0] <= value <= band[1] else no


def below(value: float, limit: float, yes: str = "matches", no: str = "not reproduced") -> str:
    return yes if value < limit else no


def exo(name: str, **overrides: object) -> ExoCone:
    """The rigid model's exo cone for a scenario run to EXO_RUN_S."""
    sc = load_scenario(name).with_overrides({"duration_s": EXO_RUN_S, "rigid": True,
                                             **overrides})
    veh = load_vehicle(sc.vehicle)
    return exo_cone_of(simulate(sc, vehicle=veh).observation, veh.ixx_kg_m2, veh.iyy_kg_m2)

"""The exo-atmospheric cone: what the paper's Cases 5-7 and its +-5 deg specification are about.

Once the vehicle has left the atmosphere the restoring and damping moments are gone
and the transverse angular momentum I w_t is conserved (up to what the remaining,
body-fixed forcing does). The axis of a symmetric spinner then cones about the
angular-momentum vector with half-angle

    theta = atan(I w_t / (Ixx p))                      (w_t in rad/s, p the roll rate)

which is how the paper predicts 10-15 deg "using conservation of angular momentum"
(Case 5). A body-fixed moment (the bent payload's m e p^2, i.e. a tilted principal
axis) adds a transverse rate that rotates at the roll rate in the non-rolling frame;
averaging the rate vector over one roll period removes it and leaves the free cone.

Plain numpy on the model's Observation fields (SI); the simulate summary, the
comparison doc and the sweep call `exo_cone`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from sim.model import Observation

Array = NDArray[np.float64]

VACUUM_FRACTION = 1e-4  # restoring and damping below this fraction of their burnout values
PAPER_EXTRAPOLATION_T_S = 6.0  # the paper's window ends here (Table 1's last row)
GROWTH_WINDOW_S = 5.0  # the span after vacuum over which the cone's growth rate is fitted


@dataclass(frozen=True)
class ExoCone:
    """The cone half-angle after exit from the atmosphere.

    reached: whether the run got to vacuum (restoring and damping below
    `VACUUM_FRACTION` of their t = 0 values); when not, cone_deg and growth_per_s are
    NaN and t_vacuum_s is the time vacuum would need (NaN if unknown).
    cone_deg: roll-period-averaged cone half-angle at the end of the run (deg).
    cone_at_vacuum_deg: the same at t_vacuum_s.
    growth_per_s: d ln(theta)/dt fitted over the run after vacuum (1/s; 0 = steady cone).
    paper_extrapolation_deg: the paper's own prediction: the cone the state at
    `extrapolated_from_s` would have if the aerodynamic moments vanished there.
    """

    reached: bool
    t_vacuum_s: float
    cone_deg: float
    cone_at_vacuum_deg: float
    growth_per_s: float
    paper_extrapolation_deg: float
    extrapolated_from_s: float

    def summary(self) -> str:
        """One line for the command line and the docs."""
        paper = (f"angular-momentum extrapolation from the {self.extrapolated_from_s:g} s state "
                 f"{self.paper_extrapolation_deg:.2f} deg")
        if not self.reached:
            need = ("" if math.isnan(self.t_vacuum_s)
                    else f" (needs about {math.ceil(self.t_vacuum_s) + 5} s)")
            return f"exo cone: vacuum not reached in this run{need}; {paper}"
        return (f"exo cone {self.cone_deg:.2f} deg (at vacuum, {self.t_vacuum_s:.1f} s: "
                f"{self.cone_at_vacuum_deg:.2f} deg; growth {self.growth_per_s:+.3g} /s); {paper}")


def cone_half_angle_deg(
    t_s: ArrayLike,
    transverse_rate_y_rad_s: ArrayLike,
    transverse_rate_z_rad_s: ArrayLike,
    roll_rate_rad_s: ArrayLike,
    ixx_kg_m2: float,
    itrans_kg_m2: float,
) -> Array:
    """atan(I |<w_t>| / (Ixx p)) in degrees, with <w_t> the non-rolling-frame transverse
    rate vector averaged over the roll period 2 pi / p centred on each sample.

    Rates in the non-rolling (aeroballistic) frame, rad/s. Samples closer than half a
    roll period to either end use the window clipped to the record.
    """
    t = np.asarray(t_s, dtype=float)
    wy = np.asarray(transverse_rate_y_rad_s, dtype=float)
    wz = np.asarray(transverse_rate_z_rad_s, dtype=float)
    p = np.abs(np.asarray(roll_rate_rad_s, dtype=float))
    if t.size < 2:
        return np.degrees(np.arctan2(itrans_kg_m2 * np.hypot(wy, wz), ixx_kg_m2 * p))
    dt = float(np.median(np.diff(t)))
    # Trapezoid cumulative sums: a window mean is then a difference of two lookups.
    cy = np.concatenate([[0.0], np.cumsum(0.5 * (wy[1:] + wy[:-1]) * np.diff(t))])
    cz = np.concatenate([[0.0], np.cumsum(0.5 * (wz[1:] + wz[:-1]) * np.diff(t))])
    with np.errstate(divide="ignore"):
        half = np.where(p > 0, np.pi / np.maximum(p, 1e-300), 0.0)
    lo = np.clip(t - half, t[0], t[-1])
    hi = np.clip(t + half, t[0], t[-1])
    span = hi - lo
    ok = span > dt / 2
    my = np.where(ok, (np.interp(hi, t, cy) - np.interp(lo, t, cy)) / np.where(ok, span, 1), wy)
    mz = np.where(ok, (np.interp(hi, t, cz) - np.interp(lo, t, cz)) / np.where(ok, span, 1), wz)
    return np.degrees(np.arctan2(itrans_kg_m2 * np.hypot(my, mz), ixx_kg_m2 * p))


def vacuum_time_s(t_s: ArrayLike, stiffness_n_m_rad: ArrayLike, damping_n_m_s_rad: ArrayLike,
                  fraction: float = VACUUM_FRACTION) -> float:
    """First time from which restoring and damping stay below `fraction` of their t = 0
    values (a zero value at t = 0 counts as already below). NaN if never in the record."""
    t = np.asarray(t_s, dtype=float)
    below = np.ones(t.size, dtype=bool)
    for arr in (np.asarray(stiffness_n_m_rad, dtype=float),
                np.asarray(damping_n_m_s_rad, dtype=float)):
        ref = abs(arr[0])
        if ref > 0:
            below &= np.abs(arr) <= fraction * ref
    if not below[-1]:
        return float("nan")
    above = np.nonzero(~below)[0]
    return float(t[0] if above.size == 0 else t[min(above[-1] + 1, t.size - 1)])


def exo_cone(
    t_s: ArrayLike,
    pitch_rate_rad_s: ArrayLike,
    yaw_rate_rad_s: ArrayLike,
    roll_rate_rad_s: ArrayLike,
    stiffness_n_m_rad: ArrayLike,
    damping_n_m_s_rad: ArrayLike,
    ixx_kg_m2: float,
    itrans_kg_m2: float,
    *,
    extrapolate_from_s: float = PAPER_EXTRAPOLATION_T_S,
    predicted_vacuum_s: float = float("nan"),
) -> ExoCone:
    """The exo-atmospheric cone of one run (arrays of equal length, SI, non-rolling frame).

    `predicted_vacuum_s` is reported when the record ends before vacuum (see
    `predict_vacuum_s`). The paper's extrapolation uses the sample nearest
    `extrapolate_from_s` (or the last sample, if the run is shorter).
    """
    t = np.asarray(t_s, dtype=float)
    theta = cone_half_angle_deg(t, pitch_rate_rad_s, yaw_rate_rad_s, roll_rate_rad_s,
                                ixx_kg_m2, itrans_kg_m2)
    i6 = min(int(np.searchsorted(t, extrapolate_from_s)), t.size - 1)
    paper = float(theta[i6])
    tv = vacuum_time_s(t, stiffness_n_m_rad, damping_n_m_s_rad)
    if math.isnan(tv):
        nan = float("nan")
        return ExoCone(False, predicted_vacuum_s, nan, nan, nan, paper, float(t[i6]))
    iv = int(np.searchsorted(t, tv))
    # The roll-period mean is clipped at the record's end: read the cone half a roll
    # period before it, where the window is whole.
    p_end = abs(float(np.asarray(roll_rate_rad_s, dtype=float)[-1]))
    i_end = (t.size - 1 if p_end == 0 else
             max(iv, int(np.searchsorted(t, t[-1] - math.pi / p_end)) - 1))
    seg = slice(iv, i_end + 1)
    ts, th = t[seg], theta[seg]
    growth = 0.0
    if ts.size > 2 and ts[-1] - ts[0] > 0 and np.all(th > 0):
        fit = ts >= ts[-1] - GROWTH_WINDOW_S
        if np.count_nonzero(fit) > 2:
            growth = float(np.polyfit(ts[fit], np.log(th[fit]), 1)[0])
    return ExoCone(True, tv, float(th[-1]), float(th[0]), growth, paper, float(t[i6]))


def predict_vacuum_s(stiffness_at, damping_at, fraction: float = VACUUM_FRACTION,
                     horizon_s: float = 600.0) -> float:
    """When the model's restoring and damping curves (callables of an array of times)
    first fall below `fraction` of their t = 0 values, on a 0.05 s grid; NaN if not
    within `horizon_s`."""
    t = np.arange(0.0, horizon_s, 0.05)
    return vacuum_time_s(t, stiffness_at(t), damping_at(t), fraction)


def exo_cone_of(observation: Observation, ixx_kg_m2: float, itrans_kg_m2: float,
                predicted_vacuum_s: float = float("nan")) -> ExoCone:
    """`exo_cone` on a model Observation (its rigid-axis rates, roll rate and coefficients)."""
    o = observation
    return exo_cone(o.t_s, o.pitch_rate_rad_s, o.yaw_rate_rad_s, o.roll_rate_rad_s,
                    o.stiffness_n_m_rad, o.damping_n_m_s_rad, ixx_kg_m2, itrans_kg_m2,
                    predicted_vacuum_s=predicted_vacuum_s)

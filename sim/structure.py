"""The structural table of a vehicle: read the imperial file, convert to SI once.

A table (``sim/data/vehicles/*-structure.toml``) gives mass per length, EI, point masses
and the payload joint along the vehicle; :class:`StructureTable` turns it into the
free-free bending modes of :mod:`sim.beam` (continuous, or with the joint's rotational
spring). The finite-element model and the mass properties have their own modules; the
names are re-exported here for the callers that know only this one.
"""

from __future__ import annotations

import itertools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from sim.beam import BeamModel, Modes, assemble_beam, beam_modes
from sim.mass_properties import MassProperties, calibrate_ei_scale, mass_properties
from sim.units import KG_M2_PER_SLUG_FT2, KG_PER_LB, M_PER_FT, M_PER_IN, N_M_PER_LBF_IN

__all__ = [
    "DEFAULT_STRUCTURE_PATH",
    "BeamModel",
    "MassProperties",
    "Modes",
    "StructureTable",
    "assemble_beam",
    "beam_modes",
    "calibrate_ei_scale",
    "load_structure_table",
    "mass_properties",
]

DEFAULT_STRUCTURE_PATH = Path(__file__).parent / "data" / "vehicles" / "nitehawk9-structure.toml"

# Imperial -> SI for the table (lb is pound-mass for masses, pound-force for EI and stiffness).
KG_M_PER_LB_IN = KG_PER_LB / M_PER_IN  # mass per length
N_M2_PER_LBF_IN2 = N_M_PER_LBF_IN * M_PER_IN  # flexural rigidity
N_M_RAD_PER_LBF_IN_RAD = N_M_PER_LBF_IN  # rotational spring rate


# --------------------------------------------------------------------------------------------
# The structural table (imperial file -> SI arrays)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class StructureTable:
    """A vehicle structural table converted to SI, ready for :func:`beam_modes`.

    Attributes:
        name: vehicle name from the file.
        source: where it was read from (path or ``"<dict>"``).
        length_m: vehicle length, m.
        x_m: uniform stations from the nose, m.
        mass_per_length_kg_m: distributed mass at the stations, kg/m.
        ei_n_m2: calibrated flexural rigidity at the stations, N m^2 (``ei_scale`` applied).
        ei_scale: the calibration factor applied to the reconstructed EI shape.
        lumped: ``(position_m, mass_kg)`` point masses.
        lumped_names: names of the point masses, same order.
        joint_station_m: the joint's station, m (``None`` if the file has no joint).
        joint_stiffness_n_m_rad: the joint's stiffness from the file, N m/rad.
        reference: the paper's check values in SI (keys ``mass_kg``, ``cg_m``,
            ``pitch_inertia_kg_m2``, ``first_bending_hz``, ... as present in the file).
    """

    name: str
    source: str
    length_m: float
    x_m: np.ndarray
    mass_per_length_kg_m: np.ndarray
    ei_n_m2: np.ndarray
    ei_scale: float
    lumped: tuple[tuple[float, float], ...]
    lumped_names: tuple[str, ...]
    joint_station_m: float | None
    joint_stiffness_n_m_rad: float | None
    reference: Mapping[str, float]

    def mass_properties(self) -> MassProperties:
        """Mass (kg), mass centre (m from the nose), transverse inertia about it (kg m^2)."""
        return mass_properties(self.length_m, self.mass_per_length_kg_m, self.lumped)

    def modes(self, joint_stiffness_n_m_rad: float | None = None, *, n_modes: int = 4) -> Modes:
        """Modes of the vehicle: continuous (``None``, the default) or with a rotational spring
        of ``joint_stiffness_n_m_rad`` (N m/rad) at the table's joint station. For the file's
        own joint value pass ``self.joint_stiffness_n_m_rad``."""
        joints: tuple[tuple[float, float], ...] = ()
        if joint_stiffness_n_m_rad is not None:
            if self.joint_station_m is None:
                raise ValueError(f"joint_stiffness_n_m_rad: {self.source} defines no joint")
            joints = ((self.joint_station_m, float(joint_stiffness_n_m_rad)),)
        return beam_modes(
            self.length_m,
            self.mass_per_length_kg_m,
            self.ei_n_m2,
            lumped=self.lumped,
            joints=joints,
            n_modes=n_modes,
        )


class _Reader:
    """Field access with errors that name the file and the field."""

    def __init__(self, src: str) -> None:
        self.src = src

    def fail(self, fld: str, expected: str, got: Any = None) -> ValueError:
        tail = "" if got is None else f", got {got!r}"
        return ValueError(f"{self.src}: field '{fld}': expected {expected}{tail}")

    def table(self, d: Any, fld: str) -> Mapping[str, Any]:
        if not isinstance(d, Mapping):
            raise self.fail(fld, "a table")
        return d

    def get(self, d: Mapping[str, Any], key: str, fld: str) -> Any:
        if key not in d:
            raise self.fail(fld, "this field to be present")
        return d[key]

    def number(self, v: Any, fld: str, *, positive: bool = True, allow_zero: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.fail(fld, "a number", v)
        x = float(v)
        if not math.isfinite(x) or (positive and (x < 0 or (x == 0 and not allow_zero))):
            raise self.fail(fld, "a finite positive number", v)
        return x

    def quantity(self, d: Mapping[str, Any], key: str, fld: str, **kw: Any) -> float:
        """A ``{ value = ..., source = "..." }`` entry."""
        q = self.table(self.get(d, key, fld), fld)
        self.source(q, fld)
        return self.number(self.get(q, "value", f"{fld}.value"), f"{fld}.value", **kw)

    def source(self, d: Mapping[str, Any], fld: str) -> str:
        s = d.get("source")
        if not isinstance(s, str) or not s.strip():
            raise self.fail(f"{fld}.source", "a non-empty source string")
        return s

    def string(self, d: Mapping[str, Any], key: str, fld: str) -> str:
        s = self.get(d, key, fld)
        if not isinstance(s, str) or not s.strip():
            raise self.fail(fld, "a non-empty string", s)
        return s

    def number_list(self, v: Any, fld: str) -> list[float]:
        if not isinstance(v, list) or len(v) < 2:
            raise self.fail(fld, "a list of at least 2 numbers", v)
        return [self.number(x, f"{fld}[{i}]", positive=False) for i, x in enumerate(v)]


def _piecewise_segments(
    rd: _Reader, items: Any, fld: str, value_key: str
) -> list[tuple[np.ndarray, np.ndarray]]:
    if not isinstance(items, list) or not items:
        raise rd.fail(fld, "a non-empty array of tables")
    out = []
    for i, item in enumerate(items):
        f = f"{fld}[{i}]"
        t = rd.table(item, f)
        rd.string(t, "name", f"{f}.name")
        rd.source(t, f)
        st = rd.number_list(rd.get(t, "stations_in", f"{f}.stations_in"), f"{f}.stations_in")
        vals = rd.number_list(rd.get(t, value_key, f"{f}.{value_key}"), f"{f}.{value_key}")
        if len(st) != len(vals):
            raise rd.fail(f"{f}.{value_key}", f"{len(st)} values (one per station)", len(vals))
        if any(b <= a for a, b in itertools.pairwise(st)):
            raise rd.fail(f"{f}.stations_in", "strictly increasing stations", st)
        if any(v <= 0 for v in vals):
            raise rd.fail(f"{f}.{value_key}", "positive values", vals)
        out.append((np.asarray(st), np.asarray(vals)))
    return out


def _sample(
    segments: list[tuple[np.ndarray, np.ndarray]], x: np.ndarray, length: float
) -> np.ndarray:
    """Sum of piecewise-linear segments at stations ``x``; at a segment end inside the vehicle
    the segment contributes half its end value (the mean of the one-sided limits), so a step
    that falls on a station keeps the linear-element integral of mass exact."""
    tol = 1e-9 * length
    out = np.zeros_like(x)
    for st, vals in segments:
        inside = (x >= st[0] - tol) & (x <= st[-1] + tol)
        v = np.interp(x, st, vals)
        w = np.where(inside, 1.0, 0.0)
        w[(np.abs(x - st[0]) <= tol) & (st[0] > tol)] = 0.5
        w[(np.abs(x - st[-1]) <= tol) & (st[-1] < length - tol)] = 0.5
        out += w * v
    return out


def load_structure_table(
    path_or_dict: str | Path | Mapping[str, Any] = DEFAULT_STRUCTURE_PATH,
) -> StructureTable:
    """Read a structural table (imperial units, see the Nitehawk 9 file) and convert to SI.

    The file gives piecewise-linear mass per length (lb/in, segments summed) and EI (lb-in^2,
    segments tiling the vehicle) against stations (in from the nose), point masses (lb),
    an EI calibration factor, an optional joint (station in, stiffness lb-in/rad) and the
    paper's reference values. Every entry carries a ``source`` string. The distributions are
    sampled on uniform stations ``mesh.station_spacing_in`` apart; every breakpoint must lie
    on that grid.

    Raises:
        ValueError: naming the file and the malformed field.
    """
    if isinstance(path_or_dict, Mapping):
        src = "<dict>"
        data: Mapping[str, Any] = path_or_dict
    else:
        p = Path(path_or_dict)
        src = str(p)
        try:
            with p.open("rb") as fh:
                data = tomllib.load(fh)
        except OSError as exc:
            raise ValueError(f"{src}: cannot read structure table ({exc.strerror})") from exc
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{src}: not valid TOML ({exc})") from exc
    rd = _Reader(src)
    data = rd.table(data, "<root>")

    vehicle = rd.table(rd.get(data, "vehicle", "vehicle"), "vehicle")
    name = rd.string(vehicle, "name", "vehicle.name")
    length_in = rd.quantity(vehicle, "length_in", "vehicle.length_in")

    mesh = rd.table(rd.get(data, "mesh", "mesh"), "mesh")
    dx_in = rd.quantity(mesh, "station_spacing_in", "mesh.station_spacing_in")
    n_el = round(length_in / dx_in)
    if n_el < 1 or abs(n_el * dx_in - length_in) > 1e-9 * length_in:
        raise rd.fail("mesh.station_spacing_in.value", f"a divisor of the length {length_in} in")
    x_in = np.linspace(0.0, length_in, n_el + 1)
    tol = 1e-9 * length_in

    def on_grid(vals: np.ndarray, fld: str) -> None:
        for v in vals:
            if v < -tol or v > length_in + tol:
                raise rd.fail(fld, f"stations inside [0, {length_in}] in", float(v))
            if abs(v / dx_in - round(v / dx_in)) * dx_in > tol:
                raise rd.fail(fld, f"stations on the {dx_in} in grid", float(v))

    mass_segs = _piecewise_segments(rd, data.get("mass"), "mass", "mass_lb_per_in")
    for i, (stations, _) in enumerate(mass_segs):
        on_grid(stations, f"mass[{i}].stations_in")
    ei_segs = _piecewise_segments(rd, data.get("stiffness"), "stiffness", "ei_lb_in2")
    ends = sorted((float(sts[0]), float(sts[-1]), i) for i, (sts, _) in enumerate(ei_segs))
    pos = 0.0
    for a, b, i in ends:
        on_grid(ei_segs[i][0], f"stiffness[{i}].stations_in")
        if abs(a - pos) > tol:
            raise rd.fail(
                f"stiffness[{i}].stations_in",
                f"segments tiling [0, {length_in}] in "
                f"without gap or overlap (next segment starting at {pos})",
                a,
            )
        pos = b
    if abs(pos - length_in) > tol:
        raise rd.fail("stiffness", f"segments reaching the tail at {length_in} in", pos)

    m_lb_in = _sample(mass_segs, x_in, length_in)
    if np.any(m_lb_in <= 0):
        bad = float(x_in[int(np.argmax(m_lb_in <= 0))])
        raise rd.fail("mass", f"positive mass per length at every station (none at {bad} in)")
    ei_lb_in2 = _sample(ei_segs, x_in, length_in)

    calib = rd.table(rd.get(data, "calibration", "calibration"), "calibration")
    ei_scale = rd.quantity(calib, "ei_scale", "calibration.ei_scale")

    lumped: list[tuple[float, float]] = []
    names: list[str] = []
    for i, item in enumerate(data.get("lumped", [])):
        f = f"lumped[{i}]"
        t = rd.table(item, f)
        names.append(rd.string(t, "name", f"{f}.name"))
        rd.source(t, f)
        st = rd.number(
            rd.get(t, "station_in", f"{f}.station_in"), f"{f}.station_in", allow_zero=True
        )
        if st > length_in + tol:
            raise rd.fail(f"{f}.station_in", f"a station inside [0, {length_in}] in", st)
        mass = rd.number(rd.get(t, "mass_lb", f"{f}.mass_lb"), f"{f}.mass_lb")
        lumped.append((st * M_PER_IN, mass * KG_PER_LB))

    joint_x: float | None = None
    joint_k: float | None = None
    joints = data.get("joints", [])
    if not isinstance(joints, list) or len(joints) > 1:
        raise rd.fail("joints", "an array of at most one joint table")
    for i, item in enumerate(joints):
        f = f"joints[{i}]"
        t = rd.table(item, f)
        rd.string(t, "name", f"{f}.name")
        st = rd.quantity(t, "station_in", f"{f}.station_in")
        if not 0 < st < length_in:
            raise rd.fail(
                f"{f}.station_in.value", f"a station strictly inside (0, {length_in})", st
            )
        k = rd.quantity(
            t, "stiffness_lb_in_per_rad", f"{f}.stiffness_lb_in_per_rad", allow_zero=True
        )
        joint_x, joint_k = float(st * M_PER_IN), float(k * N_M_RAD_PER_LBF_IN_RAD)

    reference: dict[str, float] = {}
    ref = data.get("reference", {})
    ref = rd.table(ref, "reference")
    conv = {
        "mass_lb": ("mass_kg", KG_PER_LB),
        "cg_station_in": ("cg_m", M_PER_IN),
        "pitch_inertia_slug_ft2": ("pitch_inertia_kg_m2", KG_M2_PER_SLUG_FT2),
        "payload_mass_lb": ("payload_mass_kg", KG_PER_LB),
        "payload_length_in": ("payload_length_m", M_PER_IN),
        "payload_cg_arm_ft": ("payload_cg_arm_m", M_PER_FT),
        "first_bending_hz": ("first_bending_hz", 1.0),
        "loose_joint_shock_hz": ("loose_joint_shock_hz", 1.0),
    }
    for key in ref:
        if key not in conv:
            raise rd.fail(f"reference.{key}", f"one of {sorted(conv)}")
        si_key, factor = conv[key]
        reference[si_key] = rd.quantity(ref, key, f"reference.{key}") * factor

    return StructureTable(
        name=name,
        source=src,
        length_m=length_in * M_PER_IN,
        x_m=x_in * M_PER_IN,
        mass_per_length_kg_m=m_lb_in * KG_M_PER_LB_IN,
        ei_n_m2=ei_lb_in2 * ei_scale * N_M2_PER_LBF_IN2,
        ei_scale=ei_scale,
        lumped=tuple(lumped),
        lumped_names=tuple(names),
        joint_station_m=joint_x,
        joint_stiffness_n_m_rad=joint_k,
        reference=reference,
    )


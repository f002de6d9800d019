"""Vehicle data: read a vehicle file (the paper's imperial units) and convert to SI once.

A vehicle file is TOML (see ``sim/data/vehicles/nitehawk9.toml``). Every quantity is an
inline table with a ``value`` (or ``time_s`` and ``value`` lists for a function of
time) and a ``source`` string. The unit is in the key name (``weight_lb``,
``restoring_lb_ft_deg``); nothing past this module sees an imperial unit.
"""

from __future__ import annotations

import itertools
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from sim import units as u
from sim.datafiles import packaged_names, read_data_file
from sim.errors import InputError
from sim.profiles import Extrapolation, Profile
from sim.structure import Modes, StructureTable, load_structure_table

VEHICLE_FORMAT = "burnout-vehicle/1"


@dataclass(frozen=True)
class VibratoryData:
    """The paper's vibratory functions f4 = b + a sin(w t), f5 = b + a cos(w t).

    `bias` and `amplitude` are dimensionless as printed (how they become moments is a
    scenario choice; see `sim.moments`). Frequencies in rad/s.
    """

    bias: float
    amplitude: float
    omega_continuous_rad_s: float
    omega_loose_joint_rad_s: float


@dataclass(frozen=True)
class Vehicle:
    """A vehicle in SI units. Times in s from the start of thrust tailoff.

    Stiffness and damping are positive numbers: the restoring moment is
    ``-restoring_n_m_rad(t) * angle`` and the damping moment ``-damping * rate``.
    """

    name: str
    description: str
    source_file: str
    mass_kg: float
    payload_mass_kg: float
    ixx_kg_m2: float
    iyy_kg_m2: float
    izz_kg_m2: float
    length_m: float
    cg_from_nose_m: float
    payload_length_m: float
    diameter_m: float
    static_margin_m: float
    normal_force_slope_per_rad: float
    axial_force_coefficient: float
    restoring_n_m_rad: Profile
    aero_damping_n_m_s_rad: Profile
    jet_damping_n_m_s_rad: Profile
    thrust_n: Profile
    roll_rate_rad_s: Profile
    bent_payload_moment_n_m: float
    bent_payload_offset_m: float
    bent_payload_body_angle_rad: float
    arbitrary_moment_n_m: float
    arbitrary_direction_rad: float
    vibratory: VibratoryData
    payload_cg_station_m: float
    gyro_station_m: float
    accel_station_m: float
    load_stations_m: tuple[float, ...]
    structure: StructureTable | None
    sources: dict[str, str]
    raw: dict[str, Any]
    # Roll equation Ixx p' = (q/q0) (L0 - Lp0 p) (both None when the file gives none):
    # the equilibrium spin rate L0/Lp0 (rad/s) and the roll damping Lp0 at burnout (N m s).
    roll_equilibrium_rad_s: float | None = None
    roll_damping_n_m_s_rad: float | None = None
    _modes_cache: dict[tuple[float | None, int], Modes] = field(
        default_factory=dict, repr=False, compare=False)

    def modes(self, joint_stiffness_n_m_rad: float | None, n_modes: int) -> Modes:
        """Free-free bending modes (continuous vehicle when the joint stiffness is None),
        computed once per (stiffness, count) and cached: parameter changes at run time
        rebuild the model, not the eigenproblem."""
        if self.structure is None:
            raise InputError(f"{self.source_file}: no structure table, so no elastic modes")
        key = (joint_stiffness_n_m_rad, n_modes)
        if key not in self._modes_cache:
            self._modes_cache[key] = self.structure.modes(joint_stiffness_n_m_rad, n_modes=n_modes)
        return self._modes_cache[key]

    @property
    def bent_payload_mass_moment_kg_m2(self) -> float:
        """m e l of the bent payload: payload mass, lateral offset, arm to the mass center."""
        return (self.payload_mass_kg * self.bent_payload_offset_m
                * (self.cg_from_nose_m - self.payload_cg_station_m))

    @property
    def nozzle_arm_m(self) -> float:
        """Distance from the mass center aft to the nozzle exit (the paper's l1), m."""
        return self.length_m - self.cg_from_nose_m

    @property
    def reference_area_m2(self) -> float:
        """Body cross-section, m^2."""
        import math

        return math.pi * self.diameter_m**2 / 4.0


class _Reader:
    """Field access on a parsed TOML document with one-line errors naming file and field."""

    def __init__(self, doc: dict[str, Any], file: str) -> None:
        self.doc = doc
        self.file = file
        self.sources: dict[str, str] = {}

    def fail(self, field: str, expected: str) -> InputError:
        return InputError(f"{self.file}: field '{field}': expected {expected}")

    def _entry(self, dotted: str) -> dict[str, Any]:
        node: Any = self.doc
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                raise self.fail(dotted, "this field to be present")
            node = node[part]
        if not isinstance(node, dict):
            raise self.fail(dotted, "an inline table with 'value' and 'source'")
        src = node.get("source")
        if not isinstance(src, str) or not src.strip():
            raise self.fail(
                dotted + ".source", "a non-empty string saying where the value comes from"
            )
        self.sources[dotted] = src
        return node

    def scalar(self, dotted: str, factor: float = 1.0, *, positive: bool = False) -> float:
        node = self._entry(dotted)
        v = node.get("value")
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise self.fail(dotted + ".value", "a number")
        if positive and not v > 0:
            raise self.fail(dotted + ".value", f"a positive number, got {v}")
        return float(v) * factor

    def has(self, dotted: str) -> bool:
        node: Any = self.doc
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                return False
            node = node[part]
        return True

    def text(self, dotted: str) -> str:
        node = self._entry(dotted)
        v = node.get("value")
        if not isinstance(v, str) or not v:
            raise self.fail(dotted + ".value", "a non-empty string")
        return v

    def vector(self, dotted: str, factor: float, length: int) -> tuple[float, ...]:
        node = self._entry(dotted)
        v = node.get("value")
        if not isinstance(v, list) or len(v) != length or not all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in v
        ):
            raise self.fail(dotted + ".value", f"a list of {length} numbers")
        return tuple(float(x) * factor for x in v)

    def profile(self, dotted: str, factor: float, extrapolate: Extrapolation) -> Profile:
        node = self._entry(dotted)
        t, v = node.get("time_s"), node.get("value")
        for key, arr in (("time_s", t), ("value", v)):
            if (
                not isinstance(arr, list)
                or not arr
                or not all(isinstance(x, int | float) and not isinstance(x, bool) for x in arr)
            ):
                raise self.fail(f"{dotted}.{key}", "a non-empty list of numbers")
        assert isinstance(t, list) and isinstance(v, list)
        if len(t) != len(v):
            raise self.fail(
                dotted, f"'time_s' and 'value' of equal length, got {len(t)} and {len(v)}"
            )
        if any(b <= a for a, b in itertools.pairwise(t)):
            raise self.fail(dotted + ".time_s", "strictly ascending times")
        try:
            return Profile(
                tuple(float(x) for x in t), tuple(float(x) * factor for x in v), extrapolate
            )
        except ValueError as exc:
            raise self.fail(dotted + ".value", str(exc)) from None


def packaged_vehicle_names() -> list[str]:
    """Names of the vehicles shipped with the package (structure tables excluded)."""
    return [n for n in packaged_names("vehicles") if "-" not in n]


def _read_toml(text: str, file: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{file}: not valid TOML: {exc}") from None


def load_vehicle(name_or_path: str | Path) -> Vehicle:
    """Load a packaged vehicle by name (``"nitehawk9"``) or a vehicle file by path.

    A structure table named by the file is read from beside it.
    """
    text, label = read_data_file(name_or_path, folder="vehicles", kind="vehicle",
                                 known=packaged_vehicle_names)
    path = Path(name_or_path)
    folder = (path.parent if (path.suffix == ".toml" or path.exists())
              else Path(str(resources.files("sim").joinpath("data/vehicles"))))
    return parse_vehicle(text, label, folder)


def _structure(r: _Reader, folder: Path | None) -> StructureTable | None:
    if not r.has("structure.table_file"):
        return None
    name = r.text("structure.table_file")
    if folder is None:  # text without a file: the packaged tables
        folder = Path(str(resources.files("sim").joinpath("data/vehicles")))
    try:
        return load_structure_table(folder / name)
    except ValueError as exc:
        raise InputError(str(exc)) from None


def parse_vehicle(text: str, file: str, folder: Path | None = None) -> Vehicle:
    """Parse vehicle TOML text; `file` names it in error messages, `folder` is where a
    structure table it names is looked for."""
    doc = _read_toml(text, file)
    r = _Reader(doc, file)
    if doc.get("format") != VEHICLE_FORMAT:
        raise r.fail("format", f"'{VEHICLE_FORMAT}'")
    name = doc.get("name")
    if not isinstance(name, str) or not name:
        raise r.fail("name", "a non-empty string")
    lbft = u.N_M_PER_LBF_FT
    per_deg = lbft * u.DEG_PER_RAD  # lb-ft per degree -> N m per rad
    restoring = r.profile("aero.restoring_lb_ft_deg", -per_deg, "exponential")
    if any(v <= 0 for v in restoring.values):
        raise r.fail("aero.restoring_lb_ft_deg.value", "negative values (f1 < 0 is restoring)")
    damping = r.profile("aero.damping_lb_ft_s_rad", lbft, "exponential")
    vib = VibratoryData(
        bias=r.scalar("perturbations.vibratory.bias"),
        amplitude=r.scalar("perturbations.vibratory.amplitude"),
        omega_continuous_rad_s=r.scalar(
            "perturbations.vibratory.omega_continuous_rad_s", positive=True
        ),
        omega_loose_joint_rad_s=r.scalar(
            "perturbations.vibratory.omega_loose_joint_rad_s", positive=True
        ),
    )
    cg = r.scalar("geometry.cg_station_in", u.M_PER_IN, positive=True)
    vehicle = Vehicle(
        name=name,
        description=str(doc.get("description", "")),
        source_file=file,
        mass_kg=r.scalar("mass.weight_lb", u.KG_PER_LB, positive=True),
        payload_mass_kg=r.scalar("mass.payload_weight_lb", u.KG_PER_LB, positive=True),
        ixx_kg_m2=r.scalar("mass.ixx_slug_ft2", u.KG_M2_PER_SLUG_FT2, positive=True),
        iyy_kg_m2=r.scalar("mass.iyy_slug_ft2", u.KG_M2_PER_SLUG_FT2, positive=True),
        izz_kg_m2=r.scalar("mass.izz_slug_ft2", u.KG_M2_PER_SLUG_FT2, positive=True),
        length_m=r.scalar("geometry.length_in", u.M_PER_IN, positive=True),
        cg_from_nose_m=r.scalar("geometry.cg_station_in", u.M_PER_IN, positive=True),
        payload_length_m=r.scalar("geometry.payload_length_in", u.M_PER_IN, positive=True),
        diameter_m=r.scalar("geometry.diameter_in", u.M_PER_IN, positive=True),
        static_margin_m=r.scalar("geometry.static_margin_in", u.M_PER_IN, positive=True),
        normal_force_slope_per_rad=r.scalar("aero.normal_force_slope_per_rad", positive=True),
        axial_force_coefficient=r.scalar("aero.axial_force_coefficient"),
        restoring_n_m_rad=restoring,
        aero_damping_n_m_s_rad=damping,
        jet_damping_n_m_s_rad=r.profile("propulsion.jet_damping_lb_ft_s_rad", lbft, "zero"),
        thrust_n=r.profile("propulsion.thrust_lb", u.N_PER_LBF, "zero"),
        roll_rate_rad_s=r.profile("roll.rate_rad_s", 1.0, "hold"),
        bent_payload_moment_n_m=r.scalar("perturbations.bent_payload.moment_lb_ft", lbft),
        bent_payload_offset_m=r.scalar("perturbations.bent_payload.offset_in", u.M_PER_IN),
        bent_payload_body_angle_rad=r.scalar(
            "perturbations.bent_payload.body_angle_deg", u.RAD_PER_DEG
        ),
        arbitrary_moment_n_m=r.scalar("perturbations.arbitrary.moment_lb_ft", lbft),
        arbitrary_direction_rad=r.scalar("perturbations.arbitrary.direction_deg", u.RAD_PER_DEG),
        vibratory=vib,
        payload_cg_station_m=r.scalar("perturbations.bent_payload.station_in", u.M_PER_IN),
        gyro_station_m=(r.scalar("instruments.gyro_station_in", u.M_PER_IN)
                        if r.has("instruments.gyro_station_in") else cg),
        accel_station_m=(r.scalar("instruments.accel_station_in", u.M_PER_IN)
                         if r.has("instruments.accel_station_in") else cg),
        load_stations_m=(r.vector("aero.load_stations_in", u.M_PER_IN, 2)
                         if r.has("aero.load_stations_in") else ()),
        structure=_structure(r, folder),
        roll_equilibrium_rad_s=(r.scalar("roll.equilibrium_rate_rad_s", positive=True)
                                if r.has("roll.equilibrium_rate_rad_s") else None),
        roll_damping_n_m_s_rad=(r.scalar("roll.damping_lb_ft_s_rad", lbft, positive=True)
                                if r.has("roll.damping_lb_ft_s_rad") else None),
        sources=r.sources,
        raw=doc,
    )
    if not 0 < vehicle.cg_from_nose_m < vehicle.length_m:
        raise r.fail("geometry.cg_station_in.value", "a station between the nose and the tail")
    if vehicle.structure is not None and len(vehicle.load_stations_m) != 2:
        raise r.fail("aero.load_stations_in",
                     "two load stations (nose, fins) for the elastic model")
    if "flight" in doc:  # the trajectory's section: checked on reading, like the rest
        from sim.launch_vehicle import parse_launch_vehicle

        parse_launch_vehicle(doc, file, name=name, length_m=vehicle.length_m,
                             cg_from_nose_m=vehicle.cg_from_nose_m)
    if vehicle.ixx_kg_m2 >= vehicle.iyy_kg_m2:
        raise r.fail(
            "mass.ixx_slug_ft2.value", "a roll inertia below the pitch inertia (slender body)"
        )
    return vehicle

"""Scenarios: which vehicle, which perturbing moments, which scales and initial state.

A scenario file is flat TOML whose keys are the fields of `Scenario` (plus ``format``).
Values are SI or dimensionless: imperial data belong in vehicle files. The packaged
catalogue (``sim/data/scenarios``) holds one file per case of the paper.

The same file may carry keys that configure other layers (the link faults that
telemetry reads): the simulator knows nothing of them, so the caller names them
(`read_scenario_file`'s ``claim``) and gets their raw values back beside the Scenario.
A key nobody claims is an error, so a misspelt field is never silently ignored.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Collection
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any, Literal, get_args

from sim.datafiles import packaged_names, read_data_file
from sim.errors import InputError
from sim.launch import check_launch_fields
from sim.sensor_faults import parse_sensor_faults

SCENARIO_FORMAT = "burnout-scenario/1"

RollProfileKind = Literal["vehicle", "resonant", "equation"]
BentPayloadLaw = Literal["centrifugal", "constant"]
ArbitraryLaw = Literal["dynamic-pressure", "constant"]
VibratoryKind = Literal["none", "continuous", "loose-joint"]
VibratoryCoupling = Literal["restoring-angle", "as-printed"]
VibratoryFrame = Literal["aeroballistic", "body"]
VibratorySource = Literal["printed", "modal"]
ModalInitial = Literal["static", "rest"]
Aeroelastic = Literal["paper", "full"]
AeroSource = Literal["paper-reconstruction", "trajectory"]


@dataclass(frozen=True)
class Scenario:
    """One simulated flight. Angles in rad, rates in rad/s, times in s.

    The initial state defaults to the paper's, from Tomahawk coning flight 152-45:
    r2(0) = 0, r3'(0) = 0, r3(0) = 0.035 rad, r2'(0) = 0.882 rad/s.
    """

    name: str = "custom"
    figure: str = ""
    description: str = ""
    vehicle: str = "nitehawk9"
    duration_s: float = 6.0
    rate_hz: float = 1000.0
    restoring_scale: float = 1.0
    damping_scale: float = 1.0
    # "vehicle": the vehicle file's roll-rate table; "resonant": the roll rate follows
    # the pitch natural frequency sqrt(k(t) / (Iyy - Ixx)) (roll-pitch lock-in, prescribed:
    # a sensitivity); "equation": the vehicle's roll equation (roll forcing and damping
    # scaling with the dynamic pressure) from the table's initial rate.
    roll_profile: RollProfileKind = "vehicle"
    roll_rate_scale: float = 1.0
    # Roll equation only: times the vehicle's equilibrium (fin-cant) spin rate.
    roll_equilibrium_scale: float = 1.0
    # "centrifugal": the bent payload's moment is m e l p^2 at the instantaneous roll rate;
    # "constant": the paper's 195 lb-ft held whatever the roll rate (sensitivity).
    bent_payload_law: BentPayloadLaw = "centrifugal"
    # "dynamic-pressure": the arbitrary moment is aerodynamic (200 lb-ft at burnout times
    # q(t)/q(0)); "constant": held into vacuum (sensitivity).
    arbitrary_moment_law: ArbitraryLaw = "dynamic-pressure"
    bent_payload: bool = False
    arbitrary_moment: bool = False
    vibratory: VibratoryKind = "none"
    vibratory_scale: float = 1.0
    vibratory_coupling: VibratoryCoupling = "restoring-angle"
    vibratory_frame: VibratoryFrame = "aeroballistic"
    # "printed": the paper's typed f4, f5 (with the elastic body); "modal": the vibration
    # comes out of the modal equations (6), with the loose joint for "loose-joint".
    vibratory_source: VibratorySource = "printed"
    thrust_misalignment_rad: float = 0.0
    rigid: bool = False
    n_modes: int = 2  # bending modes per plane in the elastic model
    structural_damping_ratio: float = 0.0  # the paper neglects it (assumption 5)
    joint_stiffness_scale: float = 1.0  # times the vehicle's loose-joint spring
    # The two-body model of the loose joint (sim.twobody): the joint mode's damping ratio
    # (0 = the paper's assumption 5), a free-play dead-band (rad), and whether
    # `burnout simulate` also runs it.
    joint_damping_ratio: float = 0.0
    joint_free_play_rad: float = 0.0
    two_body: bool = False
    modal_initial: ModalInitial = "static"
    # "paper": Eqs. (5)-(6) as written (loads follow the rigid angle; feedback through the
    # thrust); "full": the elastic incidence loads the body too (see sim.elastic).
    aeroelastic: Aeroelastic = "paper"
    pitch_rad: float = 0.0
    yaw_rad: float = 0.035
    pitch_rate_rad_s: float = 0.882
    yaw_rate_rad_s: float = 0.0
    roll_angle_rad: float = 0.0
    seed: int = 0
    # Faults of the vehicle's sensors, in the spec syntax of sim.sensor_faults
    # (docs/faults-sensors.md); "" is none.
    sensor_faults: str = ""
    # Where f1 and f2 come from (issue 14): "paper-reconstruction" is the vehicle file's
    # reconstructed tables; "trajectory" derives them from the point-mass trajectory
    # (sim.flight_aero). `flight` runs the whole flight from the pad (sim.flight):
    # `duration_s` then counts from the start of the pad hold, ending at impact.
    aero_source: AeroSource = "paper-reconstruction"
    flight: bool = False
    launch_elevation_deg: float = 85.0
    launch_azimuth_deg: float = 90.0  # clockwise from north
    site_latitude_deg: float = 37.8402  # sim.launch.DEFAULT_SITE (Wallops)
    site_longitude_deg: float = -75.4781
    site_altitude_m: float = 3.0
    rail_length_m: float = 6.0
    pad_hold_s: float = 2.0
    thrust_scale: float = 1.0
    wind_east_m_s: float = 0.0  # constant wind, toward east and north
    wind_north_m_s: float = 0.0

    def with_overrides(
        self, overrides: dict[str, str | float | int | bool], origin: str = "overrides"
    ) -> Scenario:
        """A copy with fields replaced; string values are parsed by the field's type.

        Errors are InputErrors with `origin` (a file, or by default the argument name
        ``"overrides"``, which the command line maps to ``--set``) and the field.
        """
        known = {f.name: f for f in fields(self)}
        changes: dict[str, Any] = {}
        for key, raw in overrides.items():
            if key not in known:
                raise InputError(
                    f"unknown scenario field '{key}' (known: {', '.join(sorted(known))})",
                    origin=origin)
            changes[key] = _coerce(known[key], raw, origin)
        out = dataclasses.replace(self, **changes)
        out.validate(origin)
        return out

    def validate(self, origin: str) -> None:
        """Raise InputError naming `origin` and the field when a value is out of range."""
        positive = ("duration_s", "rate_hz")
        for name in positive:
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"expected a positive number, got {v}", origin=origin,
                                 field=name)
        nonneg = ("restoring_scale", "damping_scale", "roll_rate_scale", "vibratory_scale",
                  "structural_damping_ratio", "roll_equilibrium_scale", "joint_damping_ratio",
                  "joint_free_play_rad")
        for name in nonneg:
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"expected a number >= 0, got {v}", origin=origin, field=name)
        if not 1 <= self.n_modes <= 8:
            raise InputError(f"expected 1 to 8, got {self.n_modes}", origin=origin,
                             field="n_modes")
        if not (math.isfinite(self.joint_stiffness_scale) and self.joint_stiffness_scale > 0):
            raise InputError(f"expected a number > 0, got {self.joint_stiffness_scale}",
                             origin=origin, field="joint_stiffness_scale")
        for f in fields(self):
            if f.type in ("float",) and not math.isfinite(getattr(self, f.name)):
                raise InputError("expected a finite number", origin=origin, field=f.name)
        check_launch_fields(dataclasses.asdict(self), origin)
        parse_sensor_faults(self.sensor_faults, origin, "sensor_faults")


_LITERALS: dict[str, tuple[str, ...]] = {
    "RollProfileKind": get_args(RollProfileKind),
    "BentPayloadLaw": get_args(BentPayloadLaw),
    "ArbitraryLaw": get_args(ArbitraryLaw),
    "VibratoryKind": get_args(VibratoryKind),
    "VibratoryCoupling": get_args(VibratoryCoupling),
    "VibratoryFrame": get_args(VibratoryFrame),
    "VibratorySource": get_args(VibratorySource),
    "ModalInitial": get_args(ModalInitial),
    "Aeroelastic": get_args(Aeroelastic),
    "AeroSource": get_args(AeroSource),
}


def _coerce(f: dataclasses.Field[Any], raw: object, origin: str) -> Any:
    """Convert `raw` (a TOML value or a command-line string) to the type of field `f`."""
    typ = str(f.type)

    def bad(expected: str) -> InputError:
        return InputError(f"expected {expected}, got {raw!r}", origin=origin, field=f.name)

    if typ == "bool":
        if isinstance(raw, bool):
            return raw
        if isinstance(raw, str) and raw.lower() in ("true", "false", "1", "0", "yes", "no"):
            return raw.lower() in ("true", "1", "yes")
        raise bad("true or false")
    if typ == "float":
        if isinstance(raw, bool):
            raise bad("a number")
        try:
            v = float(raw)  # type: ignore[arg-type]
        except (TypeError, ValueError):
            raise bad("a number") from None
        if not math.isfinite(v):
            raise bad("a finite number")
        return v
    if typ == "int":
        if isinstance(raw, bool):
            raise bad("an integer")
        if isinstance(raw, int):
            return raw
        try:
            return int(str(raw), 0)
        except ValueError:
            raise bad("an integer") from None
    if typ in _LITERALS:
        choices = _LITERALS[typ]
        if raw in choices:
            return raw
        raise bad("one of " + ", ".join(choices))
    if typ == "str":
        if isinstance(raw, str):
            return raw
        raise bad("a string")
    raise AssertionError(f"unhandled field type {typ}")  # a programming error, not input


@dataclass(frozen=True)
class ScenarioFile:
    """A scenario file as read: the Scenario, the label that names the file in messages,
    and the raw TOML values of the keys the caller claimed for its own layer (absent
    keys are left out)."""

    scenario: Scenario
    origin: str
    claimed: dict[str, object]


def parse_scenario_file(text: str, file: str, claim: Collection[str] = ()) -> ScenarioFile:
    """Parse scenario TOML text; `file` names it in error messages. The keys in `claim`
    belong to the caller's layer: they are set aside, not parsed as Scenario fields."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}", origin=file) from None
    if doc.pop("format", None) != SCENARIO_FORMAT:
        raise InputError(f"expected '{SCENARIO_FORMAT}'", origin=file, field="format")
    claimed = {key: doc.pop(key) for key in claim if key in doc}
    return ScenarioFile(Scenario().with_overrides(doc, origin=file), file, claimed)


def parse_scenario(text: str, file: str, claim: Collection[str] = ()) -> Scenario:
    """Parse scenario TOML text; `file` names it in error messages. The keys in `claim`
    (other layers' configuration in the same file) are ignored."""
    return parse_scenario_file(text, file, claim).scenario


def packaged_scenario_names() -> list[str]:
    """Names of the packaged scenarios, in catalogue order (the paper's order)."""
    return sorted(packaged_names("scenarios"), key=_catalogue_key)


_ORDER = [
    "normal",
    "lock-in",
    "case1",
    "case2",
    "case3",
    "case4",
    "case5",
    "case6",
    "case7",
    "case8-f1",
    "case8-f2",
    "rigid-normal",
    "rigid-bent",
    "rigid-arbitrary",
    "flight",
]


def _catalogue_key(name: str) -> tuple[int, str]:
    return (_ORDER.index(name) if name in _ORDER else len(_ORDER), name)


def read_scenario_file(name_or_path: str | Path, claim: Collection[str] = ()) -> ScenarioFile:
    """Read a packaged scenario by name (``"normal"``) or a scenario file by path, setting
    aside the keys in `claim` (other layers' configuration) with their raw values."""
    text, label = read_data_file(name_or_path, folder="scenarios", kind="scenario",
                                 known=packaged_scenario_names)
    return parse_scenario_file(text, label, claim)


def load_scenario(name_or_path: str | Path, claim: Collection[str] = ()) -> Scenario:
    """Load a packaged scenario by name (``"normal"``) or a scenario file by path; the
    keys in `claim` (other layers' configuration in the same file) are ignored."""
    return read_scenario_file(name_or_path, claim).scenario

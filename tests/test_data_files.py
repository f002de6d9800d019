"""Vehicle and scenario files: SI conversion, sources, the catalogue, and bad input."""

from __future__ import annotations

import math
import re
from importlib import resources

import numpy as np
import pytest

from sim import units as u
from sim.errors import InputError
from sim.profiles import Profile
from sim.scenario import Scenario, load_scenario, packaged_scenario_names, parse_scenario
from sim.vehicle import load_vehicle, parse_vehicle

NITEHAWK_TEXT = resources.files("sim").joinpath("data/vehicles/nitehawk9.toml").read_text()


def test_conversion_factors_match_nist():
    """NIST SP 811 (2008), Appendix B: 1 slug = 14.593 90 kg, 1 lbf = 4.448 222 N,
    1 lbf ft = 1.355 818 N m, 1 slug ft^2 = 1.355 818 kg m^2 (same digits: 1 slug ft^2 =
    1 lbf ft s^2). Tolerance: the published digits."""
    assert pytest.approx(14.59390, abs=1e-5) == u.KG_PER_SLUG
    assert pytest.approx(4.448222, abs=1e-6) == u.N_PER_LBF
    assert pytest.approx(1.355818, abs=1e-6) == u.N_M_PER_LBF_FT
    assert pytest.approx(1.355818, abs=1e-6) == u.KG_M2_PER_SLUG_FT2


def test_nitehawk_in_si(nitehawk):
    """The paper's numbers, converted by hand: 255 lb = 115.67 kg, 335 slug ft^2 =
    454.20 kg m^2, 1.96 slug ft^2 = 2.657 kg m^2, station 105.6 in = 2.682 m, 195 lb ft =
    264.4 N m, 200 lb ft = 271.2 N m, Table 1 at t = 0: 892 lb ft s = 1209.4 N m s."""
    assert nitehawk.mass_kg == pytest.approx(115.67, abs=0.01)
    assert nitehawk.iyy_kg_m2 == pytest.approx(454.20, abs=0.01)
    assert nitehawk.ixx_kg_m2 == pytest.approx(2.657, abs=0.001)
    assert nitehawk.cg_from_nose_m == pytest.approx(2.682, abs=0.001)
    assert nitehawk.bent_payload_moment_n_m == pytest.approx(264.4, abs=0.1)
    assert nitehawk.arbitrary_moment_n_m == pytest.approx(271.2, abs=0.1)
    assert nitehawk.aero_damping_n_m_s_rad(np.array([0.0]))[0] == pytest.approx(1209.4, abs=0.1)


def test_table_one_is_reproduced_at_its_points(nitehawk):
    """Paper Table 1, M_q against time, is interpolated through its points exactly."""
    times = [0, 0.5, 1, 2, 3, 4, 5, 6]
    table = [892, 780, 665, 456, 298, 210, 140, 96]
    got = nitehawk.aero_damping_n_m_s_rad(np.array(times)) / u.N_M_PER_LBF_FT
    assert np.allclose(got, table, rtol=1e-12)


def test_restoring_curve_matches_its_stated_calibration(nitehawk):
    """The vehicle file says f1 is scaled so the rigid pitch frequency sqrt(k/I) is 2.5 Hz
    at 2 s, and shaped like Table 1. Check both, to 0.01 %."""
    k2 = nitehawk.restoring_n_m_rad(np.array([2.0]))[0]
    assert math.sqrt(k2 / nitehawk.iyy_kg_m2) / (2 * math.pi) == pytest.approx(2.5, rel=1e-4)
    t = np.array([0.0, 1.0, 4.0, 6.0])
    ratio_k = nitehawk.restoring_n_m_rad(t) / k2
    ratio_d = nitehawk.aero_damping_n_m_s_rad(t) / nitehawk.aero_damping_n_m_s_rad(np.array([2.0]))
    assert np.allclose(ratio_k, ratio_d, rtol=1e-4)


def test_every_quantity_has_a_source_and_reconstructions_say_so(nitehawk):
    """Every value carries a source; those the paper does not give say 'reconstructed'."""
    reconstructed = {
        "aero.restoring_lb_ft_deg",
        "roll.rate_rad_s",
        "propulsion.jet_damping_lb_ft_s_rad",
        "propulsion.thrust_lb",
        "geometry.diameter_in",
        "perturbations.vibratory.omega_loose_joint_rad_s",
    }
    assert len(nitehawk.sources) >= 20
    for key in reconstructed:
        assert nitehawk.sources[key].startswith("reconstructed:"), key
    assert nitehawk.sources["aero.damping_lb_ft_s_rad"].startswith("paper")
    assert "CALIBRATED" in nitehawk.sources["aero.restoring_lb_ft_deg"]


def test_roll_rate_reconstruction_is_the_centrifugal_reading(nitehawk):
    """The 35.5 lb force of the paper = m_payload e p^2 with e = 0.143 in gives p = 27.7 rad/s."""
    force = 35.5 * u.N_PER_LBF
    p = math.sqrt(force / (nitehawk.payload_mass_kg * nitehawk.bent_payload_offset_m))
    assert nitehawk.roll_rate_rad_s(np.array([3.0]))[0] == pytest.approx(p, rel=0.005)


def test_profile_exponential_extrapolation_and_integral():
    """Past its end an exponential profile continues the last segment's ratio
    (96 * 96/140 one second after Table 1 ends); integrals are exact for constants and lines."""
    prof = Profile((5.0, 6.0), (140.0, 96.0), "exponential")
    assert prof(np.array([7.0]))[0] == pytest.approx(96.0 * 96.0 / 140.0, rel=1e-12)
    line = Profile((0.0, 2.0), (1.0, 3.0), "hold")
    assert line.integral(np.array([2.0, 3.0])) == pytest.approx([4.0, 7.0], rel=1e-12)
    assert Profile.constant(2.5).integral(np.array([4.0]))[0] == pytest.approx(10.0)
    gone = Profile((0.0, 1.0), (2.0, 0.0), "zero")
    assert gone(np.array([1.5]))[0] == 0.0


def _broken(pattern: str, replacement: str) -> str:
    text, n = re.subn(pattern, replacement, NITEHAWK_TEXT, count=1, flags=re.MULTILINE)
    assert n == 1, pattern
    return text


@pytest.mark.parametrize(
    ("pattern", "replacement", "field"),
    [
        (r"^weight_lb = .*$", "", "mass.weight_lb"),
        (r"value = 255\.0", 'value = "heavy"', "mass.weight_lb.value"),
        (r"value = 335\.0, source = \"[^\"]*\"", "value = 335.0", "mass.iyy_slug_ft2.source"),
        (r"value = 0\.0, source = \"reconstructed: the direction", 'value = -1, source = "x', None),
        (r"\[892\.0, 780\.0", "[892.0, 780.0, 1.0", "aero.damping_lb_ft_s_rad"),
        (
            r"time_s = \[0\.0, 0\.5, 0\.94\], value = \[36",
            "time_s = [0.0, 0.5, 0.4], value = [36",
            "propulsion.jet_damping_lb_ft_s_rad.time_s",
        ),
        (r"-2822\.0", "2822.0", "aero.restoring_lb_ft_deg.value"),
        (r"^format = .*$", 'format = "other/9"', "format"),
        (r"^\[mass\]$", "[mass", None),
    ],
)
def test_malformed_vehicle_file(pattern, replacement, field):
    """Each defect gives an InputError whose one-line message names the file and field."""
    text = _broken(pattern, replacement)
    if field is None and "body_angle" not in pattern and "direction" not in pattern:
        with pytest.raises(InputError, match=r"^bad\.toml: not valid TOML"):
            parse_vehicle(text, "bad.toml")
        return
    if field is None:  # a negative body angle is allowed: the file must still load
        parse_vehicle(text, "bad.toml")
        return
    with pytest.raises(InputError) as exc:
        parse_vehicle(text, "bad.toml")
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith("bad.toml: ")
    assert f"'{field}'" in msg


def test_unknown_vehicle_name():
    with pytest.raises(InputError, match=r"no such vehicle.*nitehawk9"):
        load_vehicle("saturn5")


def test_catalogue_has_every_case_of_the_paper():
    names = packaged_scenario_names()
    expected = [
        "normal",
        "lock-in",
        *(f"case{i}" for i in range(1, 8)),
        "case8-f1",
        "case8-f2",
        "rigid-normal",
        "rigid-bent",
        "rigid-arbitrary",
        "flight",  # the whole flight from the pad (issue 14), not a case of the paper
    ]
    assert names == expected


def test_catalogue_encodes_the_paper_cases():
    """Spot checks against the paper's case descriptions."""
    assert load_scenario("case8-f1").restoring_scale == 0.8
    assert load_scenario("case8-f2").damping_scale == 0.8
    c7 = load_scenario("case7")
    assert (c7.vibratory, c7.vibratory_scale, c7.bent_payload, c7.arbitrary_moment) == (
        "loose-joint",
        4.0,
        True,
        True,
    )
    assert load_scenario("case4").vibratory == "continuous"
    assert load_scenario("lock-in").roll_profile == "resonant"
    assert all(load_scenario(n).rigid for n in ("rigid-normal", "rigid-bent", "rigid-arbitrary"))
    s = load_scenario("normal")
    # Initial conditions of Tomahawk coning flight 152-45 (paper).
    assert (s.pitch_rad, s.yaw_rad, s.pitch_rate_rad_s, s.yaw_rate_rad_s) == (0, 0.035, 0.882, 0)


def test_scenario_overrides_parse_by_type():
    s = Scenario().with_overrides(
        {"restoring_scale": "0.8", "bent_payload": "true", "vibratory": "loose-joint", "seed": "42"}
    )
    assert (s.restoring_scale, s.bent_payload, s.vibratory, s.seed) == (
        0.8,
        True,
        "loose-joint",
        42,
    )


@pytest.mark.parametrize(
    ("overrides", "needle"),
    [
        ({"nope": "1"}, "unknown scenario field 'nope'"),
        ({"restoring_scale": "abc"}, "field 'restoring_scale': expected a number"),
        ({"duration_s": "-1"}, "field 'duration_s': expected a positive number"),
        ({"rate_hz": "0"}, "field 'rate_hz': expected a positive number"),
        ({"damping_scale": "nan"}, "field 'damping_scale': expected a finite number"),
        (
            {"vibratory": "wobbly"},
            "field 'vibratory': expected one of none, continuous, loose-joint",
        ),
        ({"bent_payload": "maybe"}, "field 'bent_payload': expected true or false"),
    ],
)
def test_bad_overrides(overrides, needle):
    with pytest.raises(InputError, match=re.escape(needle)):
        Scenario().with_overrides(overrides)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ('name = "x"', "field 'format': expected 'burnout-scenario/1'"),
        ('format = "burnout-scenario/1"\nbogus = 1', "unknown scenario field 'bogus'"),
        (
            'format = "burnout-scenario/1"\nduration_s = "long"',
            "field 'duration_s': expected a number",
        ),
        ('format = "burnout-scenario/1"\nduration_s = ', "not valid TOML"),
    ],
)
def test_malformed_scenario_file(text, needle):
    with pytest.raises(InputError, match=re.escape(needle)) as exc:
        parse_scenario(text, "my.toml")
    assert str(exc.value).startswith("my.toml: ")

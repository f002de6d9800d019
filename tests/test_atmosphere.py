"""The atmosphere against the ICAO Standard Atmosphere's table values and its stated extension.

Reference: ICAO Doc 7488/3, Manual of the ICAO Standard Atmosphere (1993), identical to
ISO 2533:1975 and to the U.S. Standard Atmosphere 1976 below 32 km: the layer bases at
geopotential altitudes 0, 11, 20, 32 and 47 km, with their temperatures, pressures and
densities as tabulated there. Geometric altitude h from geopotential H by the standard's
own relation h = r H / (r - H), r = 6356766 m.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.atmosphere import (
    GAS_CONSTANT_J_KG_K,
    TABLE_TOP_M,
    atmosphere,
    density_and_sound_speed,
    pressure_altitude_m,
)
from sim.units import G0_M_S2

R_ICAO_M = 6356766.0
# (geopotential m, T K, p Pa, rho kg/m^3): ICAO Doc 7488/3 layer bases.
ICAO_TABLE = [
    (0.0, 288.15, 101325.0, 1.225),
    (11000.0, 216.65, 22632.06, 0.3639176),
    (20000.0, 216.65, 5474.889, 0.08803489),
    (32000.0, 228.65, 868.0187, 0.01322497),
    (47000.0, 270.65, 110.9063, 0.001427532),
]


@pytest.mark.parametrize(("h_geopotential", "t_k", "p_pa", "rho"), ICAO_TABLE)
def test_layer_bases_match_the_icao_table(h_geopotential, t_k, p_pa, rho):
    h = R_ICAO_M * h_geopotential / (R_ICAO_M - h_geopotential)
    a = atmosphere(h)
    # 1e-5: the table's printed digits; the 25 m interpolation adds < 1e-6.
    assert float(a.temperature_k) == pytest.approx(t_k, rel=1e-5)
    assert float(a.pressure_pa) == pytest.approx(p_pa, rel=1e-5)
    assert float(a.density_kg_m3) == pytest.approx(rho, rel=1e-5)
    # speed of sound of the ICAO table: sqrt(1.4 R T), 340.294 m/s at sea level
    assert float(a.speed_of_sound_m_s) == pytest.approx(math.sqrt(1.4 * 287.05287 * t_k),
                                                        rel=1e-5)


def test_sea_level_speed_of_sound_is_the_tabulated_value():
    assert float(atmosphere(0.0).speed_of_sound_m_s) == pytest.approx(340.294, abs=1e-3)


def test_scalar_fast_path_equals_the_array_path():
    h = np.array([-4000.0, 0.0, 123.4, 11019.0, 47350.0, 80999.0, 95000.0, 300e3])
    a = atmosphere(h)
    for i, hi in enumerate(h):
        rho, c = density_and_sound_speed(float(hi))
        assert rho == pytest.approx(float(a.density_kg_m3[i]), rel=1e-12)
        assert c == pytest.approx(float(a.speed_of_sound_m_s[i]), rel=1e-12)


def test_extension_above_81_km_is_isothermal_hydrostatic():
    """Above the table: T held, p and rho fall as exp(-dh / H) with H = R T / g(81 km),
    which is the hydrostatic equation dp/dh = -rho g at constant T."""
    top = atmosphere(TABLE_TOP_M)
    g_top = G0_M_S2 * (R_ICAO_M / (R_ICAO_M + TABLE_TOP_M)) ** 2
    scale = GAS_CONSTANT_J_KG_K * float(top.temperature_k) / g_top
    for dh in (1000.0, 19000.0, 200000.0):
        a = atmosphere(TABLE_TOP_M + dh)
        assert float(a.temperature_k) == pytest.approx(float(top.temperature_k))
        assert float(a.pressure_pa) == pytest.approx(float(top.pressure_pa) * math.exp(-dh / scale),
                                                     rel=1e-12)
    # Continuity at the seam: one grid step below and the extension's first metre.
    below, above = atmosphere(TABLE_TOP_M - 1.0), atmosphere(TABLE_TOP_M + 1.0)
    assert float(above.density_kg_m3) / float(below.density_kg_m3) == pytest.approx(
        math.exp(-2.0 / scale), rel=1e-3)
    # Informative bound: U.S. Standard Atmosphere 1976 at 100 km, 5.604e-7 kg/m^3.
    assert float(atmosphere(100e3).density_kg_m3) == pytest.approx(5.604e-7, rel=0.3)


def test_pressure_altitude_inverts_the_pressure():
    h = np.array([-2000.0, 0.0, 1500.0, 11019.0, 30000.0, 80000.0, 120e3])
    assert pressure_altitude_m(atmosphere(h).pressure_pa) == pytest.approx(h, abs=1e-3)


def test_below_the_table_is_an_error():
    with pytest.raises(ValueError, match="below the ICAO table"):
        atmosphere(-6000.0)

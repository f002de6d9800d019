"""Unit conversions, applied once where the paper's imperial data are read.

Every factor is exact by definition (the international yard and pound agreement of
1959, and the standard acceleration of gravity, CGPM 1901), so no source beyond
those definitions is needed.
"""

from __future__ import annotations

import math

M_PER_IN = 0.0254
M_PER_FT = 0.3048
KG_PER_LB = 0.45359237
G0_M_S2 = 9.80665
N_PER_LBF = KG_PER_LB * G0_M_S2
KG_PER_SLUG = N_PER_LBF / M_PER_FT  # 1 slug accelerates at 1 ft/s^2 under 1 lbf
N_M_PER_LBF_FT = N_PER_LBF * M_PER_FT
N_M_PER_LBF_IN = N_PER_LBF * M_PER_IN
KG_M2_PER_SLUG_FT2 = KG_PER_SLUG * M_PER_FT**2
RAD_PER_DEG = math.pi / 180.0
DEG_PER_RAD = 180.0 / math.pi

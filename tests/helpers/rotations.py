"""Rotation formulas the attitude tests use as their independent reference."""

from __future__ import annotations

import numpy as np


def quat_matrix(q) -> np.ndarray:
    """Body-to-parent rotation of a unit quaternion (w, x, y, z) (the textbook formula)."""
    w, x, y, z = q
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])

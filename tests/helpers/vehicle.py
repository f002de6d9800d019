"""The scenario values a MavlinkVehicle built in a test starts from (its live-tunable
parameters: the `normal` scenario's), so that the wire tests share one copy."""

from __future__ import annotations

SCENARIO = {"restoring_scale": 1.0, "damping_scale": 1.0, "roll_rate_scale": 1.0,
            "bent_payload": False, "arbitrary_moment": False, "vibratory_scale": 1.0}

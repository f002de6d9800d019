"""The attitude and recorder values computed ahead in a chunk's phases
(telemetry.sample_prep) are the per-sample calls' numbers, bit for bit.

Reference: the per-sample path the loop used before (`telemetry.attitude.attitude_of` of
the sample's Observation, `channels.pack_sample` without a head), which
tests/test_output_golden.py ties to the code before issue 17. Compared by the bytes of
every float (struct), so -0.0 against 0.0 or a last-bit difference fails.
"""

from __future__ import annotations

import struct

import pytest

from sim.instruments import InstrumentedStepper, build_instruments
from sim.integrate import Stepper
from sim.model import Observation, build_model
from sim.scenario import load_scenario
from sim.vehicle import load_vehicle
from telemetry.attitude import attitude_of
from telemetry.channels import pack_sample
from telemetry.sample_prep import Prepared, prepare_chunks

FAULTS = "gyro.x:dropout@0.02-0.03; accel.y:nan@0.04-0.05"


def _bits(values) -> bytes:
    """Every number of a nested tuple as its IEEE bytes (bools as 0/1)."""
    out = b""
    for v in values:
        if isinstance(v, tuple):
            out += _bits(v)
        elif v is None:
            out += b"N"
        else:
            out += struct.pack("<d", float(v))
    return out


def _stream(preset: str | None, faults: str, *, phased: bool, n: int, retunes=()):
    sc = load_scenario("normal").with_overrides({"rate_hz": 2000.0})
    veh = load_vehicle(sc.vehicle)
    st = Stepper(build_model(veh, sc), 1.0 / sc.rate_hz, lookahead=128, prefetch=phased)
    if phased:
        st.pace_phases(128, 128)
    ist = InstrumentedStepper(st, build_instruments(veh, sc, preset, extra_faults=faults),
                              annotate=prepare_chunks())
    obs, rd = ist.first()
    assert ist.annotation is None  # sample 0 is not from a chunk: the caller computes it
    ist.prime()
    out = []
    for k in range(1, n + 1):
        if k in retunes:
            ist.retune(st.model.retuned(damping_scale=0.5 + 0.1 * retunes.index(k)))
        obs, rd = ist.advance()
        out.append((obs, rd, ist.annotation))
        if phased:
            ist.work(lambda: 1e-9)
    st.close()
    return out


@pytest.mark.parametrize("phased", [True, False])
@pytest.mark.parametrize("preset,faults", [(None, ""), ("mems-typical", FAULTS)])
def test_prepared_samples_equal_the_per_sample_calls(preset, faults, phased):
    names = Observation.names()
    samples = _stream(preset, faults, phased=phased, n=400, retunes=(70, 71, 300))
    for k, (obs, rd, prep) in enumerate(samples, start=1):
        assert isinstance(prep, Prepared), f"sample {k}: nothing prepared"
        att = attitude_of(obs)
        assert _bits((prep.attitude.roll_rad, prep.attitude.pitch_rad, prep.attitude.yaw_rad,
                      prep.attitude.q)) == _bits((att.roll_rad, att.pitch_rad, att.yaw_rad,
                                                   att.q)), f"sample {k}: attitude"
        want = pack_sample(k, names, obs, rd, att, [], [])
        got = pack_sample(k, names, obs, rd, prep.attitude, [], [], head=prep.head)
        assert _bits(got[1:8]) == _bits(want[1:8]), f"sample {k}: recorder values"
        assert got == want


def test_observation_of_values_is_the_dataclass_constructor():
    """The real-time path's constructor gives what `Observation(*values)` gives: equal,
    same hash and repr, still frozen, and the length checked."""
    import dataclasses

    import numpy as np

    vals = [np.float64(i) * 0.37 - 2.0 for i in range(len(Observation.names()))]
    a, b = Observation(*vals), Observation.of_values(vals)
    assert a == b and hash(a) == hash(b) and repr(a) == repr(b)
    assert dataclasses.astuple(b) == tuple(vals)
    with pytest.raises(dataclasses.FrozenInstanceError):
        b.t_s = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        Observation.of_values(vals[:-1])

"""The recorder's JSON text: the fast templates write what json.dumps writes.

The reference is the standard library's `json.dumps` of the message as a dict (compact
separators for the sample channels, the default ones for /mavlink/frames, as the
recorder wrote them before the templates), so a template that drifts from plain JSON
text, or from the general path's text, fails here byte for byte.
"""

from __future__ import annotations

import base64
import json
import math

import numpy as np
import pytest

from sim.model import Observation
from telemetry.channels import Encoder, WallClock, frame_json
from telemetry.mavlink_frames import make_encoder, pack

NAMES = Observation.names()
CLOCK = WallClock(1_700_000_000_123_456_789, 1.0)


def _dump(o: dict) -> bytes:
    return json.dumps(o, separators=(",", ":")).encode()


def _item(rng: np.random.Generator, index: int, *, bad: float | None = None,
          spread: bool = False):
    """A random sample; `spread`: every value (not only /truth's) over 1e-12..1e12, so
    that each message's numbers meet repr's exponent notation (under 1e-4, from 1e16)."""
    scale = 10.0 ** rng.integers(-12, 12, size=len(NAMES))
    values = [float(v) for v in rng.standard_normal(len(NAMES)) * scale]
    values[NAMES.index("t_s")] = index * 1e-3
    k = 10.0 ** rng.integers(-12, 12, size=14) if spread else np.ones(14)
    g = tuple(float(v) for v in rng.standard_normal(3) * k[:3])
    a = tuple(float(v) for v in rng.standard_normal(3) * 9.8 * k[3:6])
    if bad is not None:
        g = (g[0], bad, g[2])
    euler = tuple(float(v) for v in rng.uniform(-3, 3, 3) * k[6:9])
    q = tuple(float(v) for v in rng.standard_normal(4) * k[9:13])
    return (index, tuple(values), g, a, float(rng.standard_normal() * k[13]), euler, q,
            (True,) * 7, [], [], None)


def _expected(item) -> dict[str, bytes]:
    _index, values, g, a, yaw, euler, q, _valid, _f, _l, _fl = item
    t = values[NAMES.index("t_s")]

    def num(v):
        return v if math.isfinite(v) else None

    ns = CLOCK.ns(t)
    out = {
        "/truth": _dump({n: num(v) for n, v in zip(NAMES, values, strict=True)}),
        "/imu/gyro": _dump({"t_s": t, "x_rad_s": num(g[0]), "y_rad_s": num(g[1]),
                            "z_rad_s": num(g[2]), "yaw_gyro_rad": num(yaw),
                            "valid": {"x": True, "y": True, "z": True, "yaw_gyro": True}}),
        "/imu/accel": _dump({"t_s": t, "x_m_s2": a[0], "y_m_s2": a[1], "z_m_s2": a[2],
                             "valid": {"x": True, "y": True, "z": True}}),
        "/attitude": _dump({"t_s": t, "roll_rad": euler[0], "pitch_rad": euler[1],
                            "yaw_rad": euler[2],
                            "q": {"w": q[0], "x": q[1], "y": q[2], "z": q[3]}}),
        "/tf": _dump({"timestamp": {"sec": ns // 10**9, "nsec": ns % 10**9},
                      "parent_frame_id": "flight_path", "child_frame_id": "rocket",
                      "translation": {"x": 0.0, "y": 0.0, "z": 0.0},
                      "rotation": {"x": q[1], "y": q[2], "z": q[3], "w": q[0]}, "t_s": t}),
    }
    return out


@pytest.mark.parametrize(("bad", "spread", "count"), [
    (None, False, 200), (math.nan, False, 200), (math.inf, False, 200),
    # The fast path's numbers come from orjson (telemetry.channels.float_reprs), whose
    # text differs from repr's under 1e-4: here every field goes there.
    (None, True, 500),
])
def test_sample_channels_are_json_dumps_text(bad, spread, count):
    rng = np.random.default_rng(29 if spread else 17)
    enc = Encoder(NAMES)
    for index in range(count):
        item = _item(rng, index, bad=bad, spread=spread)
        got = {topic: data for topic, _t, _seq, data in enc.encode(item, CLOCK)}
        assert got == _expected(item)


def test_numpy_scalar_values_are_written_as_json_numbers():
    # A value that is not a Python float (orjson refuses numpy scalars): the general
    # path's text, still json.dumps's of the float.
    rng = np.random.default_rng(31)
    item = _item(rng, 3)
    values = tuple(np.float64(v) if i == 1 else v for i, v in enumerate(item[1]))
    got = {topic: data for topic, _t, _seq, data in
           Encoder(NAMES).encode((item[0], values, *item[2:]), CLOCK)}
    assert got == _expected((item[0], tuple(float(v) for v in values), *item[2:]))


def test_frame_messages_are_json_dumps_text():
    mav = make_encoder(2, 7, 1)
    for k in range(300):
        t = k * 1e-3 + 1e-9 * k
        frame = pack(mav.attitude_encode(k, 0.1 * k, -0.2, 0.3, 1e-7 * k, 2.0, -3.0), mav)
        want = json.dumps({"t_s": t, "name": "ATTITUDE", "mavlink_version": 2,
                           "seq": frame[4], "sysid": 7, "compid": 1, "msgid": 30,
                           "data": base64.b64encode(frame).decode()}).encode()
        assert frame_json(t, frame, "ATTITUDE") == want
    # not a float time, or a name that JSON must escape: the general path, still JSON
    assert json.loads(frame_json(0, b"\xfd", 'A"B')) == {
        "t_s": 0, "name": 'A"B', "mavlink_version": 0, "seq": 0, "sysid": 0, "compid": 0,
        "msgid": -1, "data": base64.b64encode(b"\xfd").decode()}


def test_a_samples_frames_are_frame_json_text():
    """The encoder's own frame path (the header read in place, the time's repr kept while
    it repeats) writes what json.dumps writes, for MAVLink 2 and 1 frames, times that
    repeat, 0.0 and -0.0 (equal, with different reprs), and names JSON must escape."""
    mav2, mav1 = make_encoder(2, 7, 1), make_encoder(1, 9, 3)
    rng = np.random.default_rng(5)
    enc = Encoder(NAMES)
    frames = []
    for k in range(60):
        t = [0.0, -0.0, k * 1e-3, k * 1e-3, float(rng.standard_normal())][k % 5]
        mav = mav2 if k % 7 else mav1
        frame = pack(mav.attitude_encode(k, 0.1 * k, -0.2, 0.3, 1e-7 * k, 2.0, -3.0), mav)
        frames.append((t, frame, ["ATTITUDE", "HIGHRES_IMU", 'A"B', "é"][k % 4]))
    item = (None, None, None, None, None, None, None, None, frames, [], None)
    got = [(topic, t, data) for topic, t, _seq, data in enc.encode(item, CLOCK)]
    want = []
    for t, frame, name in frames:
        v2 = frame[0] == 0xFD
        header = ({"mavlink_version": 2, "seq": frame[4], "sysid": frame[5],
                   "compid": frame[6], "msgid": int.from_bytes(frame[7:10], "little")} if v2
                  else {"mavlink_version": 1, "seq": frame[2], "sysid": frame[3],
                        "compid": frame[4], "msgid": frame[5]})
        want.append(("/mavlink/frames", t, json.dumps(
            {"t_s": t, "name": name, **header,
             "data": base64.b64encode(frame).decode()}).encode()))
    assert got == want
    assert got[1][2].startswith(b'{"t_s": -0.0,')

"""Sensor faults: the spec parser, each kind in its window (and nothing outside it),
channels, units, overlaps, batching, the scenario field, and the run's instruments.

The reference is always the unfaulted run with the same seed: outside every window the
faulted readings must equal it exactly.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from burnout.cli import main
from sim.errors import InputError
from sim.instruments import ImuSample, InstrumentedStepper, Readings, build_instruments
from sim.integrate import Stepper
from sim.model import AttitudeModel, build_model
from sim.scenario import Scenario, load_scenario
from sim.sensor_faults import COLUMNS, SensorFault, SensorFaultInjector, parse_sensor_faults
from sim.units import G0_M_S2, RAD_PER_DEG
from sim.vehicle import Vehicle, load_vehicle
from telemetry.mavlink_streams import highres_imu_fields_updated

N = 600  # samples at 1 kHz: 0.6 s
IN = slice(200, 300)  # the samples of the window 0.2-0.3 (sample k is at k * 0.001 s)


def _matrix(out: list[tuple[object, ImuSample]]) -> tuple[np.ndarray, np.ndarray]:
    x = np.array([[*r.gyro_rad_s, *r.accel_m_s2, r.yaw_gyro_rad] for _, r in out])
    v = np.array([[*r.gyro_valid, *r.accel_valid, r.yaw_gyro_valid] for _, r in out])
    return x, v


@functools.cache
def _normal(seed: int) -> tuple[Scenario, Vehicle, AttitudeModel]:
    """Scenario 'normal' with `seed`, its vehicle and model. The model is a frozen value
    (the stepper keeps the state): built once per seed, as the beam's eigenproblem behind
    it is most of the cost of a 0.6 s run."""
    sc = load_scenario("normal").with_overrides({"seed": seed})
    veh = load_vehicle(sc.vehicle)
    return sc, veh, build_model(veh, sc)


def _run(spec: str = "", preset: str | None = "mems-typical", seed: int = 3, n: int = N,
         retune_at: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t (n,), readings (n, 7) in COLUMNS order, validity (n, 7)) of a run of 'normal'."""
    sc, veh, model = _normal(seed)
    st = Stepper(model, 1.0 / sc.rate_hz)
    inst = InstrumentedStepper(st, build_instruments(veh, sc, preset, extra_faults=spec))
    out = [inst.first()]
    for k in range(1, n):
        if k == retune_at:
            inst.retune(st.model.retuned(damping_scale=4.0))
        out.append(inst.advance())
    x, v = _matrix(out)
    return np.array([float(o.t_s) for o, _ in out]), x, v


@pytest.fixture(scope="module")
def ref() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return _run()


def _outside(mask_rows: slice | np.ndarray, n: int = N) -> np.ndarray:
    keep = np.ones(n, dtype=bool)
    keep[mask_rows] = False
    return keep


# ----------------------------------------------------------------------------- parser


def test_parser_reads_the_documented_example_in_si():
    faults = parse_sensor_faults(
        "gyro.z:stuck=0.1@2-4; accel:saturate=5g@0-;gyro:nan@5-5.1;"
        "gyro.x:bias=2deg/s@3-;yaw_gyro:dropout@6-7; yaw_gyro:bias=-1.5deg@1-2;", "--x")
    assert faults == (
        SensorFault("stuck", "gyro.z", 2.0, 4.0, 0.1),
        SensorFault("saturate", "accel", 0.0, None, 5 * G0_M_S2),
        SensorFault("nan", "gyro", 5.0, 5.1, None),
        SensorFault("bias", "gyro.x", 3.0, None, 2 * RAD_PER_DEG),
        SensorFault("dropout", "yaw_gyro", 6.0, 7.0, None),
        SensorFault("bias", "yaw_gyro", 1.0, 2.0, -1.5 * RAD_PER_DEG),
    )
    assert parse_sensor_faults("", "--x") == ()
    assert parse_sensor_faults(" ; \n ", "--x") == ()


@pytest.mark.parametrize(("text", "value"), [
    ("gyro:bias=0.5@0-", 0.5),
    ("gyro:bias=0.5rad/s@0-", 0.5),
    ("gyro:bias=90deg/s@0-", math.pi / 2),
    ("gyro:bias=90dps@0-", math.pi / 2),
    ("accel:bias=2g@0-", 2 * 9.80665),
    ("accel:bias=3m/s^2@0-", 3.0),
    ("accel:bias=3 m/s2@0-", 3.0),
    ("yaw_gyro:stuck=180deg@0-", math.pi),
    ("yaw_gyro:stuck=-1e-2rad@0-", -0.01),
])
def test_unit_suffixes_are_converted_once(text: str, value: float):
    (f,) = parse_sensor_faults(text, "--x")
    assert f.value == pytest.approx(value, rel=1e-15)


def test_describe_parses_back_to_the_same_fault():
    faults = parse_sensor_faults("gyro.x:bias=2deg/s@3-;accel:saturate=5g@0.25-1;"
                                 "gyro:stuck@1-2;yaw_gyro:nan@0-", "--x")
    again = parse_sensor_faults(";".join(f.describe() for f in faults), "--x")
    assert again == faults


@pytest.mark.parametrize(("item", "what"), [
    ("gyro.q:nan@1-2", "channel"),
    ("gyro:spin@1-2", "fault kind"),
    ("gyro:nan=3@1-2", "no value"),
    ("gyro:dropout=1@1-2", "no value"),
    ("gyro:bias@1-2", "a value"),
    ("accel:saturate@0-", "a value"),
    ("gyro:bias=2g@1-", "unit 'g'"),
    ("accel:bias=2deg/s@1-", "unit 'deg/s'"),
    ("gyro:bias=fast@1-", "number"),
    ("gyro:bias=1e999@1-", "finite"),
    ("gyro:saturate=-1@0-", "> 0"),
    ("gyro:saturate=0@0-", "> 0"),
    ("gyro:bias=2@4-3", "end time after"),
    ("gyro:bias=2@4-4", "end time after"),
    ("gyro:stuck@a-b", "time window"),
    ("gyro:stuck@-1-2", "time window"),
    ("gyro:stuck@2", "time window"),
    ("gyro:stuck", "CHANNEL:KIND"),
    ("stuck@1-2", "CHANNEL:KIND"),
])
def test_parser_errors_are_one_line_naming_origin_and_item(item: str, what: str):
    spec = f"gyro.x:bias=1@0-;{item};accel:nan@1-2"
    with pytest.raises(InputError) as exc:
        parse_sensor_faults(spec, "--sensor-faults")
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"--sensor-faults: item '{item}': expected ")
    assert what in msg
    assert "gyro.x:bias=1@0-" not in msg  # the good items are not blamed


def test_whitespace_and_newlines_are_ignored_even_in_the_error():
    assert parse_sensor_faults(" gyro.x : bias = 2 deg/s @ 3 - ;\n accel:nan@1-2",
                               "--x") == parse_sensor_faults("gyro.x:bias=2deg/s@3-;"
                                                             "accel:nan@1-2", "--x")
    with pytest.raises(InputError, match=r"^f: item 'gyro:bias@1-2': ") as exc:
        parse_sensor_faults("gyro : bias\n @ 1-2", "f")
    assert "\n" not in str(exc.value)


def test_sensor_fault_rejects_impossible_values_when_built_directly():
    with pytest.raises(ValueError):
        SensorFault("stuck", "gyro.w", 0.0)
    with pytest.raises(ValueError):
        SensorFault("bias", "gyro", 0.0)  # a bias needs a value
    with pytest.raises(ValueError):
        SensorFault("nan", "gyro", 1.0, 1.0)  # empty window
    with pytest.raises(ValueError):
        SensorFault("saturate", "gyro", 0.0, None, -2.0)


# ----------------------------------------------------------------------------- scenario


def test_scenario_field_is_validated_with_the_file_and_field_named(tmp_path):
    bad = tmp_path / "faulty.toml"
    bad.write_text('format = "burnout-scenario/1"\n'
                   'sensor_faults = "gyro.x:bias=2deg/s@3-;gyro.z:stuck=0.1@4-2"\n')
    with pytest.raises(InputError) as exc:
        load_scenario(bad)
    msg = str(exc.value)
    assert "\n" not in msg
    assert str(bad) in msg
    assert "field 'sensor_faults'" in msg
    assert "item 'gyro.z:stuck=0.1@4-2'" in msg
    good = tmp_path / "good.toml"
    good.write_text('format = "burnout-scenario/1"\nsensor_faults = "gyro.z:stuck=0.1@2-4"\n')
    assert load_scenario(good).sensor_faults == "gyro.z:stuck=0.1@2-4"


def test_scenario_override_names_the_argument_and_the_cli_the_flag(capsys):
    """The library names its argument ("overrides") and the field; the command line maps
    the argument to its flag: still one line naming --set, the field and the item."""
    with pytest.raises(InputError) as exc:
        Scenario().with_overrides({"sensor_faults": "gyro:x@1-"})
    assert (exc.value.origin, exc.value.field) == ("overrides", "sensor_faults")
    assert str(exc.value).startswith("overrides: field 'sensor_faults': item 'gyro:x@1-': ")
    assert "--" not in str(exc.value)
    assert main(["simulate", "--duration", "0.01", "--set", "sensor_faults=gyro:x@1-"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert err.startswith("burnout: error: --set: field 'sensor_faults': item 'gyro:x@1-': ")
    assert Scenario().sensor_faults == ""
    assert load_scenario("normal").sensor_faults == ""


@pytest.mark.slow
def test_extra_faults_name_their_argument_and_the_cli_the_flag(tmp_path, capsys):
    sc, veh = load_scenario("normal"), load_vehicle("nitehawk9")
    with pytest.raises(InputError) as exc:
        build_instruments(veh, sc, None, extra_faults="gyro.q:nan@1-2")
    assert exc.value.origin == "extra_faults"
    assert str(exc.value).startswith("extra_faults: item 'gyro.q:nan@1-2': expected a channel")
    assert main(["run", "--speed", "max", "--duration", "0.01", "--no-mavlink", "--no-mcap",
                 "--sensor-faults", "gyro.q:nan@1-2"]) == 2
    assert capsys.readouterr().err.startswith(
        "burnout: error: --sensor-faults: item 'gyro.q:nan@1-2': expected a channel")


# ----------------------------------------------------------------------------- each kind


@pytest.mark.slow
def test_no_faults_is_exactly_todays_instruments(ref):
    t, x, v = ref
    sc = load_scenario("normal")
    veh = load_vehicle(sc.vehicle)
    assert build_instruments(veh, sc, "mems-typical").faults == ()
    assert v.all()
    assert t[200] == pytest.approx(0.2) and t[300] == pytest.approx(0.3)
    assert not np.array_equal(_run(seed=4)[1], x)  # the reference is seeded, not constant


@pytest.mark.parametrize("preset", ["mems-typical", None])
@pytest.mark.slow
def test_each_kind_in_its_window_and_not_outside(ref, preset):
    _, x0, _ = ref if preset == "mems-typical" else _run(preset=None)
    out = _outside(IN)
    cases = {
        "gyro.y:stuck=0.25@0.2-0.3": lambda x, v: (x[IN, 1] == 0.25).all(),
        "gyro.y:stuck@0.2-0.3": lambda x, v: (x[IN, 1] == x0[199, 1]).all(),
        "gyro.y:bias=0.125@0.2-0.3": lambda x, v: np.array_equal(x[IN, 1], x0[IN, 1] + 0.125),
        "gyro.y:saturate=0.3@0.2-0.3": lambda x, v: np.array_equal(
            x[IN, 1], np.clip(x0[IN, 1], -0.3, 0.3)),
        "gyro.y:nan@0.2-0.3": lambda x, v: np.isnan(x[IN, 1]).all() and v.all(),
        "gyro.y:dropout@0.2-0.3": lambda x, v: (np.isnan(x[IN, 1]).all()
                                                and not v[IN, 1].any()),
    }
    for spec, check in cases.items():
        _, x, v = _run(spec, preset=preset)
        assert check(x, v), spec
        np.testing.assert_array_equal(x[out], x0[out], err_msg=spec)  # exact, outside
        others = [c for c in range(7) if c != 1]
        np.testing.assert_array_equal(x[:, others], x0[:, others], err_msg=spec)
        assert v[:, others].all() and v[out].all(), spec


@pytest.mark.slow
def test_saturation_clips_something_in_this_window(ref):
    # Guard for the test above: the clip at 0.3 rad/s is not a no-op on this run.
    _, x0, _ = ref
    assert np.abs(x0[IN, 1]).max() > 0.3


@pytest.mark.slow
def test_channel_selection(ref):
    _, x0, _ = ref
    for channel, cols in [("gyro", (0, 1, 2)), ("gyro.x", (0,)), ("gyro.z", (2,)),
                          ("accel", (3, 4, 5)), ("accel.y", (4,)), ("accel.z", (5,)),
                          ("yaw_gyro", (6,))]:
        _, x, v = _run(f"{channel}:dropout@0.2-0.3")
        assert tuple(np.flatnonzero(~v[250])) == cols, channel
        assert COLUMNS[cols[0]].startswith(channel)
        assert np.isnan(x[IN][:, list(cols)]).all()
        rest = [c for c in range(7) if c not in cols]
        np.testing.assert_array_equal(x[:, rest], x0[:, rest])


@pytest.mark.slow
def test_gyro_faults_leave_the_yaw_gyro_trace_alone(ref):
    _, x0, _ = ref
    _, x, _ = _run("gyro:bias=1@0.1-")
    np.testing.assert_array_equal(x[:, 6], x0[:, 6])


@pytest.mark.slow
def test_open_ended_window_runs_to_the_end(ref):
    _, x0, _ = ref
    _, x, _ = _run("accel.x:bias=-2g@0.4-")
    np.testing.assert_array_equal(x[400:, 3], x0[400:, 3] - 2 * G0_M_S2)
    np.testing.assert_array_equal(x[:400], x0[:400])


@pytest.mark.slow
def test_units_reach_the_readings(ref):
    _, x0, _ = ref
    _, x, _ = _run("gyro.z:bias=10deg/s@0.2-0.3;yaw_gyro:stuck=2deg@0.2-0.3")
    np.testing.assert_allclose(x[IN, 2] - x0[IN, 2], math.radians(10), rtol=1e-12)
    assert (x[IN, 6] == math.radians(2)).all()


@pytest.mark.slow
def test_stuck_from_the_first_sample_holds_the_first_reading(ref):
    _, x0, _ = ref
    _, x, _ = _run("accel:stuck@0-0.1")
    assert (x[:100, 3:6] == x0[0, 3:6]).all()
    np.testing.assert_array_equal(x[100:], x0[100:])


# ----------------------------------------------------------------------------- overlaps


def _apply(spec: str, t: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return SensorFaultInjector(parse_sensor_faults(spec, "test")).apply_columns(t, x)


def test_overlap_order_is_fixed_not_spec_order():
    t = np.arange(10) * 0.1
    x = np.tile(np.arange(7, dtype=float) / 10, (10, 1))  # gyro.x reads 0 throughout
    # bias then saturate (the limit clips the biased value), then stuck, nan, dropout
    specs = ["gyro.x:bias=10@0.2-0.8", "gyro.x:saturate=5@0.4-", "gyro.x:stuck=-1@0.5-0.6",
             "gyro.x:nan@0.6-0.7", "gyro.x:dropout@0.65-0.75"]
    want = [0, 0, 10, 10, 5, -1, np.nan, np.nan, 0, 0]
    valid = [True] * 7 + [False, True, True]  # dropout covers 0.7 only (0.6: nan, valid)
    for order in (specs, specs[::-1], specs[2:] + specs[:2]):
        y, v = _apply(";".join(order), t, x)
        np.testing.assert_array_equal(y[:, 0], want, err_msg=str(order))
        np.testing.assert_array_equal(v[:, 0], valid)
        np.testing.assert_array_equal(y[:, 1:], x[:, 1:])


def test_same_kind_overlaps():
    t = np.arange(6) * 1.0
    x = np.zeros((6, 7))
    y, _ = _apply("gyro.x:bias=1@1-4;gyro.x:bias=2@2-", t, x)
    np.testing.assert_array_equal(y[:, 0], [0, 1, 3, 3, 2, 2])  # biases add
    y, _ = _apply("gyro.x:bias=9@0-;gyro.x:saturate=5@1-;gyro.x:saturate=2@3-4", t, x)
    np.testing.assert_array_equal(y[:, 0], [9, 5, 5, 2, 5, 5])  # the tightest limit wins
    y, _ = _apply("gyro.x:stuck=1@0-4;gyro.x:stuck=2@2-", t, x)
    np.testing.assert_array_equal(y[:, 0], [1, 1, 2, 2, 2, 2])  # the one listed last
    y, _ = _apply("gyro.x:stuck=2@2-;gyro.x:stuck=1@0-4", t, x)
    np.testing.assert_array_equal(y[:, 0], [1, 1, 1, 1, 2, 2])


def test_stuck_holds_the_reading_before_its_window_bias_included():
    t = np.arange(8) * 1.0
    x = np.zeros((8, 7))
    x[:, 0] = np.arange(8) * 10.0
    y, _ = _apply("gyro.x:bias=1@2-;gyro.x:stuck@4-6;gyro.x:nan@3-4", t, x)
    # sample 3 is NaN (after stuck in the chain), but the held value is the biased
    # sensor reading there, 30 + 1
    np.testing.assert_array_equal(y[:, 0], [0, 10, 21, np.nan, 31, 31, 61, 71])


def test_window_edges_follow_sample_times():
    t = np.arange(6000) * 0.001  # as the Stepper computes them: k * dt
    f = parse_sensor_faults("gyro:nan@5-5.1", "test")[0]
    idx = np.flatnonzero(f.active(t))
    assert (idx[0], idx[-1], len(idx)) == (5000, 5099, 100)
    assert [f.touches(float(t[k])) for k in (4999, 5000, 5099, 5100)] == [False, True, True,
                                                                         False]
    # At 3 kHz sample 51 is at 51 * (1 / 3000) = 0.016999999999999998 s: it is the
    # sample at 0.017 s, so a window from 0.017 s starts there (and one ending there, not).
    t3 = np.arange(100) * (1.0 / 3000.0)
    assert t3[51] < 0.017
    (g,) = parse_sensor_faults("gyro:nan@0.017-0.021", "test")
    assert np.flatnonzero(g.active(t3)).tolist() == list(range(51, 63))
    assert g.touches(float(t3[51])) and not g.touches(float(t3[63]))


# ----------------------------------------------------------------------------- batching


SPEC = ("gyro.x:stuck@0.031-0.070;gyro.y:bias=0.5@0.010-;accel:saturate=0.2@0.05-0.09;"
        "accel.z:dropout@0.063-0.064;yaw_gyro:nan@0.095-;gyro.z:stuck@0-0.02;"
        "gyro:stuck@0.0635-0.0655;gyro.y:stuck@0.064-0.07")


def test_batches_of_32_and_one_at_a_time_equal_the_whole():
    rng = np.random.default_rng(5)
    n = 120
    t = np.arange(n) * 0.001
    x = rng.normal(size=(n, 7))
    faults = parse_sensor_faults(SPEC, "test")
    whole = SensorFaultInjector(faults).apply_columns(t, x)
    for size in (1, 7, 32):
        inj = SensorFaultInjector(faults)
        parts = [inj.apply_columns(t[a:a + size], x[a:a + size]) for a in range(0, n, size)]
        np.testing.assert_array_equal(np.vstack([p[0] for p in parts]), whole[0])
        np.testing.assert_array_equal(np.vstack([p[1] for p in parts]), whole[1])
    assert not np.array_equal(whole[0], x)  # the faults did something
    # a hold across batch boundaries, except where the later-listed gyro:stuck sets it
    assert (whole[0][31:64, 0] == x[30, 0]).all() and (whole[0][66:70, 0] == x[30, 0]).all()
    assert (whole[0][64:66, 0] == x[63, 0]).all()
    assert not whole[1][63, 5] and whole[1][62, 5] and whole[1][64, 5]


@pytest.mark.slow
def test_the_runs_faults_equal_the_batch_function_on_the_reference(ref):
    t, x0, _ = ref
    spec = ("gyro.x:stuck@0.31-0.45;gyro.y:bias=0.5@0.1-;accel:saturate=0.2@0.25-0.5;"
            "accel.z:dropout@0.33-0.34;yaw_gyro:nan@0.55-;gyro.z:stuck@0-0.2;"
            "gyro:stuck@0.335-0.355;gyro.y:stuck@0.34-0.37")
    _, x, v = _run(spec)
    y, w = _apply(spec, t, x0)
    np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(v, w)
    assert not v.all()


@pytest.mark.slow
def test_retune_with_faults():
    base_t, base, _ = _run("", preset=None, n=300, retune_at=150)
    _, x, v = _run("gyro:stuck@0.14-0.2;accel.y:bias=1@0.1-", preset=None, n=300,
                   retune_at=150)
    y, w = _apply("gyro:stuck@0.14-0.2;accel.y:bias=1@0.1-", base_t, base)
    np.testing.assert_array_equal(x, y)
    np.testing.assert_array_equal(v, w)
    _, x_untuned, _ = _run("gyro:stuck@0.14-0.2;accel.y:bias=1@0.1-", preset=None, n=300)
    np.testing.assert_array_equal(x[:150], x_untuned[:150])
    assert not np.array_equal(x[250:, 3:], x_untuned[250:, 3:])  # the retune took effect


# ----------------------------------------------------------------------------- readings


def test_sample_validity_defaults_and_highres_bits():
    r = ImuSample((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)
    assert r.all_valid and highres_imu_fields_updated(r) == 0x3F
    r = ImuSample((0.0, math.nan, 0.0), (math.nan, 0.0, 0.0), 0.0, (True, False, True),
                  (False, True, True), True)
    assert not r.all_valid
    assert highres_imu_fields_updated(r) == 0x3F & ~(1 << 4) & ~(1 << 0)
    r = ImuSample((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), math.nan, yaw_gyro_valid=False)
    assert not r.all_valid and highres_imu_fields_updated(r) == 0x3F


def test_readings_rows_carry_the_mask_in_column_order():
    """One Readings type: the (n, 7) matrix and mask in COLUMNS order, the CSV column
    names, and the per-sample view the run loop hands out, all from the same arrays."""
    t = np.array([0.0, 0.001])
    x = np.arange(14, dtype=float).reshape(2, 7)
    valid = np.ones((2, 7), dtype=bool)
    valid[1, COLUMNS.index("accel.y")] = False
    valid[0, COLUMNS.index("yaw_gyro")] = False
    r = Readings.from_matrix(t, x, valid)
    np.testing.assert_array_equal(r.matrix(), x)
    assert list(r.columns()) == ["gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s", "accel_x_m_s2",
                                 "accel_y_m_s2", "accel_z_m_s2", "yaw_gyro_rad"]
    assert r.columns()["accel_y_m_s2"].tolist() == [4.0, 11.0]
    s0, s1 = r.samples()
    assert (s0.gyro_rad_s, s0.accel_m_s2, s0.yaw_gyro_rad) == ((0.0, 1.0, 2.0), (3.0, 4.0, 5.0),
                                                               6.0)
    assert s0.yaw_gyro_valid is False and all(s0.accel_valid) and not s0.all_valid
    assert s1.accel_valid == (True, False, True) and s1.yaw_gyro_valid

"""Fuzzing every file reader with mutated files: a result or an InputError, nothing else.

For each format a small valid file is written by the format's own tools (the writers
of tests/helpers/replay_files.py: pymavlink's encoder, mcap's Writer, the ULog and DataFlash
specs byte by byte; CSV as text), then mutated many times: cut at a random offset,
bits flipped, bytes inserted, deleted or overwritten, a span duplicated elsewhere, and
4- or 8-byte runs set to huge values (length fields that lie). Every reader of that
format reads every mutant. It must return, or raise sim.errors.InputError: no
IndexError, struct.error, UnicodeDecodeError, MemoryError, KeyError... escaping; within
a hang guard; with its traced memory peak bounded (a lying length must not become an
allocation). Seeded (numpy Generator): a failure names the mutant's seed, index and the
file is kept in tmp_path.

Then hand-made cases the random mutations are unlikely to hit (a CSV field past the
csv module's limit, a zstd chunk claiming gigabytes, JSON nested past the stack,
integers past float range, format definitions missing the fields read).
"""

from __future__ import annotations

import base64
import json
import struct
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from helpers.replay_files import (
    CATS_ABSENT,
    CATS_LOG,
    write_dataflash,
    write_mcap,
    write_tlog,
    write_ulog,
)

from replay.common import warnings_of
from replay.csv_reader import read_altus, read_cats, read_generic, sniff
from replay.load import load_recording
from replay.mavlink_reader import read_dataflash, read_tlog
from replay.mcap_reader import read_mcap
from replay.ulog_reader import read_ulog
from sim.errors import InputError
from telemetry.mcap_reader import read_messages, recover
from telemetry.playback import frames_from_mcap, frames_from_tlog, load_frames

HANG_GUARD_S = 20.0  # per read of a file of a few kB: a hang guard, not a benchmark
MEMORY_SLACK_BYTES = 32 * 2**20  # plus 100x the file: a lying length asks for GBs

Reader = Callable[[Path], object]


def _signal(n: int = 60) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(n) * 0.01
    return t, np.column_stack([np.sin(7 * t), np.cos(5 * t), 0.1 * t])


def _csv_generic(p: Path) -> None:
    t, g = _signal()
    p.write_text("t_s,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,accel_x_m_s2\n"
                 + "".join(f"{a:.3f},{b:.6f},{c:.6f},{d:.6f},9.8\n" for a, (b, c, d) in zip(
                     t, g, strict=True)))


def _csv_cats(p: Path) -> None:
    t, g = _signal()
    p.write_text("ts,id,Ax,Ay,Az,Gx,Gy,Gz\n" + "".join(
        f"{a:.3f},IMU{i % 2},0.1,-9.8,0.2,{b * 57.3:.4f},{c * 57.3:.4f},{d * 57.3:.4f}\n"
        for i, (a, (b, c, d)) in enumerate(zip(t, g, strict=True))))


def _csv_altus(p: Path) -> None:
    t, g = _signal(40)
    rows = "".join(f"1,2,3,N0CALL,{a:.3f},{3 + (i > 20)},{'boost' if i <= 20 else 'coast'},"
                   f"50,0,0,50,{b * 57.3:.3f},{c * 57.3:.3f},{d * 57.3:.3f}\n"
                   for i, (a, (b, c, d)) in enumerate(zip(t, g, strict=True)))
    p.write_text("#version,serial,flight,call,time,state,state_name,acceleration,accel_x,"
                 "accel_y,accel_z,gyro_roll,gyro_pitch,gyro_yaw\n" + rows)


def _mcap_zstd(p: Path) -> None:
    """burnout's own layout: zstd chunks, /imu/gyro and /mavlink/frames (base64)."""
    from mcap.writer import CompressionType, Writer
    from pymavlink.dialects.v20 import common as m2

    t, g = _signal(80)
    enc = m2.MAVLink(None, srcSystem=1, srcComponent=1)
    with open(p, "wb") as fh:
        w = Writer(fh, chunk_size=1024, compression=CompressionType.ZSTD)
        w.start(profile="", library="fuzz")
        sid = w.register_schema("s", "jsonschema", b'{"type": "object"}')
        cg = w.register_channel("/imu/gyro", "json", sid)
        cf = w.register_channel("/mavlink/frames", "json", sid)
        w.add_metadata("run", {"rate_hz": "100"})
        for i, (tt, gg) in enumerate(zip(t, g, strict=True)):
            ns = round(tt * 1e9)
            w.add_message(cg, ns, json.dumps({"t_s": tt, "x_rad_s": gg[0], "y_rad_s": gg[1],
                                              "z_rad_s": gg[2]}).encode(), ns, i)
            frame = enc.attitude_encode(i, 0, 0, 0, *gg).pack(enc)
            w.add_message(cf, ns, json.dumps({"t_s": tt, "data": base64.b64encode(
                frame).decode()}).encode(), ns, i)
        w.finish()


def _with(fn: Callable[..., object], **kw: object) -> Callable[[Path], None]:
    def make(p: Path) -> None:
        t, g = _signal()
        fn(p, t, g, **kw)
    return make


def _recover(p: Path) -> object:
    return recover(p, p.with_name(p.stem + ".recovered.mcap"))


# format -> (file suffix, seed writers, readers, mutants per seed)
FORMATS: dict[str, tuple[str, list[Callable[[Path], None]], dict[str, Reader], int]] = {
    "csv": (".csv", [_csv_generic], {"read_generic": read_generic, "sniff": sniff,
                                     "load_recording": load_recording}, 400),
    "cats": (".csv", [_csv_cats], {"read_cats": read_cats,
                                   "load_recording": lambda p: load_recording(p, "cats")}, 400),
    "altus": (".csv", [_csv_altus], {"read_altus": read_altus}, 300),
    "tlog": (".tlog", [_with(write_tlog), _with(write_tlog, kind="SCALED_IMU", v1=True)],
             {"read_tlog": read_tlog, "frames_from_tlog": frames_from_tlog,
              "load_frames": load_frames}, 150),
    "mcap": (".mcap", [_with(write_mcap, chunk_size=512), _mcap_zstd],
             {"read_mcap": read_mcap, "read_messages": read_messages, "recover": _recover,
              "frames_from_mcap": frames_from_mcap,
              "load_recording": lambda p: load_recording(p, "mcap")}, 150),
    "ulog": (".ulg", [_with(write_ulog), _with(write_ulog, topic="sensor_gyro")],
             {"read_ulog": read_ulog}, 250),
    "dataflash": (".bin", [_with(write_dataflash)], {"read_dataflash": read_dataflash}, 150),
}


def mutate(rng: np.random.Generator, data: bytes) -> bytes:
    """1-3 random edits of the kinds a damaged disk, a cut download or a hostile file
    gives."""
    b = bytearray(data)
    for _ in range(int(rng.integers(1, 4))):
        n = len(b)
        if n == 0:
            b += rng.bytes(8)
            continue
        i = int(rng.integers(0, n))
        op = int(rng.integers(0, 7))
        if op == 0:  # cut short
            del b[i:]
        elif op == 1:  # bit flips
            for _ in range(int(rng.integers(1, 9))):
                j = int(rng.integers(0, n))
                b[j] ^= 1 << int(rng.integers(0, 8))
        elif op == 2:  # bytes inserted
            b[i:i] = rng.bytes(int(rng.integers(1, 32)))
        elif op == 3:  # bytes deleted
            del b[i:i + int(rng.integers(1, 64))]
        elif op == 4:  # a length field that lies: all ones, int max, or zero
            k = (4, 8)[int(rng.integers(0, 2))]
            b[i:i + k] = (b"\xff" * k, b"\xff" * (k - 1) + b"\x7f", b"\x00" * k,
                          struct.pack("<I", 0x40000000).ljust(k, b"\x00"))[int(rng.integers(0, 4))]
        elif op == 5:  # a span duplicated elsewhere (records out of place)
            j = int(rng.integers(0, n))
            b[i:i] = b[j:j + int(rng.integers(1, 200))]
        else:  # one byte overwritten
            b[i] = int(rng.integers(0, 256))
    return bytes(b)


def read_once(reader: Reader, path: Path) -> tuple[str, float, int]:
    """('ok' | 'InputError', seconds, traced peak bytes above the start) of one read;
    any other exception propagates (the test's failure)."""
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    t0 = time.monotonic()
    try:
        reader(path)
        outcome = "ok"
    except InputError as exc:
        assert "\n" not in str(exc), f"InputError over several lines: {exc!r}"
        outcome = "InputError"
    return outcome, time.monotonic() - t0, tracemalloc.get_traced_memory()[1] - base


@pytest.fixture
def traced():
    tracemalloc.start()
    yield
    tracemalloc.stop()


@pytest.mark.filterwarnings("ignore::UserWarning", "ignore::RuntimeWarning")
@pytest.mark.parametrize("fmt", list(FORMATS))
@pytest.mark.slow
def test_mutated_files(fmt, tmp_path, traced):
    suffix, writers, readers, n_mutants = FORMATS[fmt]
    outcomes: dict[str, dict[str, int]] = {name: {"ok": 0, "InputError": 0} for name in readers}
    seeds_read = dict.fromkeys(readers, 0)
    for k, write in enumerate(writers):
        seed_path = tmp_path / f"seed{k}{suffix}"
        write(seed_path)
        seed = seed_path.read_bytes()
        for name, reader in readers.items():  # the valid file reads (the oracle works)
            if read_once(reader, seed_path)[0] == "ok":
                seeds_read[name] += 1
        rng = np.random.default_rng([2026, k, len(fmt)])
        for i in range(n_mutants):
            data = mutate(rng, seed)
            path = tmp_path / f"mutant{suffix}"
            path.write_bytes(data)
            for name, reader in readers.items():
                try:
                    outcome, dt, peak = read_once(reader, path)
                except Exception as exc:
                    keep = tmp_path / f"crash-{name}-{k}-{i}{suffix}"
                    keep.write_bytes(data)
                    raise AssertionError(f"{name} on mutant {i} of seed {k} ({keep}): "
                                         f"{type(exc).__name__}: {exc}") from exc
                assert dt < HANG_GUARD_S, f"{name} took {dt:.1f} s on mutant {i} of seed {k}"
                limit = MEMORY_SLACK_BYTES + 100 * len(data)
                assert peak < limit, (f"{name} peaked at {peak / 2**20:.0f} MiB on mutant {i} "
                                      f"of seed {k} ({len(data)} bytes)")
                outcomes[name][outcome] += 1
    # Every reader reads some seed (frames_from_mcap needs the /mavlink/frames one).
    assert all(seeds_read.values()), seeds_read
    total = sum(n for o in outcomes.values() for n in o.values())
    assert total == sum(len(readers) * n_mutants for _ in writers)
    # Both outcomes occur for the readers that parse records: the mutations were neither
    # all harmless nor all fatal (else the fuzz would test little).
    for name, o in outcomes.items():
        if name not in ("sniff", "recover"):  # recover copies what it can, by design
            assert o["InputError"] > 0, (name, o)
        if name not in ("sniff", "load_frames", "frames_from_tlog"):
            assert o["ok"] > 0, (name, o)


@pytest.mark.filterwarnings("ignore::UserWarning", "ignore::RuntimeWarning")
@pytest.mark.slow
def test_mutated_real_flight_log(tmp_path, traced):
    """The head of the real CATS log (read where it lies; copies only in tmp_path)."""
    if not CATS_LOG.is_file():
        pytest.skip(CATS_ABSENT)
    with open(CATS_LOG, "rb") as fh:
        head = fh.read(64 * 1024)
    head = head[: head.rfind(b"\n") + 1]
    rng = np.random.default_rng(31)
    for i in range(150):
        path = tmp_path / "cats_mutant.csv"
        path.write_bytes(mutate(rng, head))
        _outcome, dt, peak = read_once(read_cats, path)
        assert dt < HANG_GUARD_S and peak < MEMORY_SLACK_BYTES + 100 * len(head), i
    assert read_once(read_cats, CATS_LOG)[0] == "ok"


# ----- hand-made cases ------------------------------------------------------------------


def _input_error(reader: Reader, path: Path, match: str = "") -> str:
    with pytest.raises(InputError, match=match) as info:
        reader(path)
    msg = str(info.value)
    assert str(path) in msg and "\n" not in msg, msg
    return msg


def test_csv_field_past_the_csv_limit(tmp_path):
    """Found by review: an unclosed quote makes one field of the rest of the file; past
    131072 characters the csv module raised _csv.Error (not InputError)."""
    p = tmp_path / "quote.csv"
    p.write_text('t_s,gyro_x_rad_s\n0,1\n"' + "x" * 200_000 + "\n1,2\n")
    assert "line" in _input_error(read_generic, p, "field larger")
    h = tmp_path / "quote_header.csv"
    h.write_text('"' + "x" * 200_000 + "\n")
    for reader in (read_generic, read_cats, read_altus, sniff, load_recording):
        _input_error(reader, h, "line 1")


def test_csv_nul_bytes_and_bom(tmp_path):
    p = tmp_path / "nul.csv"
    p.write_bytes(b"\xef\xbb\xbft_s,gyro_x_rad_s\n0,1\x00\n1,2\n\x00\x00\n")
    # The BOM is not part of the first column's name; a NUL byte spoils its row only.
    tr = read_generic(p)
    assert list(tr.t_s) == [1.0]
    assert list(tr.channels["gyro_x_rad_s"]) == [2.0]
    assert any("unreadable rows" in w for w in warnings_of(tr))


def _zstd_chunk_mcap(path: Path, claimed: int | None = None) -> None:
    """A valid MCAP except that its chunk's zstd frame does not state its content size,
    and the chunk header claims `claimed` bytes uncompressed (default: the truth)."""
    import zstandard
    from mcap.writer import CompressionType, Writer

    plain = path.with_suffix(".plain.mcap")
    with open(plain, "wb") as fh:
        w = Writer(fh, chunk_size=1 << 20, compression=CompressionType.NONE)
        w.start(profile="", library="fuzz")
        sid = w.register_schema("s", "jsonschema", b"{}")
        ch = w.register_channel("/imu/gyro", "json", sid)
        for i in range(20):
            w.add_message(ch, i, json.dumps({"t_s": i * 0.01, "x_rad_s": 1.0}).encode(), i, i)
        w.finish()
    data = plain.read_bytes()
    at = 8  # after the magic: records are opcode (1 byte), length (8), body
    while data[at] != 0x06:  # the chunk record
        at += 9 + struct.unpack_from("<Q", data, at + 1)[0]
    (length,) = struct.unpack_from("<Q", data, at + 1)
    body = data[at + 9: at + 9 + length]
    start, end, _size, _crc, comp_len = struct.unpack_from("<QQQII", body, 0)
    assert comp_len == 0  # written uncompressed above
    (rec_len,) = struct.unpack_from("<Q", body, 32)
    records = body[40: 40 + rec_len]
    packed = zstandard.ZstdCompressor(write_content_size=False).compress(records)
    size = len(records) if claimed is None else claimed
    new_body = (struct.pack("<QQQI", start, end, size, 0) + struct.pack("<I", 4) + b"zstd"
                + struct.pack("<Q", len(packed)) + packed)
    path.write_bytes(data[:at] + b"\x06" + struct.pack("<Q", len(new_body)) + new_body
                     + data[at + 9 + length:])


def test_mcap_chunk_claiming_gigabytes(tmp_path, traced):
    """Found by review of the mcap reader: zstd allocates a chunk's claimed size when the
    frame states none. read_mcap refuses a claim far beyond the compressed size."""
    honest = tmp_path / "honest.mcap"
    _zstd_chunk_mcap(honest)
    assert len(read_mcap(honest)["/imu/gyro"].t_s) == 20  # the control: it reads
    bomb = tmp_path / "bomb.mcap"
    _zstd_chunk_mcap(bomb, 3 * 2**30)
    outcome, _dt, peak = read_once(read_mcap, bomb)
    assert outcome == "InputError" and peak < MEMORY_SLACK_BYTES, (outcome, peak)


def test_mcap_json_edge_cases(tmp_path):
    """JSON nested past Python's stack, integers past float range, non-objects: skipped
    and counted, the rest of the topic read."""
    from mcap.writer import CompressionType, Writer

    p = tmp_path / "json.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh, compression=CompressionType.NONE)
        w.start(profile="", library="fuzz")
        sid = w.register_schema("s", "jsonschema", b"{}")
        ch = w.register_channel("/x", "json", sid)
        bodies = [b'{"t_s": 0.0, "v": 1}', b"[" * 100_000 + b"]" * 100_000,
                  b'{"a":' * 5000 + b"1" + b"}" * 5000, b'{"t_s": 0.02, "v": 1' + b"0" * 400
                  + b"}", b"[1, 2]", b'"text"', b"\xff\xfe", b'{"t_s": 0.03, "v": 3}']
        for i, body in enumerate(bodies):
            w.add_message(ch, i, body, i, i)
        w.finish()
    tr = read_mcap(p)["/x"]
    assert list(tr.t_s) == [0.0, 0.02, 0.03]
    assert tr.channels["v"][1] == float("inf")


def test_read_messages_on_a_damaged_file_is_an_input_error(tmp_path):
    """Found by the fuzz: read_messages let EndOfFile, RecordLengthLimitExceeded,
    struct.error, KeyError, JSONDecodeError and MemoryError (a 2^62 length) escape."""
    p = tmp_path / "r.mcap"
    t, g = _signal()
    write_mcap(p, t, g, chunk_size=512)
    data = p.read_bytes()
    p.write_bytes(data[:200])  # cut short: no footer, the records read as a stream
    _input_error(read_messages, p, "not a readable MCAP")
    # The footer's summary offset set to 2^64-1 (an OverflowError in a seeking reader):
    # read_messages reads the records as a stream and never follows it, so every message
    # (all intact) comes back.
    p.write_bytes(data)
    whole = read_messages(p)
    p.write_bytes(data[:-28] + b"\xff" * 8 + data[-20:])
    assert read_messages(p) == whole
    for cut in range(8, len(data), 97):  # and a cut anywhere
        p.write_bytes(data[:cut])
        _input_error(read_messages, p, "not a readable MCAP")


def test_dataflash_format_without_the_fields_read(tmp_path):
    """Found by the fuzz: an IMU FMT record whose column names were damaged made
    pymavlink raise AttributeError (GyrX, TimeUS...) out of read_dataflash."""
    p = tmp_path / "f.bin"
    t, g = _signal()
    write_dataflash(p, t, g)
    data = p.read_bytes().replace(b"TimeUS,I,GyrX", b"TimeUS,I,GyrQ")
    p.write_bytes(data)
    _input_error(read_dataflash, p, "no field 'GyrX'")


def test_ulog_format_without_timestamp(tmp_path):
    """Found by the fuzz: a damaged format definition renamed `timestamp`; KeyError."""
    p = tmp_path / "u.ulg"
    t, g = _signal()
    write_ulog(p, t, g, topic="sensor_gyro")
    p.write_bytes(p.read_bytes().replace(b"uint64_t timestamp;", b"uint64_t timestamq;"))
    _input_error(read_ulog, p, "timestamp")

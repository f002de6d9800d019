"""telemetry.mcap_writer against its reference, the `mcap` library's own Writer: the same
calls give the same file byte for byte (chunks, message indexes, summary, footer, CRCs),
and the `mcap` reader (CRCs checked) reads back every message as written."""

from __future__ import annotations

import io

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from telemetry.mcap_writer import McapWriter


def _calls(seed: int, n: int) -> list[tuple]:
    """A recording's calls: schemas and channels, metadata between messages, messages of
    random sizes on random channels (some never used), log times out of order at times,
    flushes."""
    rng = np.random.default_rng(seed)
    calls: list[tuple] = [("schema", f"S{k}", "jsonschema", bytes(rng.integers(0, 256, 40)))
                          for k in range(3)]
    calls += [("channel", f"/t{k}", "json", 1 + k % 3) for k in range(6)]
    calls.append(("metadata", "run", {"rate": "1000", "x": "é"}))
    t = 1_700_000_000_000_000_000
    for i in range(n):
        t += int(rng.integers(-2_000, 1_000_000))  # now and then a step back
        cid = int(rng.choice([1, 2, 2, 3, 5]))  # channels 4 and 6 never get a message
        data = bytes(rng.integers(0, 256, int(rng.integers(0, 400))))
        calls.append(("message", cid, t, data, t + int(rng.integers(0, 10)), i % 70000))
        if rng.random() < 0.01:
            calls.append(("flush",))
        if rng.random() < 0.002:
            calls.append(("metadata", f"m{i}", {"i": str(i)}))
    return calls


def _run(w, calls: list[tuple]) -> None:
    w.start(profile="", library="burnout")
    for c in calls:
        if c[0] == "schema":
            w.register_schema(*c[1:])
        elif c[0] == "channel":
            w.register_channel(*c[1:])
        elif c[0] == "metadata":
            w.add_metadata(*c[1:])
        elif c[0] == "message":
            w.add_message(*c[1:])
        else:
            w.flush()
    w.finish()


@pytest.mark.parametrize(("compress", "chunk_size", "n"),
                         [(True, 16 * 1024, 3000), (False, 4 * 1024, 800),
                          (True, 1 << 20, 200), (True, 1024, 0)])
def test_same_bytes_as_the_mcap_library(compress, chunk_size, n):
    calls = _calls(n + chunk_size, n)
    ref, ours = io.BytesIO(), io.BytesIO()
    _run(Writer(ref, chunk_size=chunk_size,
                compression=CompressionType.ZSTD if compress else CompressionType.NONE),
         calls)
    _run(McapWriter(ours, chunk_size=chunk_size, compression="zstd" if compress else ""),
         calls)
    assert ours.getvalue() == ref.getvalue()


@pytest.mark.parametrize(("compress", "chunk_size", "n"),
                         [(True, 512 * 1024, 3000), (True, 16 * 1024, 3000),
                          (False, 64 * 1024, 800)])
def test_in_pieces_same_bytes_as_the_mcap_library(compress, chunk_size, n):
    """A chunk compressed and checksummed in COMPRESS_PIECE pieces (the writer process
    pauses between them) is the one-shot chunk: the mcap library's file byte for byte;
    and the pieces are bounded: one pause per started piece of each chunk."""
    from mcap.reader import make_reader as reader_of

    from telemetry.mcap_writer import COMPRESS_PIECE

    calls = _calls(n + chunk_size + 1, n)
    ref, ours = io.BytesIO(), io.BytesIO()
    _run(Writer(ref, chunk_size=chunk_size,
                compression=CompressionType.ZSTD if compress else CompressionType.NONE),
         calls)
    pauses: list[int] = []
    _run(McapWriter(ours, chunk_size=chunk_size, compression="zstd" if compress else "",
                    pause=lambda: pauses.append(1)), calls)
    assert ours.getvalue() == ref.getvalue()
    ours.seek(0)
    summary = reader_of(ours).get_summary()
    assert summary is not None
    sizes = [c.uncompressed_size for c in summary.chunk_indexes]
    assert max(sizes) > min(chunk_size, 4 * COMPRESS_PIECE)  # several pieces a chunk
    assert len(pauses) == sum(-(-size // COMPRESS_PIECE) for size in sizes)


def test_the_mcap_reader_reads_back_every_message():
    calls = _calls(3, 2000)
    buf = io.BytesIO()
    _run(McapWriter(buf, chunk_size=8 * 1024), calls)
    buf.seek(0)
    reader = make_reader(buf)
    summary = reader.get_summary()
    assert summary is not None and summary.statistics is not None
    assert [c.topic for c in summary.channels.values()] == [f"/t{k}" for k in range(6)]
    got = sorted((m.log_time, m.channel_id, m.sequence, m.publish_time, m.data)
                 for _s, _c, m in reader.iter_messages())
    sent = sorted((c[2], c[1], c[5], c[4], c[3]) for c in calls if c[0] == "message")
    assert got == sent
    assert summary.statistics.message_count == len(sent)
    assert summary.statistics.chunk_count > 10


@pytest.mark.parametrize(("chunk_size", "paused"), [(16 * 1024, False), (256 * 1024, True)])
def test_the_recorders_file_is_the_mcap_librarys(tmp_path, chunk_size, paused):
    """The recorder's writer (telemetry.mcap_recorder._Writer) with McapWriter and with
    the mcap library's Writer in its place: the same file, over samples with frames, log
    lines, fault events, non-finite values, the clock's arrival and periodic flushes;
    also with McapWriter compressing in pieces, as in the writer process (its JSON
    compresses, unlike the random bytes above: real zstd blocks, not stored ones)."""
    from sim.model import Observation
    from telemetry.channels import TOPICS, WallClock
    from telemetry.mcap_recorder import _Writer

    names = Observation.names()
    rng = np.random.default_rng(11)
    clock = WallClock(1_700_000_000_000_000_000, 1.0)
    items: list[tuple] = []
    for k in range(1500):
        t = k * 1e-3
        values = [float(v) for v in rng.standard_normal(len(names))]
        values[names.index("t_s")] = t
        g = tuple(float(v) for v in rng.standard_normal(3))
        if k % 97 == 5:
            g = (g[0], float("nan"), g[2])
        frames = [(t, b"\xfd\x09\x00\x00" + bytes([k % 256]) + b"\x01\x01\x1e\x00\x00"
                   + bytes(rng.integers(0, 256, 11)), "ATTITUDE")]
        logs = [(t, f"line {k}", 2)] if k % 200 == 3 else []
        if k % 300 == 7:
            logs.append((None, {"t_s": t, "endpoint": "udp", "kind": "drop", "frame": k,
                                "seq": k % 256, "msgid": 30, "delay_s": float("inf")}, None))
        items.append((k, tuple(values), g, tuple(float(v) for v in rng.standard_normal(3)),
                      float(rng.standard_normal()),
                      tuple(float(v) for v in rng.uniform(-3, 3, 3)),
                      tuple(float(v) for v in rng.standard_normal(4)),
                      (True,) * 6 + (k % 50 != 1,), frames, logs, None))
        if k == 10:
            items.append(("clock", WallClock(1_700_000_000_500_000_000, 2.0)))
    files = []
    for writer_class in (None, Writer):
        path = tmp_path / f"{writer_class is None}.mcap"
        with open(path, "wb") as f:
            w = _Writer(f, {"scenario": {"name": "normal"}}, chunk_size,
                        dict.fromkeys(TOPICS, 0), names, clock, writer_class=writer_class,
                        pause=(lambda: None) if paused else None)
            for k, it in enumerate(items):
                w.item(it)
                if k % 400 == 399:
                    w.writer.flush()
            w.finish()
        files.append(path.read_bytes())
    assert files[0] == files[1]
    reader = make_reader(io.BytesIO(files[0]))
    summary = reader.get_summary()
    assert summary is not None
    assert {c.topic for c in summary.channels.values()} == set(TOPICS)
    assert summary.statistics is not None
    assert summary.statistics.chunk_count > (5 if chunk_size < 65536 else 2)
    if paused:  # zstd really compressed (JSON), in several pieces per chunk
        index = summary.chunk_indexes
        assert max(c.uncompressed_size for c in index) > 4 * 32 * 1024
        assert sum(c.compressed_size for c in index) < 0.5 * sum(c.uncompressed_size
                                                                 for c in index)

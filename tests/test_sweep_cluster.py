"""Sweep orchestration (sweep.cluster) and results files (sweep.storage):
the local dask cluster against the in-process loop, and interrupted sweeps resumed."""

from __future__ import annotations

import numpy as np
import pytest

from sim.errors import InputError
from sim.scenario import load_scenario
from sweep.cluster import local_client, run_sweep
from sweep.metrics import METRIC_NAMES
from sweep.spec import Origins, make_spec
from sweep.storage import read_results

VARY = ["roll_rate_scale=normal(1, 0.05)", "restoring_scale=uniform(0.8, 1.2)",
        "bent_payload=[true, false]"]


@pytest.fixture(scope="module")
def client():
    """The default LocalCluster (127.0.0.1, no dashboard), two single-threaded worker
    processes, for the module: start-up is the cost."""
    with local_client(workers=2) as c:
        yield c


def tiny(n: int = 6, seed: int = 11, origins: Origins | None = None):
    """The brief's tiny sweep: rigid case5, 1 s at 200 Hz."""
    base = load_scenario("case5").with_overrides({"rigid": True, "duration_s": 1.0,
                                                  "rate_hz": 200.0})
    return make_spec(base, VARY, n, seed, "case5", origins=origins)


def assert_same(a, b, rtol=0.0):
    np.testing.assert_array_equal(a.index, b.index)
    for f in a.params:
        np.testing.assert_array_equal(a.params[f], b.params[f])  # draws: exactly
    for name in METRIC_NAMES:
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=rtol, atol=0)


@pytest.mark.slow
def test_cluster_equals_in_process(client, nitehawk, tmp_path):
    """Same seed and chunking: the cluster's file is byte for byte the in-process one (rows
    sorted by run index whatever the completion order)."""
    spec = tiny()
    local = run_sweep(spec, nitehawk, tmp_path / "a.csv", chunk=2, in_process=True,
                      progress=None)
    dask = run_sweep(spec, nitehawk, tmp_path / "b.csv", chunk=2, client=client, progress=None)
    assert local.complete and dask.complete and dask.computed == 6
    assert_same(local.results, dask.results)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    definition, back = read_results(tmp_path / "b.csv")
    assert definition == spec.definition()
    assert_same(back, local.results)


@pytest.mark.slow
def test_resume_after_interruption_gives_the_uninterrupted_file(client, nitehawk, tmp_path):
    """Two chunks, then stop (as if killed); the resumed sweep computes only the other four
    runs, on the cluster, and the file equals an uninterrupted sweep's, byte for byte."""
    spec = tiny()
    run_sweep(spec, nitehawk, tmp_path / "whole.csv", chunk=1, in_process=True,
              progress=None)
    part = run_sweep(spec, nitehawk, tmp_path / "r.csv", chunk=1, in_process=True,
                     max_chunks=2, progress=None)
    assert not part.complete and len(part.results) == 2
    resumed = run_sweep(spec, nitehawk, tmp_path / "r.csv", chunk=1, client=client,
                        progress=None)
    assert (resumed.skipped, resumed.computed, resumed.complete) == (2, 4, True)
    assert (tmp_path / "r.csv").read_bytes() == (tmp_path / "whole.csv").read_bytes()
    again = run_sweep(spec, nitehawk, tmp_path / "r.csv", in_process=True, progress=None)
    assert (again.skipped, again.computed) == (6, 0)  # complete: nothing to do


def test_resume_from_a_file_cut_mid_line(nitehawk, tmp_path):
    """A CSV cut in the middle of a row (an interrupted write): that row is recomputed, the
    whole rows are kept; the results equal an uninterrupted sweep (draws exactly; metrics to
    1e-12 relative: other chunk groupings change only the rounding)."""
    spec = tiny()
    out = tmp_path / "cut.csv"
    whole = run_sweep(spec, nitehawk, out, chunk=3, in_process=True, progress=None)
    lines = out.read_text().splitlines(keepends=True)
    out.write_text("".join(lines[:4]) + lines[4][:25])  # definition, header, 2 rows, a bit
    resumed = run_sweep(spec, nitehawk, out, chunk=3, in_process=True, progress=None)
    assert (resumed.skipped, resumed.computed) == (2, 4)
    assert_same(resumed.results, whole.results, rtol=1e-12)


def test_parquet_parts_then_merged(nitehawk, tmp_path):
    """Parquet: chunks go to FILE.parts/ while running; resumed and finished, the file holds
    the same rows as the CSV sweep and the definition in its metadata; the parts are gone."""
    spec = tiny()
    csv = run_sweep(spec, nitehawk, tmp_path / "x.csv", chunk=2, in_process=True, progress=None)
    out = tmp_path / "x.parquet"
    run_sweep(spec, nitehawk, out, chunk=2, in_process=True, max_chunks=1, progress=None)
    assert not out.exists() and len(list((tmp_path / "x.parquet.parts").glob("*.parquet"))) == 1
    done = run_sweep(spec, nitehawk, out, chunk=2, in_process=True, progress=None)
    assert (done.skipped, done.computed) == (2, 4)
    assert out.exists() and not (tmp_path / "x.parquet.parts").exists()
    definition, back = read_results(out)
    assert definition == spec.definition()
    assert_same(back, csv.results)


def test_a_different_sweep_in_the_file_is_refused(nitehawk, tmp_path):
    out = tmp_path / "d.csv"
    run_sweep(tiny(n=2), nitehawk, out, in_process=True, progress=None)
    before = out.read_bytes()
    with pytest.raises(InputError, match=r"^out: .*differs in n.*choose another out or"):
        run_sweep(tiny(n=3), nitehawk, out, in_process=True, progress=None)
    # The caller's name for the file (the CLI's flag) reaches the message.
    with pytest.raises(InputError, match=r"^--out: .*differs in n.*choose another --out"):
        run_sweep(tiny(n=3, origins=Origins(out="--out")), nitehawk, out, in_process=True,
                  progress=None)
    with pytest.raises(InputError, match=r"differs in seed"):
        run_sweep(tiny(n=2, seed=12), nitehawk, out, in_process=True, progress=None)
    assert out.read_bytes() == before  # untouched
    (tmp_path / "other.csv").write_text("t_s,yaw_rad\n0,0\n")
    with pytest.raises(InputError, match="no sweep definition"):
        run_sweep(tiny(n=2), nitehawk, tmp_path / "other.csv", in_process=True, progress=None)


@pytest.mark.slow
def test_cluster_affine_path_with_the_scattered_cache(client, nitehawk, tmp_path):
    """Float fields only (the affine fast path, whose probe tables each worker keeps in the
    ProbeCache scattered to it): the cluster's file equals the in-process one byte for
    byte, chunks of 2 so every worker reuses its cache."""
    base = load_scenario("normal").with_overrides({"duration_s": 1.5, "rate_hz": 200.0})
    spec = make_spec(base, ["restoring_scale=normal(1, 0.05)", "damping_scale=normal(1, 0.1)"],
                     8, 4, "normal")
    run_sweep(spec, nitehawk, tmp_path / "a.csv", chunk=2, in_process=True, progress=None)
    run_sweep(spec, nitehawk, tmp_path / "b.csv", chunk=2, client=client, progress=None)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


@pytest.mark.slow
def test_read_results_reads_only_and_names_the_file_on_junk(nitehawk, tmp_path):
    """read_results (the API replay may use on a sweep file) leaves the file as it is (no
    rewrite of a CSV, no .parts directory beside a Parquet file), and a malformed file is
    one InputError naming it."""
    spec = tiny(n=3)
    csv, pq = tmp_path / "r.csv", tmp_path / "r.parquet"
    run_sweep(spec, nitehawk, csv, in_process=True, progress=None)
    run_sweep(spec, nitehawk, pq, in_process=True, progress=None)
    before = csv.read_bytes()
    for path in (csv, pq):
        definition, res = read_results(path)
        assert definition == spec.definition() and list(res.index) == [0, 1, 2]
    assert csv.read_bytes() == before and not (tmp_path / "r.parquet.parts").exists()
    junk = tmp_path / "junk.csv"
    for text, needle in (("t_s,yaw\n0,0\n", "not a burnout sweep results file"),
                         ("# burnout-sweep/1 {not json\n", "not a burnout sweep results file"),
                         (before.decode().replace("\n0,", "\nzero,", 1), "expected numbers")):
        junk.write_text(text)
        with pytest.raises(InputError, match=needle) as exc:
            read_results(junk)
        assert str(junk) in str(exc.value) and "\n" not in str(exc.value)

"""Results files of a sweep (CSV or Parquet): written as chunks finish, resumed, read.

Files hold one row per run: ``run`` (the run index), the varied fields (bools as 0/1),
then the metrics of `sweep.metrics` (``peak_angle_deg``, ``peak_time_s``,
``exit_angle_deg``, ``exceed_time_s``, ``yaw_frequency_hz``, the exo cone's), then, for a
trajectory sweep, the trajectory metrics of `sweep.trajectory` (listed in the
definition's ``trajectory_metrics``). The sweep's definition
(scenario and its fields, n, vary specs, seed, duration, rate) is stored with the rows,
so a later run can tell whether the file belongs to the same sweep:

- CSV: the first line is ``# burnout-sweep/1 {JSON definition}``, then the header. Each
  finished chunk is appended (and flushed to disk) at once, in completion order; at the
  end the file is rewritten sorted by run index (through a temporary file, so a crash
  leaves either the old or the new file). Values are written with 17 significant digits
  (float64 round trip).
- Parquet: chunks go to part files in ``FILE.parts/`` (Parquet cannot be appended to);
  at the end they are merged, sorted by run index, into FILE with the definition in the
  schema metadata (key ``burnout_sweep``), and the directory is removed.

Resume: opening a store on an existing file (or part directory) with the same definition
returns the rows already there, and the caller skips their run indices; a different
definition is an InputError asking for another output file. A CSV cut off in the middle
of a line (an interrupted write) loses that line only. Errors about the output file name
it as the caller does (`origin`: the CLI passes ``--out``).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import shutil
import uuid
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from sim.errors import InputError
from sweep.metrics import METRIC_NAMES, SweepResults

HEADER_TAG = "# burnout-sweep/1 "
META_KEY = b"burnout_sweep"
SUFFIXES = (".csv", ".parquet")


def _canonical(definition: dict[str, object]) -> dict[str, object]:
    return json.loads(json.dumps(definition, sort_keys=True))


def _check_definition(found: object, wanted: dict[str, object], where: str,
                      origin: str) -> None:
    if found == wanted:
        return
    if isinstance(found, dict):
        keys = sorted(k for k in set(found) | set(wanted) if found.get(k) != wanted.get(k))
        what = f"differs in {', '.join(keys)}"
    else:
        what = "has no sweep definition"
    raise InputError(f"{origin}: {where} holds a different sweep ({what}); "
                     f"choose another {origin} or remove it")


def _fmt(v: float) -> str:
    return repr(float(v)) if math.isfinite(v) else ("nan" if math.isnan(v) else repr(float(v)))


class ResultStore:
    """The results file of one sweep: append chunks as they finish, then finalize sorted."""

    def __init__(self, path: str | Path, definition: dict[str, object],
                 param_fields: Sequence[str], origin: str = "out",
                 extra_metrics: Sequence[str] = ()) -> None:
        """`origin` names the file in errors as the caller does (the CLI: ``--out``);
        `extra_metrics` are the metric columns after METRIC_NAMES (a trajectory sweep's)."""
        self.path = Path(path)
        self.origin = origin
        self.kind = self.path.suffix.lower()
        if self.kind not in SUFFIXES:
            raise InputError(f"{origin}: expected a file name ending in .csv or .parquet, "
                             f"got {str(path)!r}")
        self.definition = _canonical(definition)
        self.fields = tuple(param_fields)
        self.extra = tuple(extra_metrics)
        self.columns = ("run", *self.fields, *METRIC_NAMES, *self.extra)
        self.parts_dir = self.path.with_name(self.path.name + ".parts")

    # -- opening and resuming ----------------------------------------------------------

    def open(self) -> SweepResults:
        """Create the file, or check and read what an earlier session wrote (to skip)."""
        try:
            if self.kind == ".csv":
                return self._open_csv()
            return self._open_parquet()
        except OSError as exc:
            raise InputError(f"{self.origin}: cannot use {self.path}: {exc.strerror}") from None

    def _open_csv(self) -> SweepResults:
        if not self.path.exists():
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._write_csv(self.path, [])
            return self._empty()
        results = self._load_csv()
        self._write_csv(self.path, [results])  # a clean file to append to
        return results

    def _load_csv(self) -> SweepResults:
        """The whole rows of the CSV file (checked against the definition), unchanged."""
        text = self.path.read_text()
        first, _, rest = text.partition("\n")
        if not first.startswith(HEADER_TAG):
            _check_definition(None, self.definition, str(self.path), self.origin)
        try:
            found = json.loads(first[len(HEADER_TAG):])
        except json.JSONDecodeError:
            found = None
        _check_definition(found, self.definition, str(self.path), self.origin)
        if not text.endswith("\n"):  # an interrupted append: drop the partial line
            rest = rest[: rest.rfind("\n") + 1] if "\n" in rest else ""
        rows = list(csv.reader(io.StringIO(rest)))
        header, body = (rows[0], rows[1:]) if rows else (list(self.columns), [])
        if tuple(header) != self.columns:
            raise InputError(f"{self.origin}: {self.path}: unexpected columns {header}")
        return self._from_rows([r for r in body if len(r) == len(self.columns)])

    def _open_parquet(self) -> SweepResults:
        parts: list[SweepResults] = []
        if self.path.exists():
            parts.append(self._read_parquet(self.path))
        if self.parts_dir.exists():
            meta = self.parts_dir / "sweep.json"
            found = json.loads(meta.read_text()) if meta.exists() else None
            _check_definition(found, self.definition, str(self.parts_dir), self.origin)
            # Parts are renamed into place when complete: an interrupted one is a *.tmp.
            parts.extend(self._read_parquet(part)
                         for part in sorted(self.parts_dir.glob("part-*.parquet")))
        else:
            self.parts_dir.mkdir(parents=True)
            (self.parts_dir / "sweep.json").write_text(json.dumps(self.definition, sort_keys=True))
        return SweepResults.concat(parts, self.fields, self.extra)

    def _empty(self) -> SweepResults:
        return SweepResults.concat([], self.fields, self.extra)

    def _from_rows(self, rows: list[list[str]]) -> SweepResults:
        try:
            cols = {name: np.array([float(r[k]) for r in rows])
                    for k, name in enumerate(self.columns)}
        except ValueError as exc:
            raise InputError(f"{self.origin}: {self.path}: expected numbers in every "
                             f"column ({exc})") from None
        cols["run"] = cols["run"].astype(np.int64)
        return SweepResults.concat([SweepResults.from_columns(cols, self.fields, self.extra)],
                                   self.fields, self.extra)

    # -- writing -----------------------------------------------------------------------

    def append(self, results: SweepResults) -> None:
        """Write a finished chunk now, so an interruption keeps it."""
        if self.kind == ".csv":
            with self.path.open("a", newline="") as fh:
                fh.write(self._csv_rows(results))
                fh.flush()
                os.fsync(fh.fileno())
        else:
            name = f"part-{int(results.index.min()):09d}-{uuid.uuid4().hex[:8]}.parquet"
            tmp = self.parts_dir / (name + ".tmp")
            self._write_parquet(tmp, results)
            os.replace(tmp, self.parts_dir / name)

    def read(self) -> SweepResults:
        """Every row written so far, sorted by run index."""
        if self.kind == ".csv":
            return self._open_csv()
        return self._open_parquet()

    def finalize(self) -> SweepResults:
        """Rewrite the file sorted by run index; returns every row."""
        results = self.read()
        tmp = self.path.with_name(self.path.name + ".tmp")
        if self.kind == ".csv":
            self._write_csv(tmp, [results])
        else:
            self._write_parquet(tmp, results)
        os.replace(tmp, self.path)
        if self.kind == ".parquet":
            shutil.rmtree(self.parts_dir, ignore_errors=True)
        return results

    def _csv_rows(self, results: SweepResults) -> str:
        cols = results.columns()
        lines = []
        for k in range(len(results)):
            vals = [str(int(cols["run"][k]))] + [_fmt(cols[c][k]) for c in self.columns[1:]]
            lines.append(",".join(vals) + "\n")
        return "".join(lines)

    def _write_csv(self, path: Path, parts: list[SweepResults]) -> None:
        with path.open("w", newline="") as fh:
            fh.write(HEADER_TAG + json.dumps(self.definition, sort_keys=True) + "\n")
            fh.write(",".join(self.columns) + "\n")
            for p in parts:
                fh.write(self._csv_rows(p))
            fh.flush()
            os.fsync(fh.fileno())

    def _write_parquet(self, path: Path, results: SweepResults) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({k: np.asarray(v) for k, v in results.columns().items()})
        meta = {META_KEY: json.dumps(self.definition, sort_keys=True).encode()}
        pq.write_table(table.replace_schema_metadata(meta), path)

    def _read_parquet(self, path: Path) -> SweepResults:
        import pyarrow.parquet as pq

        table = pq.read_table(path)
        raw = (table.schema.metadata or {}).get(META_KEY)
        _check_definition(json.loads(raw) if raw else None, self.definition, str(path),
                          self.origin)
        cols = {name: table.column(name).to_numpy() for name in table.column_names}
        if tuple(cols) != self.columns:
            raise InputError(f"{self.origin}: {path}: unexpected columns {list(cols)}")
        return SweepResults.from_columns(cols, self.fields, self.extra)


def read_results(path: str | Path) -> tuple[dict[str, object], SweepResults]:
    """A results file of `burnout sweep` (CSV or Parquet): (its definition, its rows,
    sorted by run index). Reads only; a malformed file is an InputError naming it."""
    p = Path(path)
    try:
        if p.suffix.lower() == ".csv":
            with p.open() as fh:  # the first line only: the definition
                first = fh.readline()
            raw: bytes | str | None = (first[len(HEADER_TAG):]
                                       if first.startswith(HEADER_TAG) else None)
        else:
            import pyarrow.parquet as pq

            raw = (pq.read_schema(p).metadata or {}).get(META_KEY)
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"{p}: cannot read a sweep results file: {exc}") from None
    try:
        definition = json.loads(raw) if raw is not None else None
        fields = [str(v).partition("=")[0] for v in definition["vary"]]  # type: ignore[index]
    except (json.JSONDecodeError, TypeError, KeyError):
        definition = None
    if not isinstance(definition, dict):
        raise InputError(f"{p}: not a burnout sweep results file (no sweep definition)")
    extra = [str(v) for key in ("trajectory_metrics", "two_body_metrics")
             for v in definition.get(key) or []]
    store = ResultStore(p, definition, fields, origin="results file", extra_metrics=extra)
    if store.kind == ".csv":
        return definition, store._load_csv()
    return definition, SweepResults.concat([store._read_parquet(p)], fields, extra)

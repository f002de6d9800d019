"""burnout's CSV format: one header row of channel names (units in the names), one row a sample.

The first column is ``t_s``. Metadata does not fit a plain CSV and is not written:
use the NPZ or MCAP formats to keep it.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from telemetry.trace import Trace

ROWS_PER_WRITE = 4096  # rows formatted per write: bounded memory, few calls


def write_csv(trace: Trace, path: str | Path) -> None:
    """Write `trace` to `path` with full float precision (repr round-trips exactly).

    The bytes are what `csv.writer` writes for rows of `repr(x)` ("\\r\\n" line ends, no
    quoting: a number's repr has no delimiter or quote), formatted a block of rows at a
    time: the repr of a list of rows is the values' reprs joined by ", " within "[...]",
    which only needs its separators replaced. That leaves the reprs themselves as the
    cost: 1.5x faster than a `csv.writer` row per sample (docs/benchmarks.md), the same
    bytes (tests/test_csv_log.py).
    """
    names = list(trace.channels)
    data = np.column_stack([trace.t_s, *(trace.channels[n] for n in names)])
    with open(path, "w", newline="", encoding="utf-8") as fh:
        csv.writer(fh).writerow(["t_s", *names])
        for i in range(0, len(data), ROWS_PER_WRITE):
            text = repr(data[i:i + ROWS_PER_WRITE].tolist())  # "[[a, b], [c, d]]"
            fh.write(text[2:-2].replace("], [", "\r\n").replace(", ", ","))
            fh.write("\r\n")


def read_csv(path: str | Path) -> Trace:
    """Read a file written by `write_csv`. Errors name the file, row and column."""
    p = Path(path)
    with open(p, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    if not rows or not rows[0] or rows[0][0] != "t_s":
        raise ValueError(f"{p}: line 1: expected a header starting with 't_s'")
    header = rows[0]
    values = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ValueError(f"{p}: line {i}: expected {len(header)} values, got {len(row)}")
        for j, cell in enumerate(row):
            try:
                values[i - 2, j] = float(cell)
            except ValueError:
                raise ValueError(
                    f"{p}: line {i}, column '{header[j]}': expected a number, got {cell!r}"
                ) from None
    return Trace.from_columns({h: values[:, j] for j, h in enumerate(header)}, {"source": str(p)})

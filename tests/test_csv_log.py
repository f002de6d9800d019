"""burnout's CSV writer: the bytes of the csv module writing one row of reprs per sample.

The reference is the standard library's documented behaviour (`csv.writer`, default
dialect: "," between fields, "\\r\\n" after each row, quoting only where a field needs
it; `repr(float)` the shortest string that reads back the same float), applied row by
row here, independently of the writer's block formatting.
"""

from __future__ import annotations

import csv
import io

import numpy as np
import pytest

from telemetry import csv_log
from telemetry.csv_log import read_csv, write_csv
from telemetry.trace import Trace

# Values whose repr takes every form: exponent both ways, subnormal, signed zero,
# the non-finite ones, integers held in floats, the 16/17-digit boundary.
TRICKY = [0.0, -0.0, 1.0, -1.5, 0.1, 1e-5, 1e-4, 1e15, 1e16, 1.2345678901234567e17,
          5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, float("nan"),
          float("inf"), float("-inf"), 123456789.0, 2.0**53, 0.30000000000000004, -1e-300]


def reference_bytes(trace: Trace) -> bytes:
    buf = io.StringIO(newline="")
    w = csv.writer(buf)
    names = list(trace.channels)
    w.writerow(["t_s", *names])
    for k in range(len(trace)):
        w.writerow([repr(float(trace.t_s[k])), *(repr(float(trace.channels[n][k]))
                                                  for n in names)])
    return buf.getvalue().encode("utf-8")


def trace_of(n_rows: int, n_channels: int, seed: int) -> Trace:
    rng = np.random.default_rng(seed)
    values = rng.standard_normal((n_rows, n_channels)) * 10.0 ** rng.integers(
        -320, 300, (n_rows, n_channels))
    flat = values.ravel()
    flat[: min(flat.size, len(TRICKY))] = TRICKY[: flat.size]
    return Trace(np.arange(n_rows) * 1e-3,
                 {f"c{j}_rad": values[:, j].copy() for j in range(n_channels)})


@pytest.mark.parametrize("n_rows", [0, 1, 2, csv_log.ROWS_PER_WRITE, csv_log.ROWS_PER_WRITE + 1,
                                    2 * csv_log.ROWS_PER_WRITE + 7])
@pytest.mark.parametrize("n_channels", [0, 1, 5])
def test_bytes_equal_the_csv_module_writing_reprs(tmp_path, n_rows, n_channels):
    trace = trace_of(n_rows, n_channels, seed=n_rows * 10 + n_channels)
    path = tmp_path / "t.csv"
    write_csv(trace, path)
    assert path.read_bytes() == reference_bytes(trace)


def test_round_trips_every_value_exactly(tmp_path):
    trace = trace_of(300, 4, seed=3)
    path = tmp_path / "t.csv"
    write_csv(trace, path)
    back = read_csv(path)
    assert back.t_s.tobytes() == trace.t_s.tobytes()
    for name, values in trace.channels.items():
        # nan == nan bitwise here: the same repr reads back the same (quiet) nan
        assert back.channels[name].tobytes() == np.asarray(values, dtype=float).tobytes()

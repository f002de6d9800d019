"""burnout's NPZ format: one array per channel (``t_s`` included) plus a JSON metadata entry."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from telemetry.trace import Trace

_META_KEY = "__metadata_json__"


def write_npz(trace: Trace, path: str | Path) -> None:
    """Write `trace` to `path` (uncompressed; float64 arrays)."""
    arrays = {"t_s": trace.t_s, **trace.channels}
    arrays[_META_KEY] = np.array(json.dumps(trace.metadata, sort_keys=True))
    with open(path, "wb") as fh:  # a file object keeps numpy from appending ".npz"
        # numpy's stub lets the **kwds arrays reach savez's `allow_pickle: bool` keyword.
        np.savez(fh, **arrays)  # type: ignore[arg-type]


def read_npz(path: str | Path) -> Trace:
    """Read a file written by `write_npz`."""
    with np.load(path, allow_pickle=False) as z:
        if "t_s" not in z.files:
            raise ValueError(f"{path}: expected an array 't_s'")
        meta = json.loads(str(z[_META_KEY])) if _META_KEY in z.files else {}
        cols = {k: z[k] for k in z.files if k != _META_KEY}
    return Trace.from_columns(cols, meta)

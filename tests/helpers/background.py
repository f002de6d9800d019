"""Long checks that need no pytest process of their own, started when the session has
collected them so that they run on the machine's second core beside the other tests.

`docs/paper_comparison.py --check` (the freshness test of docs/paper-comparison.md) is a
minute of numerical work in one single-threaded process; the rest of the suite keeps one
core busy and often waits on real-time runs. Started at collection, the check has
finished, or nearly, when its test comes up, which then only reads the result.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PAPER_SCRIPT = ROOT / "docs" / "paper_comparison.py"
PAPER_TEST = "tests/test_docs.py::test_paper_comparison_is_current"
PAPER_CHECK = [sys.executable, str(PAPER_SCRIPT), "--check"]


def start_paper_check() -> subprocess.Popen[str]:
    """`python docs/paper_comparison.py --check`, as the README regenerates the file, in
    the background: one BLAS thread (one process on one core) and a lower priority
    (`nice`), so that it takes the time the tests leave idle and never slows one down
    (the integrator's BLAS-heavy tests suffer most from a busy second core)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    nice = shutil.which("nice")
    argv = [nice, "-n", "15", *PAPER_CHECK] if nice else PAPER_CHECK
    return subprocess.Popen(argv, cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)

"""Each package's `__init__` exports its small public API (issue 16): every listed name
resolves, each to the object its defining module holds, and importing the packages
loads no heavy dependency (the command line's quick start depends on it)."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

PACKAGES = ("sim", "telemetry", "replay", "sweep")


@pytest.mark.parametrize("package", PACKAGES)
def test_every_exported_name_resolves_to_its_modules_object(package: str) -> None:
    pkg = importlib.import_module(package)
    assert pkg.__all__, f"{package} exports nothing"
    for name in pkg.__all__:
        obj = getattr(pkg, name)
        home = getattr(obj, "__module__", None)
        if home is not None and home.startswith(package):
            assert getattr(importlib.import_module(home), name) is obj
    with pytest.raises(AttributeError):
        _ = pkg.no_such_name


def test_importing_the_packages_loads_no_scipy_or_viewer() -> None:
    code = ("import sys, sim, sim.errors, telemetry, replay; "
            "print(sorted(m for m in ('scipy', 'rerun', 'matplotlib', 'dask', 'mcap') "
            "if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60, check=True).stdout.strip()
    assert out == "[]", out

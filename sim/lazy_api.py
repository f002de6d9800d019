"""Lazy public APIs for burnout's packages (PEP 562).

A package lists its public names and the modules that define them; a name is imported on
first use, so `import sim` (or `telemetry`, `replay`) stays free of scipy and the viewers
until something asks for them, which keeps the command line's start-up short.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_api(package: str, exports: Mapping[str, str]
             ) -> tuple[list[str], Callable[[str], Any], Callable[[], list[str]]]:
    """`__all__`, `__getattr__` and `__dir__` for `package`, whose public names are the
    keys of `exports` (name -> defining module)."""

    def module_getattr(name: str) -> Any:
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        return getattr(importlib.import_module(module), name)

    def module_dir() -> list[str]:
        return sorted(exports)

    return sorted(exports), module_getattr, module_dir

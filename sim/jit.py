"""numba's `njit` for the compiled kernels (sim.twobody_kernel, sim.structured_kernel,
sim.pchip_kernel), or a no-op decorator when numba is not installed: the kernels then run
as plain Python with the same arithmetic (and sim.structured falls back to its numpy
path, sim.profiles.compiled_tables to the numpy evaluation). Imported only by the
kernels, so a run that needs none never loads numba (about 0.2 s)."""

from __future__ import annotations

try:
    from numba import njit

    COMPILED = True
except ImportError:  # pragma: no cover - numba is a dependency; the fallback keeps it optional
    COMPILED = False

    def njit(*_args, **_kwargs):  # type: ignore[no-redef]
        return lambda f: f

__all__ = ["COMPILED", "njit"]

"""Finding a data file: a packaged one by name, or the user's own by path."""

from __future__ import annotations

from collections.abc import Callable
from importlib import resources
from pathlib import Path

from sim.errors import InputError


def packaged_names(folder: str) -> list[str]:
    """Names (without .toml) of the files packaged in ``sim/data/<folder>``."""
    root = resources.files("sim").joinpath(f"data/{folder}")
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def read_data_file(name_or_path: str | Path, *, folder: str, kind: str,
                   known: Callable[[], list[str]]) -> tuple[str, str]:
    """(text, label for messages) of a packaged `kind` file by name, or of a file by path.

    A name ending in .toml, or naming an existing file, is a path.
    """
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        try:
            return path.read_text(encoding="utf-8"), str(path)
        except (OSError, UnicodeDecodeError) as exc:
            reason = getattr(exc, "strerror", None) or str(exc)
            raise InputError(f"{path}: cannot read {kind} file: {reason}") from None
    name = str(name_or_path)
    res = resources.files("sim").joinpath(f"data/{folder}/{name}.toml")
    if not res.is_file():
        raise InputError(f"{kind} '{name}': no such {kind} (known: {', '.join(known())})")
    return res.read_text(encoding="utf-8"), f"{name}.toml"

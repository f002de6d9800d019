"""The one exception type that input problems raise, and how library messages point at
the caller's arguments (`argument`, `with_flags`) without knowing the command line."""

from __future__ import annotations

import re
from collections.abc import Mapping

# An argument reference in a library message: `name` or `name=value` between backticks.
_ARGUMENT = re.compile(r"`([A-Za-z_][A-Za-z0-9_]*)(?:=([^`]*))?`")


def argument(name: str, value: str | None = None) -> str:
    """How a library message (an error, a warning, a hint) points at one of the caller's
    arguments: the name, or name=value, between backticks ("`how=event`", "`imu`"), as a
    library user would pass it. The command line writes each one as the flag that carries
    it (`with_flags`: "--align event"), so the library names no flag."""
    return f"`{name}`" if value is None else f"`{name}={value}`"


def with_flags(text: str, flags: Mapping[str, str]) -> str:
    """`text` with every argument reference (`argument`) whose name `flags` lists written
    as that flag ("`how=event`" -> "--align event"); other references stay as they are."""

    def flag_of(m: re.Match[str]) -> str:
        flag = flags.get(m.group(1))
        if flag is None:
            return m.group(0)
        return flag if m.group(2) is None else f"{flag} {m.group(2)}"

    return _ARGUMENT.sub(flag_of, text)


class InputError(ValueError):
    """Bad input (file, field or value). The message is one line naming what and where.

    The structured parts, for a caller that words the message its own way:

    - ``origin``: where the input came from: a file (its path or packaged label), or the
      name of the library argument that carried it (``"overrides"``, ``"preset"``,
      ``"extra_faults"``, ...). The command line maps argument names to its flags
      (`renamed`); the library never names a flag.
    - ``field``: the field inside the origin (a scenario field, a preset parameter), or None.
    - ``detail``: what is wrong and what was expected.

    ``str(error)`` is ``"<origin>: field '<field>': <detail>"`` with the absent parts left
    out. An InputError built from one finished message (``InputError("x.toml: ...")``) has
    neither origin nor field. The command line prints it as ``burnout: error: <message>``
    and exits with status 2.
    """

    def __init__(self, detail: str, *, origin: str | None = None,
                 field: str | None = None) -> None:
        self.detail = detail
        self.origin = origin
        self.field = field
        super().__init__(self._message())

    def _message(self) -> str:
        parts = [self.origin, None if self.field is None else f"field '{self.field}'",
                 self.detail]
        return ": ".join(p for p in parts if p)

    def __str__(self) -> str:
        return self._message()

    def __reduce__(self):  # keep the structured fields through pickling (worker processes)
        return (_rebuild, (self.detail, self.origin, self.field))

    def renamed(self, origins: Mapping[str, str]) -> InputError:
        """The same error in the command line's words: its origin replaced by
        ``origins[origin]`` when listed (the argument-name-to-flag table), and the argument
        references in its origin and detail (`argument`) written as those flags; itself
        when nothing changes."""
        origin = self.origin
        if origin is not None:
            origin = origins.get(origin) or with_flags(origin, origins)
        detail = with_flags(self.detail, origins)
        if (origin, detail) == (self.origin, self.detail):
            return self
        return InputError(detail, origin=origin, field=self.field)


def _rebuild(detail: str, origin: str | None, field: str | None) -> InputError:
    return InputError(detail, origin=origin, field=field)

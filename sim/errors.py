"""The one exception type that input problems raise."""

from __future__ import annotations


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

    def renamed(self, origins: dict[str, str]) -> InputError:
        """The same error with its origin replaced by ``origins[origin]`` when listed
        (the command line's argument-name-to-flag table); itself otherwise."""
        if self.origin is None or self.origin not in origins:
            return self
        return InputError(self.detail, origin=origins[self.origin], field=self.field)


def _rebuild(detail: str, origin: str | None, field: str | None) -> InputError:
    return InputError(detail, origin=origin, field=field)

"""The one exception type that input problems raise."""

from __future__ import annotations


class InputError(ValueError):
    """Bad input (file, field or value). The message is one line naming what and where.

    The command line prints it as ``burnout: error: <message>`` and exits with status 2.
    """

"""Argument types shared by the subcommands: each failure is one clear line."""

from __future__ import annotations

import argparse
import math


def positive_float(what: str):
    """An argparse type: a finite number > 0, named `what` in the error."""

    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {what} (a number), got {text!r}") from None
        if not (math.isfinite(v) and v > 0):
            raise argparse.ArgumentTypeError(f"expected {what} > 0, got {text!r}")
        return v

    return parse


def assignment(text: str) -> tuple[str, str]:
    """FIELD=VALUE -> (field, value)."""
    key, sep, value = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected FIELD=VALUE, got {text!r}")
    return key.strip(), value.strip()

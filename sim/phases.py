"""Computations in phases: generators that yield between their steps and return their
result. The real-time loop runs one step at a time in its slack between two deadlines
(sim.lookahead); everyone else runs them to the end at once, with the same arithmetic.
"""

from __future__ import annotations

from collections.abc import Generator
from typing import TypeVar

T = TypeVar("T")


def run_phases(gen: Generator[None, None, T]) -> T:
    """Run a generator of phases to its end and return what it returns."""
    while True:
        try:
            next(gen)
        except StopIteration as stop:
            return stop.value

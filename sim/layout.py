"""Where each quantity lives in the attitude model's state vector.

Its own module because the model (sim.model) and the elastic coupling (sim.elastic) both
need it, and the model builds the coupling: the layout sits below both, so there is no
cycle between them. Only the model and the integrators index the state with it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Layout:
    """Where each quantity lives in the state vector. Only the model and integrators use it."""

    n_modes: int = 0
    pitch: int = 0
    yaw: int = 1
    pitch_rate: int = 2
    yaw_rate: int = 3

    @property
    def modal(self) -> slice:
        return slice(4, 4 + self.n_modes)

    @property
    def modal_rate(self) -> slice:
        return slice(4 + self.n_modes, 4 + 2 * self.n_modes)

    @property
    def dim(self) -> int:
        return 4 + 2 * self.n_modes

"""The sensor's pass band: a causal Butterworth filter in second-order sections.

The band is a real recursive filter (``scipy.signal.butter`` designed directly in the
digital domain at the sensor's output rate, bilinear transform with the edges
pre-warped), run with ``scipy.signal.sosfilt`` and a carried state, so that filtering a
record in one call, in chunks, or one sample at a time gives the same numbers.

The state starts at the filter's steady state for the first input sample
(``sosfilt_zi``): the sensor is taken to have been powered and seeing that input for a
long time before the first output (e.g. on the pad). A high-pass sensor therefore
starts at zero rather than with a step transient, and a low-pass sensor starts at its
input rather than ringing up from zero.
"""

from __future__ import annotations

import numpy as np
from scipy import signal


def design_band_sos(
    band_hz: tuple[float | None, float | None], rate_hz: float, order: int
) -> np.ndarray | None:
    """Butterworth second-order sections for a pass band, or None for no filter.

    Args:
        band_hz: (low, high) -3 dB edges in Hz; None for an absent edge.
        rate_hz: sampling rate in Hz; every edge must lie below rate_hz / 2.
        order: Butterworth order per edge (a band-pass gets 2*order poles).

    Raises:
        ValueError: an edge at or above the Nyquist frequency.
    """
    low, high = band_hz
    nyquist = 0.5 * rate_hz
    for label, edge in (("low", low), ("high", high)):
        if edge is not None and not edge < nyquist:
            raise ValueError(
                f"band_hz: {label} edge {edge} Hz must be below the Nyquist frequency "
                f"{nyquist} Hz of rate_hz={rate_hz}"
            )
    if low is None and high is None:
        return None
    if low is None:
        return signal.butter(order, high, btype="lowpass", fs=rate_hz, output="sos")
    if high is None:
        return signal.butter(order, low, btype="highpass", fs=rate_hz, output="sos")
    return signal.butter(order, [low, high], btype="bandpass", fs=rate_hz, output="sos")


class BandFilter:
    """Three-channel streaming band filter (one independent filter per axis).

    Args:
        band_hz: (low, high) -3 dB edges in Hz, None for an absent edge.
        rate_hz: sampling rate in Hz.
        order: Butterworth order per edge.
        channels: number of independent channels (columns) filtered.
    """

    def __init__(
        self,
        band_hz: tuple[float | None, float | None],
        rate_hz: float,
        order: int,
        channels: int = 3,
    ) -> None:
        self.band_hz = band_hz
        self.rate_hz = float(rate_hz)
        self.order = int(order)
        self.channels = int(channels)
        self.sos = design_band_sos(band_hz, self.rate_hz, self.order)
        self._zi_unit = None if self.sos is None else signal.sosfilt_zi(self.sos)
        self._zi: np.ndarray | None = None

    @property
    def active(self) -> bool:
        """False when the band has no edges (the filter passes its input unchanged)."""
        return self.sos is not None

    def reset(self) -> None:
        """Forget the carried state; the next sample re-initialises it."""
        self._zi = None

    def state(self) -> np.ndarray | None:
        """The carried state (a copy; None before the first sample), for `restore`."""
        return None if self._zi is None else self._zi.copy()

    def restore(self, state: np.ndarray | None) -> None:
        """Carry `state` (from `state()`) on: the next block continues from it."""
        self._zi = None if state is None else state.copy()

    def process(self, x: np.ndarray) -> np.ndarray:
        """Filter a block of shape (n, channels) along axis 0, continuing the state."""
        if self.sos is None or self._zi_unit is None or x.shape[0] == 0:
            return x
        if self._zi is None:
            # Steady state for a constant input equal to the first sample (module doc).
            self._zi = self._zi_unit[:, :, None] * x[0][None, None, :]
        y, self._zi = signal.sosfilt(self.sos, x, axis=0, zi=self._zi)
        return y

    def response(self, freqs_hz: np.ndarray | float) -> np.ndarray:
        """Complex frequency response at the given frequencies (Hz); 1 if no filter."""
        f = np.atleast_1d(np.asarray(freqs_hz, dtype=float))
        if self.sos is None:
            return np.ones_like(f, dtype=complex)
        _, h = signal.sosfreqz(self.sos, worN=f, fs=self.rate_hz)
        return h

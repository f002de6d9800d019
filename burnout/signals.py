"""Ctrl-C and SIGTERM, handled from the first line of the program.

`StopRequest.install()` runs before anything else is imported, so a signal that arrives
while the command is still starting (imports, model set-up, opening links) is never
met by Python's default handlers (SIGTERM would kill the process at once and leave a
recording cut short). Until a command says how it stops, a signal is remembered;
once the command is known it is either handed to it (`cooperative()`: `burnout run`
ends between two samples and finalises its recording) or turned into
KeyboardInterrupt (every other command). A second signal while one is pending is the
user insisting: KeyboardInterrupt at once.
"""

from __future__ import annotations

import signal
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM)


class StopRequest:
    """A stop asked for by SIGINT or SIGTERM; `event` is set when it is."""

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signum: int | None = None
        self._raise = False

    def install(self) -> dict[int, object]:
        """Handle the signals (main thread only: elsewhere, as when a test calls the
        tool from a thread, they stay as they are); returns the previous handlers."""
        if threading.current_thread() is not threading.main_thread():
            return {}
        return {sig: signal.signal(sig, self._handle) for sig in SIGNALS}

    @staticmethod
    def restore(previous: dict[int, object]) -> None:
        for sig, handler in previous.items():
            signal.signal(sig, handler)  # type: ignore[arg-type]

    def _handle(self, signum: int, _frame) -> None:
        if self._raise or self.event.is_set():
            raise KeyboardInterrupt
        self.signum = signum
        self.event.set()

    def cooperative(self) -> threading.Event:
        """The command polls `event` and stops by itself; returned for convenience."""
        self._raise = False
        return self.event

    def raising(self) -> None:
        """From now on a signal is KeyboardInterrupt; one that came already raises now."""
        self._raise = True
        if self.event.is_set():
            raise KeyboardInterrupt

    @property
    def exit_status(self) -> int:
        """The shell's status for a process ended by the signal received (130, 143)."""
        return 128 + (self.signum or signal.SIGINT)

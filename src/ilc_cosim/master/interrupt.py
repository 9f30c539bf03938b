"""A Ctrl-C that is never lost: the run remembers every SIGINT and stops between trials.

Python turns SIGINT into a :class:`KeyboardInterrupt` raised wherever the interpreter
happens to be. When that is inside a callback it cannot propagate from (an FMU's logger
called through ctypes, a weakref or garbage-collection callback), Python prints
"Exception ignored in ..." and the run goes on as if the key had never been pressed: a
long run of short trials then ignores Ctrl-C most of the time.

:class:`InterruptGuard` keeps Python's behaviour (the first SIGINT still raises at once,
so a hung in-process trial is interrupted) and also records the press; the trial loop
calls :meth:`InterruptGuard.check` after every trial, which raises the interrupt that was
swallowed. It installs itself only in the main thread and only over Python's default
handler (an application's own SIGINT handler is left alone).
"""

from __future__ import annotations

import signal
import threading
from types import FrameType, TracebackType

__all__ = ["InterruptGuard"]


class InterruptGuard:
    """Context manager: record SIGINT while a run is in progress.

    Attributes
    ----------
    pressed : int
        The number of SIGINTs received since the guard was entered.
    """

    def __init__(self) -> None:
        self.pressed = 0
        self._previous = None
        self._installed = False

    def __enter__(self) -> InterruptGuard:
        self.pressed = 0
        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            self._previous = signal.signal(signal.SIGINT, self._handle)
            self._installed = True
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._installed:
            signal.signal(signal.SIGINT, self._previous)
            self._installed = False

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        self.pressed += 1
        raise KeyboardInterrupt

    def check(self) -> None:
        """Raise :class:`KeyboardInterrupt` if a SIGINT arrived (even one whose exception
        was swallowed by a callback)."""
        if self.pressed:
            raise KeyboardInterrupt

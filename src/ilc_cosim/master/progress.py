"""Progress output of long loops: a tqdm bar on a terminal, one plain line per loop
otherwise (a log file or a pipe gets no carriage-return redraws)."""

from __future__ import annotations

import sys
from typing import TextIO

__all__ = ["progress", "PlainProgress"]


class PlainProgress:
    """The part of tqdm's interface the loops use; prints one line when closed:
    ``<desc>: <n> of <total> <unit>s, <postfix>``."""

    def __init__(self, total: int, desc: str, unit: str, initial: int = 0,
                 stream: TextIO | None = None) -> None:
        self.total, self.desc, self.unit, self.n = total, desc.strip(), unit, initial
        self.postfix = ""
        self.stream = stream

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_postfix_str(self, text: str, refresh: bool = True) -> None:
        self.postfix = text

    def set_postfix(self, values: dict | None = None, refresh: bool = True, **kw) -> None:
        self.postfix = ", ".join(f"{k} {v}" for k, v in {**(values or {}), **kw}.items())

    def close(self) -> None:
        tail = f", {self.postfix}" if self.postfix else ""
        print(f"{self.desc}: {self.n} of {self.total} {self.unit}s{tail}",
              file=self.stream or sys.stderr, flush=True)


def progress(total: int, desc: str, unit: str, *, initial: int = 0, quiet: bool = False):
    """A progress bar: None when ``quiet``, a tqdm bar when stderr is a terminal, else a
    :class:`PlainProgress` (one line per loop)."""
    if quiet:
        return None
    isatty = getattr(sys.stderr, "isatty", None)
    if not (isatty and isatty()):
        return PlainProgress(total, desc, unit, initial)
    from tqdm.auto import tqdm

    return tqdm(total=total, initial=initial, desc=desc, unit=unit, leave=True)

"""What the command line prints besides results: warnings, each once, in plain lines.

Python's default warning display shows the internal source line that raised it, and an
experiment raises the same warning for each law; :class:`WarningPrinter` collects them
instead and prints ``warning: ...`` once per distinct warning, merging those that differ
only in the law they name.
"""

from __future__ import annotations

import re
import sys
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import TextIO

__all__ = ["WarningPrinter", "printed_warnings"]

_LAW = re.compile(r"law '([^']+)'")


class WarningPrinter:
    """Collects warnings; :meth:`flush` prints each distinct one once."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream
        self._pending: dict[tuple[str, str], list[str]] = {}
        self._printed: dict[tuple[str, str], set[str]] = {}

    def show(self, message, category, filename, lineno, file=None, line=None) -> None:
        """A ``warnings.showwarning`` replacement: remember the warning."""
        text = str(message)
        laws = _LAW.findall(text)
        key = (category.__name__, _LAW.sub("law {}", text, count=1))
        self._pending.setdefault(key, [])
        for law in laws[:1]:
            if law not in self._pending[key]:
                self._pending[key].append(law)

    def flush(self) -> None:
        """Print the warnings collected so far (each distinct one once per process)."""
        stream = self.stream or sys.stderr
        for key, named in self._pending.items():
            done = self._printed.get(key)
            laws = [law for law in named if done is None or law not in done]
            if done is not None and not laws:
                continue
            category, template = key
            who = ("laws " + ", ".join(f"'{law}'" for law in laws) if len(laws) > 1
                   else f"law '{laws[0]}'" if laws else "law")
            text = template.replace("law {}", who, 1)
            print(f"warning: {text} [{category}]", file=stream)
            self._printed.setdefault(key, set()).update(laws)
        self._pending.clear()


@contextmanager
def printed_warnings(printer: WarningPrinter) -> Iterator[WarningPrinter]:
    """Route every warning raised inside to ``printer`` (printed by its ``flush``, and at
    the end of the block)."""
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = printer.show
        try:
            yield printer
        finally:
            printer.flush()

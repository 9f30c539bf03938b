"""The content model of a report: one :class:`Document` of blocks, rendered twice, to
HTML (:mod:`~ilc_cosim.report.html_render`) and to PDF (:mod:`~ilc_cosim.report.pdf_render`).

Text is plain, with one inline markup: ``**bold**``. Tables, figures and equations are
numbered in document order by both renderers alike.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field

from matplotlib.figure import Figure

__all__ = ["Heading", "Paragraph", "Bullets", "Callout", "Table", "FigureBlock", "Equation",
           "Document", "Block", "split_bold", "anchor_of"]


@dataclass(frozen=True)
class Heading:
    """A section (level 1) or subsection (level 2) heading; listed in the contents."""

    text: str
    level: int = 1


@dataclass(frozen=True)
class Paragraph:
    """A paragraph; ``style`` ``"body"``, ``"lead"`` (the summary's opening) or ``"small"``."""

    text: str
    style: str = "body"


@dataclass(frozen=True)
class Bullets:
    """An unordered list."""

    items: tuple[str, ...]


@dataclass(frozen=True)
class Callout:
    """A boxed list: ``kind`` ``"warning"`` (what the run warned of) or ``"note"``."""

    title: str
    items: tuple[str, ...]
    kind: str = "warning"


@dataclass(frozen=True)
class Table:
    """A table: ``caption`` above, ``header`` and ``rows`` of strings (units in the
    header), ``align`` one of ``l``/``r`` per column (numbers right-aligned), and
    ``notes``: ``(column, meaning)`` pairs printed under the table."""

    key: str
    caption: str
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    align: tuple[str, ...] = ()
    notes: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        n = len(self.header)
        bad = [r for r in self.rows if len(r) != n]
        if bad:
            raise ValueError(f"table {self.key!r}: expected {n} cells per row, got {bad[0]!r}")
        if not self.align:
            object.__setattr__(self, "align", tuple("r" if all(_numeric(r[j]) for r in self.rows)
                                                    and self.rows else "l" for j in range(n)))


@dataclass(frozen=True)
class FigureBlock:
    """A figure: ``key`` (file name ``<key>.png``), ``title`` and ``caption`` (what to
    see), and the matplotlib figure itself."""

    key: str
    title: str
    caption: str
    figure: Figure = field(repr=False)


@dataclass(frozen=True)
class Equation:
    """A displayed equation in matplotlib mathtext (a subset of TeX), with an optional
    ``label`` printed at the right margin, e.g. ``(1)``."""

    tex: str
    label: str = ""


Block = Heading | Paragraph | Bullets | Callout | Table | FigureBlock | Equation


@dataclass(frozen=True)
class Document:
    """A report: ``title``, ``subtitle`` and the blocks in reading order."""

    title: str
    subtitle: str
    blocks: tuple[Block, ...]

    @property
    def tables(self) -> list[Table]:
        """The tables, in order."""
        return [b for b in self.blocks if isinstance(b, Table)]

    @property
    def figures(self) -> list[FigureBlock]:
        """The figures, in order."""
        return [b for b in self.blocks if isinstance(b, FigureBlock)]

    def table(self, key: str) -> Table:
        """The table ``key``.

        Raises
        ------
        KeyError
            If there is none.
        """
        for t in self.tables:
            if t.key == key:
                return t
        raise KeyError(f"no table {key!r}; have {[t.key for t in self.tables]}")


_NUMBER = re.compile(r"^[-+]?(\d+(\.\d*)?|\.\d+)([eE][-+]?\d+)?( .*)?$|^-$|^inf$|^nan$")


def _numeric(cell: str) -> bool:
    return bool(_NUMBER.match(cell.strip())) and cell.strip() not in ("",)


def split_bold(text: str) -> list[tuple[str, bool]]:
    """``"a **b** c"`` -> ``[("a ", False), ("b", True), (" c", False)]``."""
    parts = text.split("**")
    return [(p, i % 2 == 1) for i, p in enumerate(parts) if p]


def anchor_of(text: str) -> str:
    """An HTML id / PDF bookmark key for a heading."""
    return "sec-" + re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-")


def blocks(*items: Block | Sequence[Block] | None) -> tuple[Block, ...]:
    """Flatten ``items`` (blocks, lists of blocks, None) into a tuple of blocks."""
    out: list[Block] = []
    for item in items:
        if item is None:
            continue
        if isinstance(item, (list, tuple)):
            out += [b for b in item if b is not None]
        else:
            out.append(item)
    return tuple(out)

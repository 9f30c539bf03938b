"""The look of every figure: one colour per law, one line style per iteration, axis labels
with units, and saving a :class:`matplotlib.figure.Figure` as PNG, SVG or PDF.

Figures are built as :class:`~matplotlib.figure.Figure` objects (no pyplot state), so a
builder returns its figure and a test can inspect the axes before anything is saved.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path

from matplotlib.figure import Figure

from ilc_cosim.atomic import atomic_path

__all__ = ["LAW_COLORS", "law_colors", "iteration_styles", "unit_of", "axis_label",
           "pretty_unit", "new_figure", "save_figure", "figure_bytes", "TIME_LABEL",
           "ITERATION_LABEL", "PAGE_WIDTH", "DESIRED_STYLE", "RC", "equation_bytes"]

#: colour-blind-safe palette (Okabe-Ito), assigned to laws in run order
LAW_COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#882255",
              "#999933")
#: line styles of the iterations shown, first to last
_ITERATION_STYLES = (":", "-.", "--", "-")
#: the desired (reference) curve: black, drawn on top of the laws' curves
DESIRED_STYLE = {"color": "black", "lw": 1.3, "ls": (0, (5, 2)), "zorder": 5}
TIME_LABEL = "time t (s)"
#: the width of a full-width figure, in: the PDF's text width, so that 8.5 pt stays 8.5 pt
PAGE_WIDTH = 6.5
ITERATION_LABEL = "trial k"

#: matplotlib settings of every report figure (STIX serif, like the PDF's body text)
RC = {
    "font.family": "STIXGeneral",
    "mathtext.fontset": "stix",
    "font.size": 8.5,
    "axes.titlesize": 8.5,
    "axes.labelsize": 8.5,
    "legend.fontsize": 7.5,
    "xtick.labelsize": 7.5,
    "ytick.labelsize": 7.5,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "lines.linewidth": 1.2,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": True,
    "legend.framealpha": 0.85,
    "svg.fonttype": "path",
    "pdf.fonttype": 42,
}


def law_colors(laws: Sequence[str]) -> dict[str, str]:
    """The colour of each law: the palette in run order, the same in every figure."""
    return {law: LAW_COLORS[i % len(LAW_COLORS)] for i, law in enumerate(laws)}


def iteration_styles(iterations: Sequence[int]) -> dict[int, str]:
    """Line style of each iteration shown (the last one solid, earlier ones lighter)."""
    its = sorted(iterations)
    styles = _ITERATION_STYLES[-len(its):] if len(its) <= len(_ITERATION_STYLES) else None
    if styles is None:
        return {k: "-" for k in its}
    return dict(zip(its, styles, strict=True))


_UNIT_TEXT = {"N.m": "N·m", "N*m": "N·m", "Nm": "N·m", "rad/s": "rad/s", "1": "-", "": "-"}


def pretty_unit(unit: str | None) -> str:
    """A unit as printed (``N.m`` -> ``N·m``; none -> ``-``)."""
    if unit is None:
        return "-"
    return _UNIT_TEXT.get(unit, unit.replace(".", "·"))


def unit_of(info: dict, name: str) -> str | None:
    """The unit of signal ``name`` from run.json's ``plant.units`` (None when unknown)."""
    unit = (info.get("plant") or {}).get("units", {}).get(name)
    return unit or None


def axis_label(quantity: str, unit: str | None) -> str:
    """``quantity (unit)``; ``(-)`` for a dimensionless or unknown unit."""
    return f"{quantity} ({pretty_unit(unit)})"


def new_figure(width: float, height: float) -> Figure:
    """A figure of ``width`` x ``height`` inches with the report's style."""
    import matplotlib

    with matplotlib.rc_context(RC):
        fig = Figure(figsize=(width, height), layout="constrained")
    fig.set_layout_engine("constrained", h_pad=0.04, w_pad=0.04, hspace=0.03, wspace=0.03)
    return fig


def styled(builder):
    """Decorator: run a figure builder under the report's matplotlib settings."""
    import functools

    @functools.wraps(builder)
    def wrapper(*args, **kwargs):
        import matplotlib

        with matplotlib.rc_context(RC):
            return builder(*args, **kwargs)

    return wrapper


def figure_bytes(fig: Figure, fmt: str, dpi: int = 150) -> bytes:
    """``fig`` rendered as ``fmt`` (``png``, ``svg`` or ``pdf``); rendered once per
    figure and format (the PNG file and the HTML page share it)."""
    import matplotlib

    cache = fig.__dict__.setdefault("_ilc_cosim_bytes", {})
    if (fmt, dpi) not in cache:
        buf = io.BytesIO()
        with matplotlib.rc_context(RC):
            fig.savefig(buf, format=fmt, dpi=dpi, metadata=_metadata(fmt))
        cache[fmt, dpi] = buf.getvalue()
    return cache[fmt, dpi]


def _metadata(fmt: str) -> dict | None:
    """No creation date or software version in the files: the same run, the same bytes."""
    if fmt == "pdf":
        return {"CreationDate": None, "Producer": None, "Creator": None}
    if fmt == "svg":
        return {"Date": None, "Creator": None}
    if fmt == "png":
        return {"Software": None}
    return None


def save_figure(fig: Figure, path: str | Path, dpi: int = 150) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix), atomically."""
    path = Path(path)
    data = figure_bytes(fig, path.suffix.lstrip(".").lower(), dpi=dpi)
    with atomic_path(path) as tmp:
        Path(tmp).write_bytes(data)
    return path


def equation_bytes(tex: str, fmt: str, size: float = 11.0) -> bytes:
    """The mathtext ``tex`` rendered as ``fmt`` (``svg`` or ``pdf``) at ``size`` pt,
    tightly cropped."""
    import re

    import matplotlib
    from matplotlib import mathtext
    from matplotlib.font_manager import FontProperties

    buf = io.BytesIO()
    # no date in the SVG: the same equation, the same bytes (the report of the same run
    # is the same file)
    with matplotlib.rc_context({"mathtext.fontset": "stix", "svg.fonttype": "path",
                                "pdf.fonttype": 42}):
        mathtext.math_to_image(tex, buf, prop=FontProperties(family="STIXGeneral", size=size),
                               dpi=72, format=fmt)
    data = buf.getvalue()
    if fmt == "svg":
        data = re.sub(rb"\s*<dc:date>[^<]*</dc:date>", b"", data)
    return data

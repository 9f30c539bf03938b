"""The figures of a run over the trials: the error curves, the tip error (paper fig. 11)
and the peak input, drawn from ``metrics.csv`` and ``inputs.csv`` (nothing is computed).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from ilc_cosim.report.figure_data import FigureData
from ilc_cosim.report.formatting import si_quantity
from ilc_cosim.report.style import ITERATION_LABEL, PAGE_WIDTH, axis_label, new_figure, styled

__all__ = ["error_curves_figure", "tip_error_figure", "peak_input_figure", "LAW_MARKERS",
           "integer_trials"]

#: one marker per law (run order), so that laws whose curves coincide stay visible
LAW_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def integer_trials(ax) -> None:
    """Trial numbers on the x axis: integer ticks only."""
    ax.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=3))


def _marks(fd: FigureData, law: str, n: int) -> dict:
    """Markers of ``law`` on a curve of ``n`` trials, staggered between laws."""
    j = fd.laws.index(law)
    every = max(1, n // 6)
    return {"marker": LAW_MARKERS[j % len(LAW_MARKERS)], "ms": 3.5,
            "markevery": (min(j * max(1, every // len(fd.laws)), max(n - 1, 0)), every)}


def _law_handles(fd: FigureData, extra: list[Line2D] | None = None) -> list[Line2D]:
    handles = [Line2D([], [], color=fd.colors[law], **{**_marks(fd, law, 1), "markevery": None},
                      label=law) for law in fd.laws]
    return handles + (extra or [])


@styled
def error_curves_figure(fd: FigureData) -> Figure:
    """Max |e| (solid) and RMS e (dashed) per trial of every signal, log scale; joints in
    the first row (their unit), the monitored signals in the second."""
    rows = [r for r in (fd.tracked, fd.monitor) if r]
    ncol = max(len(r) for r in rows)
    fig = new_figure(PAGE_WIDTH, 2.0 * len(rows) + 0.5)
    axes = fig.subplots(len(rows), ncol, squeeze=False)
    for i, names in enumerate(rows):
        for j in range(ncol):
            ax = axes[i, j]
            if j >= len(names):
                ax.set_axis_off()
                continue
            name = names[j]
            for law in fd.laws:
                for col, ls in (("max_abs_error", "-"), ("rms_error", "--")):
                    curve = fd.run.curve(law, name, col)
                    k = np.arange(1, len(curve) + 1)
                    style = _marks(fd, law, len(curve)) if col == "max_abs_error" else {}
                    ax.plot(k, curve, color=fd.colors[law], ls=ls, lw=1.2 if ls == "-" else 0.9,
                            **style)
            ax.set_yscale("log")
            integer_trials(ax)
            ax.set_title(name)
            ax.set_xlabel(ITERATION_LABEL)
            if j == 0 or fd.unit(name) != fd.unit(names[0]):
                ax.set_ylabel(axis_label("max |e|, RMS e", fd.unit(name)))
            else:
                ax.set_ylabel(axis_label("", fd.unit(name)).strip())
    extra = [Line2D([], [], color="0.3", ls="-", label="max |e|"),
             Line2D([], [], color="0.3", ls="--", lw=0.9, label="RMS e")]
    fig.legend(handles=_law_handles(fd, extra), loc="outside lower center",
               ncol=len(fd.laws) + 2)
    return fig


@styled
def tip_error_figure(fd: FigureData) -> Figure | None:
    """Max |e| of the first two monitored signals (the tip X and Y) per trial, log scale."""
    if len(fd.monitor) < 2:
        return None
    fig = new_figure(PAGE_WIDTH, 2.7)
    axes = fig.subplots(1, 2, sharey=True)
    for ax, name in zip(axes, fd.monitor[:2], strict=True):
        for law in fd.laws:
            curve = fd.run.curve(law, name)
            ax.plot(np.arange(1, len(curve) + 1), curve, color=fd.colors[law],
                    **_marks(fd, law, len(curve)))
        ax.set_yscale("log")
        integer_trials(ax)
        ax.set_xlabel(ITERATION_LABEL)
        ax.set_ylabel(axis_label(f"max $|e_{{{name}}}|$", fd.unit(name)))
        ax.set_title(f"tip {name}")
    fig.legend(handles=_law_handles(fd), loc="outside lower center", ncol=len(fd.laws))
    return fig


@styled
def peak_input_figure(fd: FigureData) -> Figure:
    """Peak |u| (solid) and |u(t = 0)| (dashed) per trial of every input, log scale, with
    the actuator limit (red) and the largest peak of a law warned as implausible flagged."""
    n = len(fd.inputs)
    fig = new_figure(PAGE_WIDTH, 2.8)
    axes = fig.subplots(1, n, squeeze=False)[0]
    limits = fd.input_limits()
    implausible = fd.warned("ImplausibleInputWarning")
    for j, (ax, name) in enumerate(zip(axes, fd.inputs, strict=True)):
        unit = fd.unit(name)
        worst = None  # (peak, trial, law) of the laws warned as implausible
        for law in fd.laws:
            rows = fd.input_rows(law, name)
            k = [m["iteration"] for m in rows]
            peak = np.array([m["peak_abs"] for m in rows])
            ax.plot(k, peak, color=fd.colors[law], **_marks(fd, law, len(k)))
            ax.plot(k, [m["start_abs"] for m in rows], color=fd.colors[law], ls="--", lw=0.9)
            if law in implausible and len(peak) and np.isfinite(peak).any():
                i = int(np.nanargmax(peak))
                if worst is None or peak[i] > worst[0]:
                    worst = (float(peak[i]), k[i], law)
        if worst is not None:  # flagged once per input, in the empty upper left
            ax.annotate(f"{si_quantity(worst[0], unit)}: implausible\n({worst[2]}, trial "
                        f"{worst[1]})", (worst[1], worst[0]), xytext=(0.04, 0.97),
                        textcoords="axes fraction", ha="left", va="top", fontsize=7,
                        color="#C00000", arrowprops={"arrowstyle": "->", "color": "#C00000",
                                                     "lw": 0.7})
        if limits is not None:
            ax.axhline(limits[j], color="#C00000", ls=":", lw=1.2)
            ax.annotate(f"limit {si_quantity(limits[j], unit)}", (0.02, limits[j]),
                        xycoords=("axes fraction", "data"), xytext=(0, 2),
                        textcoords="offset points", color="#C00000", fontsize=7, va="bottom")
        ax.set_yscale("log")
        integer_trials(ax)
        ax.set_title(name)
        ax.set_xlabel(ITERATION_LABEL)
        ax.set_ylabel(axis_label(f"|{name}|", unit))
    extra = [Line2D([], [], color="0.3", label="peak |u|"),
             Line2D([], [], color="0.3", ls="--", lw=0.9, label="|u(t = 0)|")]
    if limits is not None:
        extra.append(Line2D([], [], color="#C00000", ls=":", label="actuator limit"))
    fig.legend(handles=_law_handles(fd, extra), loc="outside lower center",
               ncol=len(fd.laws) + len(extra))
    return fig

"""The figures of a run over time: tracking (paper fig. 8), the error e(t), the gains
kp(t), kd(t) (fig. 9) and the tip path (fig. 10). Each builder returns a
:class:`~matplotlib.figure.Figure` (None when the run holds nothing to draw); nothing is
computed, the signals are drawn as ``run.h5`` holds them.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ilc_cosim.report.figure_data import FigureData
from ilc_cosim.report.style import (
    DESIRED_STYLE,
    PAGE_WIDTH,
    TIME_LABEL,
    axis_label,
    iteration_styles,
    new_figure,
    pretty_unit,
    styled,
)

__all__ = ["tracking_figure", "error_time_figure", "gains_figure", "tip_path_figure"]


def _column_titles(axes, fd: FigureData) -> None:
    for ax, law in zip(axes[0], fd.laws, strict=False):
        ax.set_title(law, color=fd.colors[law], fontweight="bold")


def _iteration_legend(fig: Figure, fd: FigureData, its: list[int], desired: bool) -> None:
    """One legend for the whole figure, below the panels: line style = trial."""
    from matplotlib.lines import Line2D

    styles = iteration_styles(its)
    handles = [Line2D([], [], color="0.35", ls=styles[k], lw=1.4, label=f"trial {k}")
               for k in its]
    if desired:
        handles.insert(0, Line2D([], [], label="desired", **DESIRED_STYLE))
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles))


@styled
def tracking_figure(fd: FigureData) -> Figure:
    """Each joint against the desired trajectory at trials 1, 5, 10 and the last (rows:
    joints, columns: laws; colour: law; line style: trial; desired in black, on top)."""
    n, m = len(fd.tracked), len(fd.laws)
    fig = new_figure(PAGE_WIDTH, 1.75 * n + 0.6)
    axes = fig.subplots(n, m, squeeze=False, sharex=True, sharey="row")
    its_all: set[int] = set()
    t = fd.run.t
    for j, law in enumerate(fd.laws):
        shown = fd.shown(law)
        its_all.update(shown)
        styles = iteration_styles(shown)
        for i, name in enumerate(fd.tracked):
            ax = axes[i, j]
            for k in shown:
                ax.plot(t, fd.output(law, k, name), color=fd.colors[law], ls=styles[k], lw=1.3)
            ax.plot(t, fd.reference(name), **DESIRED_STYLE)
            if j == 0:
                ax.set_ylabel(axis_label(name, fd.unit(name)))
        axes[-1, j].set_xlabel(TIME_LABEL)
    _column_titles(axes, fd)
    _iteration_legend(fig, fd, sorted(its_all), desired=True)
    return fig


@styled
def error_time_figure(fd: FigureData) -> Figure:
    """|e(t)| of each joint at trials 1, 5, 10 and the last, log scale (rows: joints,
    columns: laws)."""
    n, m = len(fd.tracked), len(fd.laws)
    fig = new_figure(PAGE_WIDTH, 1.75 * n + 0.6)
    axes = fig.subplots(n, m, squeeze=False, sharex=True, sharey="row")
    its_all: set[int] = set()
    t = fd.run.t
    peaks: dict[int, list[float]] = {i: [] for i in range(n)}
    for j, law in enumerate(fd.laws):
        shown = fd.shown(law)
        its_all.update(shown)
        styles = iteration_styles(shown)
        for i, name in enumerate(fd.tracked):
            ax = axes[i, j]
            for k in shown:
                e = np.abs(fd.trial(law, k).e[:, i])
                if np.isfinite(e).any():
                    peaks[i].append(float(np.nanmax(e)))
                ax.plot(t, np.where(e > 0, e, np.nan), color=fd.colors[law], ls=styles[k],
                        lw=0.8)
            ax.set_yscale("log")
            if j == 0:
                ax.set_ylabel(axis_label(f"$|e_{{{name}}}(t)|$", fd.unit(name)))
        axes[-1, j].set_xlabel(TIME_LABEL)
    for i in range(n):  # the zero crossings of e dip without end: show two decades below
        p = [v for v in peaks[i] if v > 0]  # the smallest trial peak, up to the largest
        if p:
            axes[i, 0].set_ylim(min(p) / 100, max(p) * 2)
    _column_titles(axes, fd)
    _iteration_legend(fig, fd, sorted(its_all), desired=False)
    return fig


def _gain_units(fd: FigureData, name: str) -> tuple[str, str]:
    """Units of kp and kd of tracked signal ``name``: input unit per output unit (per
    output unit / s for kd)."""
    i = fd.tracked.index(name)
    u_in = fd.unit(fd.inputs[i]) if i < len(fd.inputs) else None
    u_out = fd.unit(name)
    if u_in is None or u_out is None:
        return "-", "-"
    a, b = pretty_unit(u_in), pretty_unit(u_out)
    return f"{a}/{b}", f"{a}·s/{b}"


@styled
def gains_figure(fd: FigureData) -> Figure:
    """kp(t) and kd(t) of each joint in the first and the last trial (rows: joints;
    colour: law; dashed: first trial, solid: last)."""
    n = len(fd.tracked)
    fig = new_figure(PAGE_WIDTH, 1.65 * n + 0.6)
    axes = fig.subplots(n, 2, squeeze=False, sharex=True)
    t = fd.run.t
    from matplotlib.lines import Line2D

    handles = []
    for law in fd.laws:
        its = fd.first_last(law)
        styles = {its[0]: "--", its[-1]: "-"} if its else {}
        for k in its:
            tr = fd.trial(law, k)
            for i in range(n):
                axes[i, 0].plot(t, tr.kp[:, i], color=fd.colors[law], ls=styles[k], lw=1.2)
                axes[i, 1].plot(t, tr.kd[:, i], color=fd.colors[law], ls=styles[k], lw=1.2)
        handles += [Line2D([], [], color=fd.colors[law], ls=styles[k], label=f"{law}, trial {k}")
                    for k in its]
    for i, name in enumerate(fd.tracked):
        kp_unit, kd_unit = _gain_units(fd, name)
        axes[i, 0].set_ylabel(f"kp of {name} ({kp_unit})")
        axes[i, 1].set_ylabel(f"kd of {name} ({kd_unit})")
    for ax in axes[-1]:
        ax.set_xlabel(TIME_LABEL)
    axes[0, 0].set_title("proportional gain kp(t)")
    axes[0, 1].set_title("derivative gain kd(t)")
    fig.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 4))
    return fig


@styled
def tip_path_figure(fd: FigureData) -> Figure | None:
    """The tip path (first two monitored signals) of the first trial beside the last one:
    every law (colour) against the desired path (black, on top), with its start (circle)
    and end (square)."""
    if len(fd.monitor) < 2:
        return None
    xn, yn = fd.monitor[:2]
    fig = new_figure(PAGE_WIDTH, 3.4)
    axes = fig.subplots(1, 2, squeeze=False, sharex=True, sharey=True)[0]  # equal aspect: box
    rx, ry = fd.reference(xn), fd.reference(yn)
    from matplotlib.lines import Line2D

    lasts = []
    for col, ax in enumerate(axes):
        for law in fd.laws:
            its = fd.first_last(law)
            if not its:
                continue
            k = its[0] if col == 0 else its[-1]
            if col == 1:
                lasts.append(k)
            ax.plot(fd.output(law, k, xn), fd.output(law, k, yn), color=fd.colors[law],
                    lw=1.3)
        ax.plot(rx, ry, **DESIRED_STYLE)
        ax.plot(rx[0], ry[0], "o", color="black", ms=6, mfc="white", zorder=6)
        ax.plot(rx[-1], ry[-1], "s", color="black", ms=5, zorder=6)
        ax.set_xlabel(axis_label(f"tip {xn}", fd.unit(xn)))
        ax.set_aspect("equal", adjustable="box")
    first = sorted({fd.first_last(law)[0] for law in fd.laws if fd.first_last(law)})
    axes[0].set_title("trial " + ", ".join(map(str, first)))
    axes[1].set_title("trial " + ", ".join(map(str, sorted(set(lasts)))))
    axes[0].set_ylabel(axis_label(f"tip {yn}", fd.unit(yn)))
    handles = [Line2D([], [], color=fd.colors[law], lw=1.3, label=law) for law in fd.laws]
    handles += [Line2D([], [], label="desired", **DESIRED_STYLE),
                Line2D([], [], marker="o", color="black", mfc="white", ls="", label="start"),
                Line2D([], [], marker="s", color="black", ls="", label="end")]
    fig.legend(handles=handles, loc="outside lower center", ncol=len(handles))
    return fig

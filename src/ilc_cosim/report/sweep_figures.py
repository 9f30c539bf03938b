"""The figures of a sweep, drawn from its summary table (``summary.csv`` rows): the final
error and the trials to tolerance against each swept quantity, and the win map of two
laws. Each builder returns a :class:`~matplotlib.figure.Figure` (None: nothing to draw)."""

from __future__ import annotations

import math
import re

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from ilc_cosim.report.curve_figures import LAW_MARKERS
from ilc_cosim.report.style import (
    PAGE_WIDTH,
    axis_label,
    law_colors,
    new_figure,
    pretty_unit,
    styled,
)

__all__ = ["SweepTable", "final_error_figure", "tolerance_figure", "win_map_figure",
           "quantity_label", "laws_pair"]


class SweepTable:
    """The summary table of a sweep with what the figures need to label it."""

    def __init__(self, header: list[str], rows: list[list[object]], meta: dict,
                 units: dict[str, str]) -> None:
        self.header, self.rows, self.meta, self.units = header, rows, meta, units
        self.labels = [lab for lab in meta.get("labels", []) if lab in header]
        self.laws = list(meta.get("laws", [])) or sorted({str(r[header.index("law")])
                                                         for r in rows})
        self.colors = law_colors(self.laws)
        self.tolerance = meta.get("tolerance")

    def column(self, rows: list[list[object]], name: str) -> np.ndarray:
        j = self.header.index(name)
        return np.array([np.nan if r[j] in (None, "") else float(r[j]) for r in rows])

    def of_law(self, law: str) -> list[list[object]]:
        j = self.header.index("law")
        return [r for r in self.rows if r[j] == law]

    @property
    def error_unit(self) -> str | None:
        """The tracked signals' common unit (None when unknown or mixed)."""
        sigs = [h[len("final_"):] for h in self.header
                if h.startswith("final_") and h != "final_max_tracked_error"]
        units = {self.units.get(s) for s in sigs[:3] if self.units.get(s)}
        return units.pop() if len(units) == 1 else None

    @property
    def max_trials(self) -> int:
        its = self.column(self.rows, "iterations")
        return int(np.nanmax(its)) if np.isfinite(its).any() else 0


_TARGETS = {"plant": "plant parameter {p}", "mismatch": "model mismatch of {p} (relative)",
            "noise": "measurement noise on {p}", "start": "start offset of {p}"}


def quantity_label(label: str) -> str:
    """A swept quantity in words: ``pd.kp[1]`` -> ``kp of joint 1, law pd``."""
    m = re.fullmatch(r"([^.]+)\.([^\[]+?)(_factor)?(?:\[(\d+)\])?", label)
    if m is None:
        return label
    target, param, factor, joint = m.groups()
    if target in _TARGETS:
        return _TARGETS[target].format(p=param)
    text = f"{param}{' factor' if factor else ''}"
    return f"{text} of joint {joint}, law {target}" if joint else f"{text}, law {target}"


def _axis(ax, values: np.ndarray) -> None:
    finite = values[np.isfinite(values)]
    if len(finite) and finite.min() > 0 and finite.max() / finite.min() >= 10:
        ax.set_xscale("log")


def _law_handles(st: SweepTable, extra: list[Line2D]) -> list[Line2D]:
    return [Line2D([], [], color=st.colors[law], marker=LAW_MARKERS[i % len(LAW_MARKERS)],
                   ls="", label=law) for i, law in enumerate(st.laws)] + extra


@styled
def final_error_figure(st: SweepTable) -> Figure | None:
    """Final max |e| (tracked signals) against each swept quantity, per law, log scale;
    diverged or failed points drawn as open triangles at the top edge."""
    if not st.rows or not st.labels:
        return None
    fig = new_figure(min(PAGE_WIDTH, 3.2 * len(st.labels) + 0.3), 3.0)
    axes = fig.subplots(1, len(st.labels), squeeze=False, sharey=True)[0]
    status = st.header.index("law_status")
    for ax, lab in zip(axes, st.labels, strict=True):
        for i, law in enumerate(st.laws):
            rows = st.of_law(law)
            x, y = st.column(rows, lab), st.column(rows, "final_max_tracked_error")
            bad = np.array([r[status] in ("diverged", "failed", "fmu_error") for r in rows])
            ok = ~bad & np.isfinite(y)
            mk = LAW_MARKERS[i % len(LAW_MARKERS)]
            ax.plot(x[ok], y[ok], mk, color=st.colors[law], alpha=0.8, ms=5)
            if bad.any():
                ax.plot(x[bad], np.ones(bad.sum()), "^", mfc="none", color=st.colors[law], ms=7,
                        transform=ax.get_xaxis_transform(), clip_on=False)
        _axis(ax, st.column(st.rows, lab))
        ax.set_yscale("log")
        ax.set_xlabel(quantity_label(lab))
    axes[0].set_ylabel(axis_label("final max |e|", st.error_unit))
    fig.legend(handles=_law_handles(st, [Line2D([], [], marker="^", mfc="none", color="0.3",
                                                ls="", label="diverged / failed (top edge)")]),
               loc="outside lower center", ncol=len(st.laws) + 1)
    return fig


@styled
def tolerance_figure(st: SweepTable) -> Figure | None:
    """Trials until max |e| <= tolerance against each swept quantity, per law (integer
    axis); points that never reached it drawn as open markers above the last trial."""
    if not st.rows or not st.labels or st.tolerance is None:
        return None
    fig = new_figure(min(PAGE_WIDTH, 3.2 * len(st.labels) + 0.3), 3.0)
    axes = fig.subplots(1, len(st.labels), squeeze=False, sharey=True)[0]
    never = st.max_trials + 1
    for ax, lab in zip(axes, st.labels, strict=True):
        for i, law in enumerate(st.laws):
            rows = st.of_law(law)
            x, y = st.column(rows, lab), st.column(rows, "iterations_to_tolerance")
            mk = LAW_MARKERS[i % len(LAW_MARKERS)]
            hit = np.isfinite(y)
            ax.plot(x[hit], y[hit], mk, color=st.colors[law], alpha=0.8, ms=5)
            ax.plot(x[~hit], np.full((~hit).sum(), never), mk, mfc="none", color=st.colors[law],
                    ms=6)
        ax.axhline(never - 0.5, color="0.5", lw=0.6, ls=":")
        ax.text(0.99, never - 0.45, "not reached", transform=ax.get_yaxis_transform(),
                ha="right", va="bottom", fontsize=7, color="0.4")
        _axis(ax, st.column(st.rows, lab))
        ax.set_ylim(0, never + 0.8)  # trial counts from 0, the never-reached row on top
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel(quantity_label(lab))
    unit = pretty_unit(st.error_unit)
    tol = f"{st.tolerance:g}" + ("" if unit == "-" else f" {unit}")
    axes[0].set_ylabel(f"trials to max |e| ≤ {tol} (-)")
    fig.legend(handles=_law_handles(st, [Line2D([], [], marker="o", mfc="none", color="0.3",
                                                ls="", label=f"not reached in {st.max_trials} "
                                                "trials")]),
               loc="outside lower center", ncol=len(st.laws) + 1)
    return fig


def laws_pair(laws: list[str]) -> tuple[str, str] | None:
    """The two laws of the win map: (``self_learning``, ``pd``) when both exist."""
    if "pd" in laws and "self_learning" in laws:
        return "self_learning", "pd"
    return (laws[1], laws[0]) if len(laws) >= 2 else None


@styled
def win_map_figure(st: SweepTable) -> Figure | None:
    """log10 of the ratio of two laws' final errors at each point, over the first one or
    two swept quantities (blue, < 0: the first law of the pair ends with less error)."""
    pair = laws_pair(st.laws)
    if pair is None or not st.rows or not st.labels:
        return None
    a, b = pair
    h = st.header
    idx_col, law_col = h.index("index"), h.index("law")
    by = {(r[idx_col], r[law_col]): r for r in st.rows}
    idx = sorted({r[idx_col] for r in st.rows})

    def final(i, law) -> float:
        r = by.get((i, law))
        if r is None:
            return math.nan
        if r[h.index("law_status")] == "diverged":
            return math.inf
        v = r[h.index("final_max_tracked_error")]
        return math.nan if v in (None, "") else float(v)

    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.log10(np.array([final(i, a) for i in idx])
                         / np.array([final(i, b) for i in idx]))
    ratio = np.clip(np.nan_to_num(ratio, nan=np.nan, posinf=3.0, neginf=-3.0), -3, 3)
    first = {r[idx_col]: r for r in st.rows}
    xs = np.array([st.column([first[i]], st.labels[0])[0] for i in idx])
    fig = new_figure(4.6, 3.6)
    ax = fig.subplots()
    what = f"log10(final max |e| of {a} / {b}) (-)"
    if len(st.labels) >= 2:
        ys = np.array([st.column([first[i]], st.labels[1])[0] for i in idx])
        lim = max(float(np.nanmax(np.abs(ratio))) if np.isfinite(ratio).any() else 1.0, 1e-3)
        sc = ax.scatter(xs, ys, c=ratio, cmap="RdBu_r", vmin=-lim, vmax=lim, s=60,
                        edgecolors="0.3", linewidths=0.5)
        fig.colorbar(sc, ax=ax, label=what)
        ax.set_ylabel(quantity_label(st.labels[1]))
        _axis(ax, xs)
    else:
        ax.axhline(0.0, color="black", lw=0.8)
        ax.plot(xs, ratio, "o", color=st.colors[a])
        ax.set_ylabel(what)
        _axis(ax, xs)
    ax.set_xlabel(quantity_label(st.labels[0]))
    ax.set_title(f"blue (< 0): {a} ends with less error; red: {b} does")
    return fig

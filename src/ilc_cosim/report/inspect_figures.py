"""Figures for looking at runs: two runs' error curves in one figure (``compare``) and one
signal of one trial (``plot``). They draw what the run directories hold; nothing is
recomputed.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ilc_cosim.report.curve_figures import integer_trials
from ilc_cosim.report.style import (
    ITERATION_LABEL,
    TIME_LABEL,
    law_colors,
    new_figure,
    pretty_unit,
    save_figure,
    styled,
)
from ilc_cosim.results.inspect import RunComparison, as_run
from ilc_cosim.results.run_data import RunData

__all__ = ["comparison_figure", "signal_figure"]


def _label(name: str, units: dict[str, str]) -> str:
    return f"{name} ({pretty_unit(units.get(name))})"


@styled
def comparison_figure(comparison: RunComparison, a: RunData | str | os.PathLike,
                      b: RunData | str | os.PathLike, out_png: str | Path) -> Path:
    """Max |e| per iteration of both runs, one panel per signal (A solid, B dashed)."""
    ra, rb = as_run(a), as_run(b)
    signals = list(dict.fromkeys(r.signal for r in comparison.rows))
    units = comparison.a.units
    n = max(len(signals), 1)
    fig = new_figure(2.5 * n + 0.3, 3.2)
    axes = fig.subplots(1, n, squeeze=False)
    colors = law_colors([la for la, _ in comparison.pairs])
    for ax, sig in zip(axes[0], signals, strict=False):
        for la, lb in comparison.pairs:
            for run, law, style, side in ((ra, la, "-", "A"), (rb, lb, "--", "B")):
                curve = run.curve(law, sig)
                ax.semilogy(np.arange(1, len(curve) + 1), curve, style, lw=1.2,
                            color=colors[la], label=f"{side}: {run.info['name']} {law}")
        ax.set_title(sig)
        ax.set_xlabel(ITERATION_LABEL)
        integer_trials(ax)
        ax.set_ylabel(f"max |e| of {_label(sig, units)}")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=min(len(labels), 4))
    fig.suptitle(f"A: {comparison.a.path.name}  vs  B: {comparison.b.path.name}")
    return save_figure(fig, Path(out_png))


@styled
def signal_figure(run: RunData | str | os.PathLike, iteration: int, signal: str,
                  out_png: str | Path, *, laws: list[str] | None = None,
                  field: str | None = None) -> Path:
    """``signal`` over time in trial ``iteration`` of every law (or ``laws``), with the
    desired signal when it has a reference.

    Raises
    ------
    KeyError
        If a law, the signal, or the trial's stored signals are unknown.
    """
    run = as_run(run)
    names = run.info["signals"]
    units = run.info.get("plant", {}).get("units", {})
    fig = new_figure(7, 3.6)
    ax = fig.subplots()
    colors = law_colors(run.law_names)
    refs = names["reference_names"]
    if signal in refs and field in (None, "y"):
        ax.plot(run.t, run.r[:, refs.index(signal)], "k--", lw=1.2, label="desired", zorder=5)
    for law in laws or run.law_names:
        its, values = run.signal(law, signal, field)
        row = np.flatnonzero(its == iteration)
        if not len(row):
            raise KeyError(f"law {law!r}: the signals of trial {iteration} are not stored "
                           f"(stored: {', '.join(map(str, its[:12]))})")
        ax.plot(run.t, values[row[0]], lw=1, color=colors[law], label=f"{law}, trial {iteration}")
    what = {None: "", "y": "", "u": "", "u_ff": "stored input ", "e": "error ",
            "de": "error rate ", "kp": "kp ", "kd": "kd "}.get(field, "")
    unit = pretty_unit(units.get(signal))
    if field == "de" and unit != "-":
        unit += "/s"
    if field in ("kp", "kd"):
        i = names["tracked"].index(signal)
        u_in = pretty_unit(units.get(names["inputs"][i])) if i < len(names["inputs"]) else "-"
        if "-" in (u_in, unit):
            unit = "-"
        else:
            unit = f"{u_in}/{unit}" if field == "kp" else f"{u_in}·s/{unit}"
    ax.set_xlabel(TIME_LABEL)
    ax.set_ylabel(f"{what}{signal} ({unit})")
    ax.set_title(f"{run.info['name']}: {what}{signal}, trial {iteration}")
    ax.legend(loc="best")
    return save_figure(fig, Path(out_png))

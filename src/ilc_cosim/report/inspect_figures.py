"""Figures for looking at runs: two runs' error curves in one figure (``compare``) and one
signal of one trial (``plot``). They draw what the run directories hold; nothing is
recomputed.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ilc_cosim.report.figures import _pyplot, _save
from ilc_cosim.results.inspect import RunComparison, as_run
from ilc_cosim.results.run_data import RunData

__all__ = ["comparison_figure", "signal_figure"]


def _label(name: str, units: dict[str, str]) -> str:
    return f"{name} [{units[name]}]" if units.get(name) else name


def comparison_figure(comparison: RunComparison, a: RunData | str | os.PathLike,
                      b: RunData | str | os.PathLike, out_png: str | Path) -> Path:
    """Max |e| per iteration of both runs, one panel per signal (A solid, B dashed)."""
    plt = _pyplot()
    ra, rb = as_run(a), as_run(b)
    signals = list(dict.fromkeys(r.signal for r in comparison.rows))
    units = comparison.a.units
    fig, axes = plt.subplots(1, max(len(signals), 1), figsize=(3.4 * max(len(signals), 1), 3.4),
                             squeeze=False)
    for ax, sig in zip(axes[0], signals, strict=False):
        for la, lb in comparison.pairs:
            for run, law, style, side in ((ra, la, "-", "A"), (rb, lb, "--", "B")):
                curve = run.curve(law, sig)
                ax.semilogy(np.arange(1, len(curve) + 1), curve, style, lw=1.2,
                            label=f"{side}: {run.info['name']} {law}")
        ax.set_title(sig, fontsize=9)
        ax.set_xlabel("iteration")
        ax.set_ylabel(f"max |e| of {_label(sig, units)}")
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=6)
    fig.suptitle(f"A: {comparison.a.path.name}  vs  B: {comparison.b.path.name}", fontsize=9)
    fig.tight_layout()
    path = _save(fig, Path(out_png))
    plt.close(fig)
    return path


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
    plt = _pyplot()
    run = as_run(run)
    names = run.info["signals"]
    units = run.info.get("plant", {}).get("units", {})
    fig, ax = plt.subplots(figsize=(7, 3.6))
    refs = names["reference_names"]
    if signal in refs and field in (None, "y"):
        ax.plot(run.t, run.r[:, refs.index(signal)], "k--", lw=1.2, label="desired")
    for law in laws or run.law_names:
        its, values = run.signal(law, signal, field)
        row = np.flatnonzero(its == iteration)
        if not len(row):
            raise KeyError(f"law {law!r}: the signals of trial {iteration} are not stored "
                           f"(stored: {', '.join(map(str, its[:12]))})")
        ax.plot(run.t, values[row[0]], lw=1, label=f"{law}, iteration {iteration}")
    what = {None: "", "y": "", "u": "", "u_ff": "stored input ", "e": "error ",
            "de": "error rate ", "kp": "kp ", "kd": "kd "}.get(field, "")
    unit = units.get(signal, "")
    if field == "de" and unit:
        unit += "/s"
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"{what}{signal} [{unit}]" if unit and field not in ("kp", "kd")
                  else f"{what}{signal}")
    ax.set_title(f"{run.info['name']}: {what}{signal}, iteration {iteration}", fontsize=9)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    path = _save(fig, Path(out_png))
    plt.close(fig)
    return path

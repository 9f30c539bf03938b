"""Writing convergence reports: ``analysis.json``, one figure per law, and a text table.

Nothing here computes: it only lays out :class:`ConvergenceReport` objects.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ilc_cosim.analysis.verdict import ConvergenceReport
from ilc_cosim.atomic import atomic_path, atomic_write_text

__all__ = ["write_analysis", "format_table", "analysis_figure"]


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def analysis_figure(report: ConvergenceReport, path: str | Path) -> Path:
    """Write ``report``'s figure (PNG): block radii over time and, if present, |S| over w."""

    plt = _pyplot()
    curves = report.curves
    has_freq = "omega" in curves
    fig, axes = plt.subplots(1, 2 if has_freq else 1, figsize=(11 if has_freq else 6, 3.8))
    axes = np.atleast_1d(axes)
    ax = axes[0]
    if "block_radii" in curves:
        ax.plot(curves["t"], curves["block_radii"], lw=1.2)
    ax.axhline(1.0, color="k", lw=0.6, ls="--")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("rho of diagonal block")
    ax.set_title(f"{report.law}: rho(T) = {report.spectral_radius:.6g}, "
                 f"||T|| = {report.norm_bound:.4g}", fontsize=9)
    if has_freq:
        ax = axes[1]
        ax.semilogx(curves["omega"], curves["sensitivity"], lw=1.2)
        ax.axhline(1.0, color="k", lw=0.6, ls="--")
        ax.set_xlabel("omega (rad/s)")
        ax.set_ylabel("sigma_max S")
        ax.set_title("current-trial sensitivity at t = 0 (LTI)", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


def write_analysis(
    reports: Sequence[ConvergenceReport], run_dir: str | Path, *, figures: bool = True
) -> Path:
    """Write ``analysis.json`` (and ``analysis_<law>.png``) into ``run_dir``.

    Returns
    -------
    Path
        The path of ``analysis.json``. Every file is written atomically.
    """
    out = Path(run_dir)
    data = {"laws": {r.law: r.to_dict() for r in reports}}
    path = out / "analysis.json"
    atomic_write_text(path, json.dumps(data, indent=2, allow_nan=True) + "\n")
    if figures:
        for r in reports:
            analysis_figure(r, out / f"analysis_{r.law}.png")
    return path


def format_table(reports: Sequence[ConvergenceReport]) -> str:
    """A fixed-width table of the verdicts, one row per law (for the CLI)."""
    head = ("law", "mode", "rho(T)", "||T||_2", "converges", "monotonic", "contraction",
            "asymptotic", "worst case")
    rows = [head]
    for r in reports:
        wc = "-"
        if r.worst_case is not None:
            corners = r.worst_case.corners
            rho = max(c["spectral_radius"] for c in corners)
            norm = max(c["norm_bound"] for c in corners)
            wc = f"{r.worst_case.worst_corner} (rho {rho:.4g}, ||T|| {norm:.4g})"
        rows.append((r.law, r.mode, f"{r.spectral_radius:.6g}", f"{r.norm_bound:.6g}",
                     "yes" if r.converges else "no", "yes" if r.monotonic else "no",
                     f"{r.predicted_contraction:.6g}", f"{r.asymptotic_rate:.4g}", wc))
    widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
             for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)

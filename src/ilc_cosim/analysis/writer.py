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
    """Write ``report``'s figure (PNG): the transient amplification ``||T^k||`` over the
    trials and the radius of the learning map's symbol over frequency."""

    plt = _pyplot()
    curves = report.curves
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    ax = axes[0]
    amp = curves.get("amplification")
    if amp is not None and len(amp):
        ax.semilogy(np.arange(1, len(amp) + 1), amp, lw=1.4, color="C0")
    ax.axhline(1.0, color="k", lw=0.6, ls="--")
    ax.set_xlabel("trials k")
    ax.set_ylabel("amplification ||T^k||_2 (lower bound)")
    ax.set_title(f"{report.law}: {report.verdict} (||T||_2 = {report.norm_bound:.4g}, "
                 f"rate {report.growth_rate:.4g} / trial)", fontsize=9)
    ax = axes[1]
    if "omega" in curves and "symbol" in curves:
        hz = np.asarray(curves["omega"]) / (2 * np.pi)
        ax.semilogx(hz[1:], np.asarray(curves["symbol"])[1:], lw=1.2, color="C1",
                    label="learning map (frozen time, worst over t)")
    if "sensitivity" in curves:
        ax.semilogx(np.asarray(curves["sensitivity_omega"]) / (2 * np.pi),
                    curves["sensitivity"], lw=1.0, color="C2", ls=":",
                    label="in-trial sensitivity sigma_max S (t = 0)")
    ax.axhline(1.0, color="k", lw=0.6, ls="--")
    ax.set_xlabel("frequency f (Hz)")
    ax.set_ylabel("spectral radius / gain (-)")
    ax.set_title("per-trial factor by frequency", fontsize=9)
    if ax.get_legend_handles_labels()[0]:  # a model-based law has no frequency curves
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return path


#: curves of a report kept in analysis.json, for the report's figures (frequencies in rad/s)
JSON_CURVES = ("omega", "symbol", "sensitivity_omega", "sensitivity")


def _json_curves(report: ConvergenceReport) -> dict[str, list[float | None]]:
    """The frequency curves of ``report`` (the learning map's per-trial factor and the
    in-trial sensitivity over frequency), as JSON lists; absent curves are left out."""
    out = {}
    for key in JSON_CURVES:
        values = report.curves.get(key)
        if values is not None and len(values):
            out[key] = [float(v) if np.isfinite(v) else None for v in np.asarray(values, float)]
    return out


def write_analysis(
    reports: Sequence[ConvergenceReport], run_dir: str | Path, *, figures: bool = True,
    predictions: dict | None = None,
) -> Path:
    """Write ``analysis.json`` (and ``analysis_<law>.png``) into ``run_dir``.

    ``predictions`` (law -> predicted ``input_change`` per trial) are stored beside the
    verdicts, for the predicted-vs-observed figure of the report; so are the frequency
    curves (``curves``: ``omega`` and ``symbol``, the learning map's per-trial factor,
    worst over frozen times; ``sensitivity_omega`` and ``sensitivity``, sigma_max of the
    in-trial sensitivity; frequencies in rad/s) for the report's analysis figures.

    Returns
    -------
    Path
        The path of ``analysis.json``. Every file is written atomically.
    """
    out = Path(run_dir)
    data = {"laws": {r.law: {**r.to_dict(), "curves": _json_curves(r)} for r in reports}}
    for law, values in (predictions or {}).items():
        if law in data["laws"]:
            data["laws"][law]["predicted_input_change"] = list(values)
    path = out / "analysis.json"
    atomic_write_text(path, json.dumps(data, indent=2, allow_nan=True) + "\n")
    if figures:
        for r in reports:
            analysis_figure(r, out / f"analysis_{r.law}.png")
    return path


def format_table(reports: Sequence[ConvergenceReport]) -> str:
    """A fixed-width table of the verdicts, one row per law (for the CLI)."""
    head = ("law", "mode", "verdict", "||T||_2", "rate/trial", "peak ||T^k||", "symbol rate",
            "rho(T)")
    rows = [head]
    for r in reports:
        tr = r.transient or {}
        rows.append((r.law, r.mode, r.verdict or ("yes" if r.converges else "no"),
                     f"{r.norm_bound:.4g}", f"{r.growth_rate:.4g}",
                     f"{tr.get('peak', float('nan')):.3g} @ {tr.get('peak_trial', '-')}",
                     f"{r.asymptotic_rate:.4g}",
                     "-" if not np.isfinite(r.spectral_radius) else f"{r.spectral_radius:.6g}"))
    widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
             for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    lines += [f"  {r.law}: {r.verdict_text}" for r in reports if r.verdict_text]
    return "\n".join(lines)

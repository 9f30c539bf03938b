"""The Q-filter trade-off figure, drawn from ``bandwidth.json`` (renders only)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ilc_cosim.report.style import PAGE_WIDTH, new_figure, save_figure, styled

__all__ = ["bandwidth_figure", "bandwidth_fig", "BANDWIDTH_TITLE"]

BANDWIDTH_TITLE = ("The Q-filter trade-off: per cut-off, the learning rate the analysis "
                   "predicts (lines) and the co-simulation shows (markers), and the error "
                   "after the last trial (the floor where it settles); filtfilt's edges "
                   "add growth that the DCT filter (a contraction) does not")


def bandwidth_figure(study: dict, path: str | Path):
    """Write the figure of a :func:`~ilc_cosim.sweep.bandwidth.bandwidth_study` result
    to ``path`` (PNG, atomically); returns the matplotlib figure for inspection."""
    fig = bandwidth_fig(study)
    save_figure(fig, path)
    return fig


@styled
def bandwidth_fig(study: dict):
    """The matplotlib figure of a bandwidth study (not saved), in the report's style."""
    fig = new_figure(PAGE_WIDTH, 3.1)
    a0, a1 = fig.subplots(1, 2)
    styles = {"dct": ("C0", "o", "DCT (contraction)"), "filtfilt": ("C3", "s", "filtfilt")}
    for method, (color, marker, label) in styles.items():
        rows = sorted((r for r in study["rows"] if r["method"] == method),
                      key=lambda r: r["cutoff"])
        if not rows:
            continue
        fc = np.array([r["cutoff"] for r in rows])
        a0.plot(fc, [r["predicted_rate"] - 1.0 for r in rows], color=color, lw=1.4,
                label=f"{label}: predicted")
        a0.plot(fc, [r["late_rate"] - 1.0 for r in rows], color=color, ls="none",
                marker=marker, ms=4, label=f"{label}: observed")
        a1.loglog(fc, [r["final_error"] for r in rows], color=color, marker=marker, ms=4, lw=1.2,
                  label=f"{label}: after trial {study['trials']}")
        a1.loglog(fc, [r["best_error"] for r in rows], color=color, marker=marker, ms=4, lw=0.8,
                  ls=":", mfc="none", label=f"{label}: best trial")
    a0.set_xscale("log")
    a0.set_yscale("symlog", linthresh=1e-3)  # growth of 1e-3 per trial stays visible
    a0.axhline(0.0, color="k", lw=0.6, ls="--")
    a0.set_xlabel("Q-filter cut-off f_c (Hz)")
    a0.set_ylabel("rate per trial - 1 (-, symlog)")
    a0.set_title(f"(a) learning rate per trial, law {study['law']} (> 0: diverging)")
    a0.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)
    a1.set_xlabel("Q-filter cut-off f_c (Hz)")
    a1.set_ylabel("max |e| over the joints (rad)")
    a1.set_title("(b) error left after the trials")
    a1.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2)
    return fig

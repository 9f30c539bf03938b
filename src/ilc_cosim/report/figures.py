"""Figures of a run, drawn from a run directory only (nothing is recomputed).

``paper_figures(run, out_dir)`` writes the figures that correspond to the paper's
figures 8-11 plus the per-iteration error and input curves, as PNG files.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ilc_cosim.atomic import atomic_path
from ilc_cosim.results.run_store import RunData

__all__ = ["paper_figures", "FIGURE_TITLES"]

FIGURE_TITLES = {
    "tracking": "Tracking of each joint at iterations 1, 5, 10 and the last (paper fig. 8)",
    "gains": "kp and kd of each joint over time in the last iteration (paper fig. 9)",
    "tip_path": "Tip path after the last iteration, desired vs both laws (paper fig. 10)",
    "tip_error": "Max |X| and |Y| tip error over the iterations (paper fig. 11)",
    "error_curves": "Max |e| per iteration, every law and signal (log scale)",
    "peak_input": "Peak |u| and |u(t=0)| per iteration",
}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight")
    return path


def paper_figures(run: RunData, out_dir: str | Path) -> dict[str, Path]:
    """Write the figures of ``run`` into ``out_dir``; return ``{key: png path}``."""
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = run.info["signals"]
    tracked, monitor = names["tracked"], names["monitor"]
    outputs, inputs = names["output_names"], names["inputs"]
    laws = run.law_names
    t = run.t
    r = run.r
    paths: dict[str, Path] = {}
    # the trials shown: 1, 5, 10 and the last, of those whose signals the store kept
    shown_of: dict[str, list[int]] = {}
    trials: dict[tuple[str, int], object] = {}
    for law in laws:
        kept = run.kept_iterations(law)
        n_it = len(run.curve(law, tracked[0]))
        shown_of[law] = sorted({i for i in (1, 5, 10, n_it) if i in kept} or set(kept[-1:]))
        for it in shown_of[law]:
            trials[law, it] = run.trial(law, it)
    last = {law: trials[law, shown_of[law][-1]] for law in laws if shown_of[law]}

    # figure 8: tracking at iterations 1, 5, 10, last
    fig, axes = plt.subplots(len(tracked), len(laws), figsize=(5 * len(laws), 2.6 * len(tracked)),
                             squeeze=False, sharex=True)
    for j, law in enumerate(laws):
        shown = shown_of[law]
        for i, name in enumerate(tracked):
            ax = axes[i, j]
            ax.plot(t, r[:, i], "k--", lw=1.5, label="desired")
            col = outputs.index(name)
            for it in shown:
                ax.plot(t, trials[law, it].y[:, col], lw=1, label=f"iteration {it}")
            ax.set_ylabel(f"{name} [rad]")
            ax.set_title(f"{law}: joint {name}", fontsize=9)
            ax.grid(alpha=0.3)
        axes[-1, j].set_xlabel("t [s]")
    axes[0, 0].legend(fontsize=7)
    paths["tracking"] = _save(fig, out / "tracking.png")
    plt.close(fig)

    # figure 9: kp, kd over time in the last iteration
    fig, axes = plt.subplots(len(tracked), 2, figsize=(10, 2.4 * len(tracked)), squeeze=False,
                             sharex=True)
    for law in last:
        kp, kd = last[law].kp, last[law].kd
        for i, name in enumerate(tracked):
            axes[i, 0].plot(t, kp[:, i], lw=1, label=law)
            axes[i, 1].plot(t, kd[:, i], lw=1, label=law)
            axes[i, 0].set_ylabel(f"kp {name}")
            axes[i, 1].set_ylabel(f"kd {name}")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    axes[-1, 0].set_xlabel("t [s]")
    axes[-1, 1].set_xlabel("t [s]")
    paths["gains"] = _save(fig, out / "gains.png")
    plt.close(fig)

    # figure 10: tip path
    if len(monitor) >= 2:
        ix, iy = len(tracked), len(tracked) + 1
        fig, ax = plt.subplots(figsize=(5.5, 5))
        ax.plot(r[:, ix], r[:, iy], "k--", lw=1.5, label="desired")
        for law in last:
            y = last[law].y
            ax.plot(y[:, outputs.index(monitor[0])], y[:, outputs.index(monitor[1])], lw=1,
                    label=f"{law}, iteration {last[law].iteration}")
        ax.set_xlabel(f"{monitor[0]} [m]")
        ax.set_ylabel(f"{monitor[1]} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        paths["tip_path"] = _save(fig, out / "tip_path.png")
        plt.close(fig)

        # figure 11: X and Y error over iterations
        fig, axes = plt.subplots(1, 2, figsize=(10, 3.5))
        for ax, name in zip(axes, monitor[:2], strict=True):
            for law in laws:
                curve = run.curve(law, name)
                ax.semilogy(np.arange(1, len(curve) + 1), curve, "o-", ms=3, label=law)
            ax.set_xlabel("iteration")
            ax.set_ylabel(f"max |e_{name}| [m]")
            ax.grid(alpha=0.3, which="both")
            ax.legend(fontsize=8)
        paths["tip_error"] = _save(fig, out / "tip_error.png")
        plt.close(fig)

    # error curves of every law and signal
    signals = tracked + monitor
    fig, axes = plt.subplots(1, len(signals), figsize=(3.2 * len(signals), 3.2), squeeze=False)
    for ax, name in zip(axes[0], signals, strict=True):
        for j, law in enumerate(laws):  # one colour per law: max solid, rms dotted
            for col, style in (("max_abs_error", "-"), ("rms_error", ":")):
                curve = run.curve(law, name, col)
                ax.semilogy(np.arange(1, len(curve) + 1), curve, style, color=f"C{j % 10}",
                            label=f"{law} {'max' if col.startswith('max') else 'rms'}")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=6)
    paths["error_curves"] = _save(fig, out / "error_curves.png")
    plt.close(fig)

    # peak input per iteration
    fig, axes = plt.subplots(1, len(inputs), figsize=(3.4 * len(inputs), 3.2), squeeze=False)
    for ax, name in zip(axes[0], inputs, strict=True):
        for law in laws:
            rows = sorted((m for m in run.inputs if m["law"] == law and m["input"] == name),
                          key=lambda m: m["iteration"])
            it = [m["iteration"] for m in rows]
            ax.plot(it, [m["peak_abs"] for m in rows], "-", label=f"{law} peak")
            ax.plot(it, [m["start_abs"] for m in rows], "--", label=f"{law} |u(0)|")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("iteration")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=6)
    paths["peak_input"] = _save(fig, out / "peak_input.png")
    plt.close(fig)
    return paths

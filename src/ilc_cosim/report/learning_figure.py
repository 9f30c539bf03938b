"""The predicted-vs-observed learning-rate figure: the master's input changes per trial
(``run.h5``) beside the analysis' prediction (``analysis.json``). Renders only."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ilc_cosim.atomic import atomic_path
from ilc_cosim.results.run_store import RunData

__all__ = ["learning_rate_figure", "LEARNING_TITLE"]

LEARNING_TITLE = ("Learning rate, predicted (dashed: the linearised learning map applied to "
                  "the first observed change) and observed (solid: the co-simulation): the "
                  "change of the stored input per trial, and its ratio from trial to trial")


def _ratios(c: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        r = c[1:] / c[:-1]
    r[~np.isfinite(r)] = np.nan
    return r


def learning_rate_figure(run: RunData, path: str | Path) -> Path | None:
    """Write the figure to ``path``; None when the run holds no input changes."""
    analysis = run.analysis() or {}
    curves = []
    for i, law in enumerate(run.info["laws"]):
        obs = run.learning(law["name"])["input_change"]
        if len(obs) < 2:
            continue
        obs = np.asarray(obs, float)[:-1]  # the last trial makes no change
        pred = (analysis.get("laws", {}).get(law["name"]) or {}).get("predicted_input_change")
        curves.append((law["name"], f"C{i}", obs,
                       None if pred is None else np.asarray(pred, float)[: len(obs)]))
    if not curves or all(len(c[2]) < 2 for c in curves):
        return None
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    fig, (a0, a1) = plt.subplots(1, 2, figsize=(11, 3.8))
    for name, color, obs, pred in curves:
        k = np.arange(1, len(obs) + 1)
        a0.semilogy(k, obs, color=color, lw=1.5, label=f"{name} observed")
        a1.plot(k[:-1], _ratios(obs), color=color, lw=1.5, label=f"{name} observed")
        if pred is not None:
            a0.semilogy(k[: len(pred)], pred, color=color, lw=1.2, ls="--",
                        label=f"{name} predicted")
            a1.plot(k[: len(pred) - 1], _ratios(pred), color=color, lw=1.2, ls="--",
                    label=f"{name} predicted")
    a0.set_xlabel("trial k")
    a0.set_ylabel("||u_ff,k+1 - u_ff,k||_2 (N m)")
    a0.set_title("change of the stored input per trial", fontsize=9)
    a1.axhline(1.0, color="k", lw=0.6, ls=":")
    a1.set_xlabel("trial k")
    a1.set_ylabel("ratio of successive changes (-)")
    a1.set_title("learning rate per trial (< 1: converging)", fontsize=9)
    a0.legend(fontsize=7, loc="best")
    fig.tight_layout()
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return path

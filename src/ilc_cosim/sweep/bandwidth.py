"""The Q-filter trade-off, predicted and observed: for a law and a range of cut-offs, the
growth or decay per trial the learning map predicts, the rate the co-simulation shows, and
the error it settles to (or has reached) after a stated number of trials.

A Q-filter on the stored input removes, every trial, what lies above its cut-off, so the
law learns only below it: the lower the cut-off, the larger the error left above it (the
floor); the higher, the more of the band where the unfiltered law grows is let through
(slow divergence). For a filter whose lifted operator is not a contraction (scipy's
``filtfilt`` with odd padding) the edges of the trial add growth of their own; the study
runs both filter methods so the figure shows it.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Sequence

import numpy as np

from ilc_cosim.analysis.conditions import learning_map_for, linearise_experiment
from ilc_cosim.analysis.growth import transient_growth
from ilc_cosim.config import ExperimentConfig
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning.filters import METHODS, QFilter

__all__ = ["bandwidth_study"]


def _observed(cfg: ExperimentConfig, trials: int) -> dict:
    from ilc_cosim.master.experiment import run_experiment

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lr = run_experiment(dataclasses.replace(cfg, iterations=trials), quiet=True).laws[0]
    errors = np.array([m.max_tracked_error for m in lr.metrics])
    changes = np.array([m.input_change for m in lr.metrics[:-1]])
    # ratios of changes that rounding dominates say nothing (the stored input is exact to
    # ~1e-16 of its size, the first change is of its size): keep changes > 1e-10 x first
    above = changes > 1e-10 * changes[0] if len(changes) else changes.astype(bool)
    n_above = int(np.argmin(above)) if not above.all() else len(changes)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = changes[1:n_above] / changes[:n_above - 1]
    tail = ratios[-max(5, len(ratios) // 5):]
    tail = tail[np.isfinite(tail)]
    peak = max(max(m.peak_input.values()) for m in lr.metrics)
    return {"trials": int(len(errors)), "final_error": float(errors[-1]),
            "best_error": float(np.min(errors)), "best_trial": int(np.argmin(errors)) + 1,
            "late_rate": float(np.median(tail)) if len(tail) else float("nan"),
            "peak_input": float(peak), "verdict": lr.verdict.status}


def bandwidth_study(cfg: ExperimentConfig, law_name: str, cutoffs: Sequence[float], *,
                    trials: int = 150, methods: Sequence[str] = METHODS,
                    horizon: int = 60, order: int = 2) -> dict:
    """Predicted and observed learning rate and error of ``law_name`` for each cut-off
    (Hz) and filter method.

    Returns
    -------
    dict
        ``{"law", "trials", "horizon", "rows": [{"method", "cutoff", "predicted_rate",
        "final_error", "best_error", "best_trial", "late_rate", "peak_input", "verdict"}]}``
        -- JSON-ready. ``predicted_rate`` is the lifted map's settled growth per trial
        over ``horizon`` trials; ``late_rate`` the median ratio of the co-simulation's
        last input changes.
    """
    laws = [law for law in cfg.laws if law.name == law_name]
    if not laws:
        raise ConfigError(f"{cfg.source}: no law named {law_name!r} (have "
                          f"{', '.join(law.name for law in cfg.laws)})")
    bad = [m for m in methods if m not in METHODS]
    if bad or not cutoffs:
        raise ConfigError(f"bandwidth study: expected methods in {METHODS} and at least "
                          f"one cut-off, got {list(methods)} and {list(cutoffs)}")
    le = linearise_experiment(cfg)
    rows = []
    for method in methods:
        for fc in cutoffs:
            law = dataclasses.replace(laws[0], q_filter=QFilter(float(fc), order, method))
            g = transient_growth(learning_map_for(le, law), horizon)
            obs = _observed(dataclasses.replace(cfg, laws=(law,)), trials)
            rows.append({"method": method, "cutoff": float(fc), "predicted_rate": g.rate,
                         **obs})
    return {"law": law_name, "experiment": cfg.name, "trials": trials, "horizon": horizon,
            "rows": rows}

"""Predicted against observed: the linear analysis propagates the first input change the
co-simulation makes, and says what every later change (and its ratio) should be.

The master records, per trial ``k``, ``input_change_k = ||f_{k+1} - f_k||_2`` (the change
its between-trial update made; :class:`~ilc_cosim.master.metrics.TrialMetrics`). The
analysis takes the first one, ``Delta f_1 = f_2 - f_1``, from one co-simulated trial of the
real plant and propagates it with the law's learning map, ``Delta f_{k+1} = T Delta f_k``.
Where the plant behaves like its linearisation the two sequences agree; their ratios
``input_change_{k+1} / input_change_k`` are the learning rate per trial.
"""

from __future__ import annotations

import numpy as np

from ilc_cosim.analysis.conditions import LinearisedExperiment, learning_map_for
from ilc_cosim.analysis.growth import propagate_changes
from ilc_cosim.config import ExperimentConfig
from ilc_cosim.learning.law import LearningLaw
from ilc_cosim.reference import time_grid

__all__ = ["first_input_change", "predicted_input_changes", "change_ratios"]


def first_input_change(config: ExperimentConfig, law: LearningLaw) -> np.ndarray:
    """``f_2 - f_1`` of ``law`` on ``config``'s plant: one co-simulated trial from the zero
    stored input, then the law's update (shape ``(N + 1, n)``)."""
    from ilc_cosim.master.experiment import combined_limits
    from ilc_cosim.master.plant_setup import open_plant
    from ilc_cosim.master.trial import TrialRunner

    cfg = config
    t = time_grid(cfg.trial.duration, cfg.trial.step)
    values, rates = cfg.reference.evaluate(t)
    n = len(cfg.plant.outputs)
    order = [cfg.reference.signal_names.index(nm) for nm in cfg.plant.outputs]
    r, rd = values[:, order], rates[:, order]
    with open_plant(cfg.plant, r0=r[0], rd0=rd[0]) as handle:
        limits = combined_limits(getattr(handle.plant, "input_limits", None),
                                 cfg.plant.input_limits, n)
        runner = TrialRunner(handle.plant, law, r, rd, cfg.trial.step,
                             has_velocity=bool(cfg.plant.velocities), input_limits=limits)
        f1 = np.zeros((len(t), n))
        trial = runner.run(f1, 1)
        return runner.next_input(trial) - f1


def predicted_input_changes(le: LinearisedExperiment, law: LearningLaw,
                            first_change: np.ndarray, n_trials: int) -> np.ndarray:
    """``||Delta f_k||_2``, ``k = 1 .. n_trials``, predicted from ``first_change``."""
    return propagate_changes(learning_map_for(le, law), first_change, n_trials)


def change_ratios(changes: np.ndarray) -> np.ndarray:
    """``changes[k + 1] / changes[k]`` (NaN where a change is 0 or missing)."""
    c = np.asarray(changes, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = c[1:] / c[:-1]
    out[~np.isfinite(out)] = np.nan
    return out

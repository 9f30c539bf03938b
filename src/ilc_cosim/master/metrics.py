"""Per-trial figures of merit: error norms per signal, input peaks, first non-finite value."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ilc_cosim.config import PlantConfig
from ilc_cosim.master.trial import TrialResult

__all__ = ["TrialMetrics", "trial_metrics", "first_nonfinite"]


@dataclass(frozen=True)
class TrialMetrics:
    """Figures of one trial.

    Attributes
    ----------
    iteration : int
    max_abs_error, rms_error : dict[str, float]
        Per tracked and monitored signal (``reference - output``), signal units.
    peak_input, start_input, rms_input : dict[str, float]
        Per input: max |u|, |u(t = 0)| (grows when the plant does not start on the
        reference) and RMS u, input units.
    max_tracked_error : float
        Max |e| over all tracked signals (the stop criterion).
    nonfinite : str or None
        First time and signal that went non-finite, if any.
    failure : str or None
        The FMU failure that ended the trial early, if any.
    saturated : int
        Samples at which an input sat on a plant (actuator) limit.
    input_change : float
        ``||u_ff_next - u_ff||_2`` over the whole trial (all inputs, input units): the
        change the between-trial update made (NaN for the last trial). Its ratio over
        successive trials is the observed learning rate the analysis predicts.
    """

    iteration: int
    max_abs_error: dict[str, float]
    rms_error: dict[str, float]
    peak_input: dict[str, float]
    start_input: dict[str, float]
    rms_input: dict[str, float]
    max_tracked_error: float
    nonfinite: str | None = None
    failure: str | None = None
    saturated: int = 0
    input_change: float = float("nan")


def first_nonfinite(t: np.ndarray, arrays: dict[str, tuple[np.ndarray, tuple[str, ...]]]
                    ) -> str | None:
    """``"t = 1.234 s: signal q2 (y) is nan"`` for the earliest non-finite sample, or None."""
    best: tuple[int, str] | None = None
    for kind, (arr, names) in arrays.items():
        bad = ~np.isfinite(arr)
        if bad.any():
            k = int(np.argmax(bad.any(axis=1)))
            j = int(np.argmax(bad[k]))
            if best is None or k < best[0]:
                best = (k, f"t = {t[k]:.6g} s: {kind} {names[j]} is {arr[k, j]}")
    return best[1] if best else None


def trial_metrics(
    trial: TrialResult, t: np.ndarray, r: np.ndarray, plant: PlantConfig, dt: float
) -> TrialMetrics:
    """Compute the :class:`TrialMetrics` of ``trial``.

    ``r`` holds the tracked references then the monitored ones; ``trial.y`` is ordered
    as ``plant.output_order``. Samples after an FMU failure (NaN rows) are left out of
    the norms.
    """
    n = len(plant.outputs)
    mon = len(plant.monitor)
    rows = slice(None)
    if trial.failure is not None:  # rows up to the first sample the trial did not finish
        done = np.isfinite(trial.y).all(axis=1) & np.isfinite(trial.e).all(axis=1)
        rows = slice(0, int(np.argmin(done)) if not done.all() else len(t))
    y_mon = trial.y[:, n + len(plant.velocities):n + len(plant.velocities) + mon]
    errors = np.hstack([trial.e, r[:, n:n + mon] - y_mon])[rows]
    names = tuple(plant.outputs) + tuple(plant.monitor)
    u = trial.u[rows]
    nonfinite = None
    if trial.failure is None:
        nonfinite = first_nonfinite(t, {
            "output": (trial.y, plant.output_order),
            "input": (trial.u, plant.inputs),
        })
    with np.errstate(invalid="ignore", over="ignore"):
        max_abs = np.max(np.abs(errors), axis=0) if len(errors) else np.full(len(names), np.nan)
        rms = np.sqrt(np.mean(errors**2, axis=0)) if len(errors) else max_abs
        peak = np.max(np.abs(u), axis=0) if len(u) else np.full(n, np.nan)
        urms = np.sqrt(np.mean(u**2, axis=0)) if len(u) else peak
    return TrialMetrics(
        iteration=trial.iteration,
        max_abs_error=dict(zip(names, map(float, max_abs), strict=True)),
        rms_error=dict(zip(names, map(float, rms), strict=True)),
        peak_input=dict(zip(plant.inputs, map(float, peak), strict=True)),
        start_input=dict(zip(plant.inputs, map(float, np.abs(trial.u[0])), strict=True)),
        rms_input=dict(zip(plant.inputs, map(float, urms), strict=True)),
        max_tracked_error=float(np.max(max_abs[:n])) if n else float("nan"),
        nonfinite=nonfinite,
        failure=trial.failure,
    )

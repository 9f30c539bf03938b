"""How a learning map acts over many trials: transient growth, asymptotic rate, and the
predicted sequence of input changes to compare with a co-simulation.

For a non-normal ``T`` (every ILC map on a long trial is far from normal) the spectral
radius says what happens after very many trials, ``||T||_2`` what happens in the next one,
and neither how large the input change gets on the way: that is ``max_k ||T^k||``, the
peak transient amplification. It is estimated here by block power iteration: the
``b`` columns of a random orthonormal ``V`` are pushed through ``T`` and
``sigma_max(T^k V) <= ||T^k||`` is tracked through QR factors (no overflow), for every
``k`` up to the horizon. It is a lower bound (tight when the dominant directions are in
the span, which the iteration itself drives towards); the asymptotic rate is the growth
per trial of that block at the end of the horizon.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ilc_cosim.analysis.learning_map import LearningMap
from ilc_cosim.exceptions import ConfigError

__all__ = ["TransientGrowth", "transient_growth", "propagate_changes"]


@dataclass(frozen=True)
class TransientGrowth:
    """Block power iteration of a learning map over ``horizon`` trials.

    Attributes
    ----------
    amplification : ndarray, shape (horizon,)
        ``a_k``, lower bounds of ``||T^k||_2`` for ``k = 1 .. horizon``.
    peak : float
        ``max_k a_k``.
    peak_trial : int
        The ``k`` where it is reached.
    rate : float
        ``(a_H / a_{H - w})^(1 / w)`` over the last ``w = horizon // 4`` trials: the
        growth (> 1) or decay (< 1) per trial the iteration settles to.
    horizon : int
    block : int
    """

    amplification: np.ndarray
    peak: float
    peak_trial: int
    rate: float
    horizon: int
    block: int

    def to_dict(self) -> dict:
        """JSON-ready summary (the curve subsampled to at most 200 points)."""
        k = np.unique(np.linspace(0, self.horizon - 1, min(self.horizon, 200)).astype(int))
        return {"peak": self.peak, "peak_trial": self.peak_trial, "rate": self.rate,
                "horizon": self.horizon, "block": self.block,
                "trials": (k + 1).tolist(), "amplification": self.amplification[k].tolist()}


def transient_growth(tmap: LearningMap, horizon: int = 60, *, block: int = 6,
                     seed: int = 0, refine: int = 2) -> TransientGrowth:
    """Estimate ``||T^k||`` for ``k = 1 .. horizon`` (see the module docstring).

    The peak is then refined by ``refine`` power iterations on ``(T^k)^T T^k`` at the
    peak trial ``k``, started from the best direction the block found (``2 k`` sweeps per
    iteration); the result stays a lower bound of ``||T^k||``.
    """
    if horizon < 1 or block < 1:
        raise ConfigError(f"transient_growth: expected horizon, block >= 1, got "
                          f"{horizon}, {block}")
    rng = np.random.default_rng(seed)
    b = min(block, tmap.size)
    v0, _ = np.linalg.qr(rng.standard_normal((tmap.size, b)))
    v = v0
    cum = np.eye(b)  # T^k V0 = Q_k cum (cum upper triangular, rescaled)
    log_scale = 0.0
    amp = np.empty(horizon)
    best_cum = cum
    for k in range(horizon):
        w = tmap.apply_active(v.reshape(tmap.active_samples, tmap.nu, b)).reshape(tmap.size, b)
        v, r = np.linalg.qr(w)
        cum = r @ cum
        s = float(np.linalg.norm(cum, 2))
        if not np.isfinite(s) or s == 0.0:
            amp[k:] = np.inf if not np.isfinite(s) else 0.0
            break
        log_scale += np.log(s)
        cum /= s
        amp[k] = np.exp(min(log_scale, 700.0))
        if amp[k] >= np.max(amp[:k + 1]):
            best_cum = cum.copy()
    w_len = max(1, horizon // 4)
    tail = amp[-1] / amp[-1 - w_len] if horizon > w_len and amp[-1 - w_len] > 0 else np.nan
    rate = float(tail ** (1.0 / w_len)) if np.isfinite(tail) else float("inf")
    i = int(np.argmax(amp))
    peak = float(amp[i])
    if refine and np.isfinite(peak) and peak > 0:
        peak = max(peak, _refine(tmap, v0 @ np.linalg.svd(best_cum)[2][0], i + 1, refine))
        amp[i] = peak
    return TransientGrowth(amp, peak, i + 1, rate, horizon, b)


def _refine(tmap: LearningMap, x: np.ndarray, k: int, iterations: int) -> float:
    """Power iteration on ``(T^k)^T T^k`` from ``x``: a lower bound of ``||T^k||_2``."""
    shape = (tmap.active_samples, tmap.nu)
    x = x / np.linalg.norm(x)
    best = 0.0
    for _ in range(iterations):
        y = x.reshape(shape)
        for _ in range(k):
            y = tmap.apply_active(y)
        est = float(np.linalg.norm(y))
        if not np.isfinite(est):
            return best
        best = max(best, est)
        for _ in range(k):
            y = tmap.apply_adjoint_active(y)
        nx = np.linalg.norm(y)
        if nx == 0 or not np.isfinite(nx):
            return best
        x = (y / nx).ravel()
    return best


def propagate_changes(tmap: LearningMap, first_change: np.ndarray, n_trials: int
                      ) -> np.ndarray:
    """``||Delta f_k||_2`` for ``k = 1 .. n_trials`` with ``Delta f_{k+1} = T Delta f_k``.

    ``first_change`` is the observed ``f_2 - f_1`` (shape ``(N + 1, nu)``); the result is
    what the linear analysis predicts for the master's ``input_change`` metric.
    """
    d = np.asarray(first_change, float).reshape(tmap.n_samples, tmap.nu)
    out = np.empty(n_trials)
    for k in range(n_trials):
        out[k] = float(np.linalg.norm(d))
        if k + 1 < n_trials:
            d = tmap.apply(d)
    return out

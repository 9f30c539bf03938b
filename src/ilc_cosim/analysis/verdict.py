"""The convergence verdict of a law: the report object and the assumptions behind it.

A verdict is worded from three figures of the learning map ``T`` (the change of the stored
input from one trial to the next, :mod:`ilc_cosim.analysis.learning_map`):

* ``||T||_2 < 1``: **monotonic** -- the input change shrinks in 2-norm every trial;
* otherwise, the growth per trial that the iteration settles to over the horizon (block
  power iteration, :mod:`ilc_cosim.analysis.growth`) decides: below 1, **converges after
  transient growth** of at most ``max_k ||T^k||`` (the peak, stated with its trial);
  above 1, **diverges** at that rate per trial; within ``MARGINAL`` of 1, **marginal**.

A spectral radius below 1 alone is never reported as convergence: on a long trial the
transient ``max_k ||T^k||`` can exceed any bound a real run survives.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ilc_cosim.learning.gains import SelfLearningGains
from ilc_cosim.learning.law import LearningLaw

__all__ = ["ConvergenceReport", "assumptions_of", "zero_error_gains", "word_verdict",
           "MARGINAL"]

#: |rate - 1| below which a rate is called marginal (no measurable growth or decay)
MARGINAL = 1e-3


def word_verdict(norm_bound: float, rate: float, peak: float, peak_trial: int,
                 horizon: int) -> tuple[str, str]:
    """``(kind, sentence)`` of a verdict; ``kind`` in monotonic / converges / marginal /
    diverges."""
    if np.isfinite(norm_bound) and norm_bound < 1.0:
        return "monotonic", (f"monotonic: the input change contracts every trial "
                             f"(||T||_2 = {norm_bound:.4g} < 1)")
    if not np.isfinite(rate) or rate > 1.0 + MARGINAL:
        return "diverges", (f"diverges: the input change grows by about {rate:.4g} per "
                            f"trial (||T||_2 = {norm_bound:.4g}, peak amplification "
                            f"{peak:.3g} by trial {peak_trial} of {horizon})")
    if rate >= 1.0 - MARGINAL:
        return "marginal", (f"marginal: neither contracts nor grows measurably "
                            f"(rate {rate:.5g} per trial over {horizon} trials, "
                            f"||T||_2 = {norm_bound:.4g})")
    return "converges", (f"converges after transient growth of at most {peak:.3g} "
                         f"(trial {peak_trial}), then by {rate:.4g} per trial "
                         f"(||T||_2 = {norm_bound:.4g} > 1: not monotonic)")


@dataclass(frozen=True)
class ConvergenceReport:
    """The convergence verdict of one law.

    Attributes
    ----------
    law, mode : str
        Law name and feedback mode.
    spectral_radius : float
        ``rho(T)``: exact from the diagonal blocks when ``T`` is block triangular (no
        Q-filter, lead <= 1); otherwise NaN (see ``growth_rate``).
    norm_bound : float
        ``||T||_2`` (matrix-free ARPACK estimate for long trials): the largest factor by
        which one trial can multiply the input change.
    converges : bool
        The verdict is ``monotonic`` or ``converges``.
    monotonic : bool
        ``norm_bound < 1``.
    predicted_contraction : float
        ``norm_bound`` (kept for readers of earlier analysis files).
    linearisation : str
        What was linearised about, and how.
    assumptions : tuple of str
    asymptotic_rate : float
        ``max_w rho(T(e^{jw dt}))`` of the frozen-time symbol along the trajectory
        (:func:`~ilc_cosim.analysis.frequency.learning_symbol_rate`).
    growth_rate : float
        Growth per trial at the end of the block power iteration (the rate the verdict
        uses); NaN when not computed.
    transient : dict or None
        :meth:`~ilc_cosim.analysis.growth.TransientGrowth.to_dict`.
    verdict : str
        ``monotonic``, ``converges``, ``marginal`` or ``diverges``.
    verdict_text : str
        The verdict as a sentence with its figures.
    along_trial : dict or None
        Self-learning laws: the same figures with the incremental gains of the law's
        per-step function evaluated along a recorded trial (time-varying, including the
        ``kd'(e) de`` cross term), and how far those gains leave the box of eq. 3-4.
    frequency : dict or None
        ``sigma_max(S)`` summary of in-trial feedback at the first sample (LTI).
    mismatch : dict or None
        Model-based laws: the mismatch figures
        (:class:`~ilc_cosim.analysis.model_based.MismatchCondition`).
    curves : dict of ndarray
        For the figures: ``omega`` and ``symbol`` (the symbol's radius over frequency),
        ``sensitivity``, ``amplification`` (``||T^k||`` estimates), ``t``.
    """

    law: str
    mode: str
    spectral_radius: float
    norm_bound: float
    converges: bool
    monotonic: bool
    predicted_contraction: float
    linearisation: str
    assumptions: tuple[str, ...]
    asymptotic_rate: float = float("nan")
    growth_rate: float = float("nan")
    transient: dict | None = None
    verdict: str = ""
    verdict_text: str = ""
    along_trial: dict | None = None
    frequency: dict | None = None
    mismatch: dict | None = None
    curves: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (curves summarised, not included)."""
        def num(v: float) -> float | None:
            return float(v) if v is not None and np.isfinite(v) else None

        return {
            "law": self.law, "mode": self.mode,
            "spectral_radius": num(self.spectral_radius), "norm_bound": num(self.norm_bound),
            "converges": self.converges, "monotonic": self.monotonic,
            "predicted_contraction": num(self.predicted_contraction),
            "asymptotic_rate": num(self.asymptotic_rate),
            "growth_rate": num(self.growth_rate),
            "transient": self.transient, "verdict": self.verdict,
            "verdict_text": self.verdict_text, "along_trial": self.along_trial,
            "linearisation": self.linearisation, "assumptions": list(self.assumptions),
            "frequency": self.frequency, "mismatch": self.mismatch,
        }


def zero_error_gains(law: LearningLaw, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Incremental gains ``d(kp(e) e)/de`` and ``d(kd(e) de)/d(de)`` at zero error, shape (n,)."""
    jac = law.increment_jacobians(n)
    dp, dd = (np.diag(np.asarray(m)) for m in jac(np.zeros(n), np.zeros(n)))
    return dp.copy(), dd.copy()


def assumptions_of(law: LearningLaw) -> list[str]:
    """The modelling assumptions behind a linear convergence verdict of ``law``."""
    out = [
        "linear: the plant is replaced by its LTV linearisation along the reference "
        "(valid near the converged trajectory)",
        "map of the stored input f on all N + 1 samples (2-norm in input units, inputs "
        "unweighted); the error at t_0 depends on no input (a non-zero initial error is a "
        "constant per-trial forcing, not part of T)",
    ]
    if isinstance(law.gains, SelfLearningGains):
        out.append("self-learning gains: incremental gains d(kp(e)e + kd(e)de)/d(e, de) at "
                   "e = 0 (the verdict), and along a recorded trial when one is given")
    if law.q_filter is not None:
        out.append(f"Q-filter modelled exactly ({law.q_filter.method}, "
                   f"{law.q_filter.cutoff:g} Hz, order {law.q_filter.order})")
    if law.forgetting:
        out.append(f"forgetting factor {law.forgetting:g} modelled")
    if law.lead:
        out.append(f"lead of {law.lead} sample(s) modelled (the tail repeats the last sample)")
    if law.input_limit is not None:
        out.append("the law's input saturation is nonlinear and NOT modelled (assumed "
                   "inactive; a run reports the samples where it was active)")
    return out

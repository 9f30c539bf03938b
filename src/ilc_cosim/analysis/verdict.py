"""The convergence verdict of a law: report objects and the assumptions behind them."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ilc_cosim.learning.gains import SelfLearningGains
from ilc_cosim.learning.law import LearningLaw

__all__ = ["ConvergenceReport", "WorstCase", "assumptions_of", "zero_error_gains"]


@dataclass(frozen=True)
class WorstCase:
    """Convergence over the whole gain box of a self-learning law (frozen gains).

    Attributes
    ----------
    converges : bool
        ``rho(T) < 1`` at every corner and grid point of ``[kp_min, kp_max] x [kd_min,
        kd_max]``.
    monotonic : bool
        ``||T||_2 < 1`` at every corner (norms are computed at the corners only).
    worst_corner : str
        The corner with the largest ``(rho, ||T||)``, e.g. ``"kp_max,kd_min"``.
    corners : tuple of dict
        ``{"corner", "kp", "kd", "spectral_radius", "norm_bound"}`` per corner.
    grid_max_spectral_radius : float
        Largest ``rho(T)`` over the grid.
    """

    converges: bool
    monotonic: bool
    worst_corner: str
    corners: tuple[dict, ...]
    grid_max_spectral_radius: float

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return {
            "converges": self.converges, "monotonic": self.monotonic,
            "worst_corner": self.worst_corner, "corners": list(self.corners),
            "grid_max_spectral_radius": self.grid_max_spectral_radius,
        }


@dataclass(frozen=True)
class ConvergenceReport:
    """The convergence verdict of one law.

    Attributes
    ----------
    law, mode : str
        Law name and feedback mode.
    spectral_radius : float
        ``rho(T)`` from the diagonal blocks (exact).
    norm_bound : float
        ``||T||_2`` (matrix-free ARPACK estimate for long trials).
    converges : bool
        ``spectral_radius < 1``.
    monotonic : bool
        ``norm_bound < 1``: the learned input (and, for SISO LTI plants, the error) shrinks
        in 2-norm every trial.
    predicted_contraction : float
        ``||T||_2`` of the operator restricted to the learnable samples (inputs
        ``u_0 .. u_{N-1}``; the error at ``t_0`` is a fixed point and the input at ``t_N``
        is never applied). Chosen over ``rho`` because ``rho`` of a finite lifted system
        is set by the diagonal blocks alone and says nothing about the first tens of
        trials, while ``||T||_2`` is a guaranteed, attained per-iteration factor.
    linearisation : str
        What was linearised about, and how.
    assumptions : tuple of str
    worst_case : WorstCase or None
        For self-learning laws, the verdict over the whole gain box.
    asymptotic_rate : float
        ``max_t max_w rho(T_t(e^{jw dt}))`` of the frozen-time LTI symbols along the
        trajectory (:func:`frozen_symbol_rate`): the growth/decay factor per trial that an
        error component settles to over the tens of iterations of an experiment on a long
        trial (the 3R arm's current-trial PD: observed 1.27 in simulation, see tests/docs).
    frequency : dict or None
        For current/both modes: ``sigma_max(S)`` summary at the first sample (LTI).
    curves : dict of ndarray
        ``t`` and ``block_radii`` (radius of each diagonal block over time), and
        ``omega``, ``sensitivity`` when ``frequency`` is set (for the figures).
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
    worst_case: WorstCase | None = None
    asymptotic_rate: float = float("nan")
    frequency: dict | None = None
    curves: dict[str, np.ndarray] = field(default_factory=dict, repr=False)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form (arrays summarised, not included)."""
        radii = self.curves.get("block_radii")
        return {
            "law": self.law, "mode": self.mode,
            "spectral_radius": self.spectral_radius, "norm_bound": self.norm_bound,
            "converges": self.converges, "monotonic": self.monotonic,
            "predicted_contraction": self.predicted_contraction,
            "asymptotic_rate": self.asymptotic_rate,
            "linearisation": self.linearisation, "assumptions": list(self.assumptions),
            "worst_case": None if self.worst_case is None else self.worst_case.to_dict(),
            "frequency": self.frequency,
            "block_radius_min": None if radii is None else float(np.min(radii)),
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
        "the error at t_0 is a fixed point (no input reaches it) and is excluded; a "
        "non-zero initial error adds a constant per-trial forcing",
        "operator on the learnable inputs u_0..u_{N-1} (2-norm in input units, joints "
        "unweighted); the error follows as z = -G u",
    ]
    if isinstance(law.gains, SelfLearningGains):
        out.append("self-learning gains: incremental gains d(kp(e)e+kd(e)de)/d(e,de) at "
                   "e = 0, de = 0; worst case with frozen gains over the secant-gain box")
    if law.forgetting:
        out.append(f"forgetting factor {law.forgetting:g} is NOT modelled")
    if law.q_filter is not None:
        out.append("the Q-filter is NOT modelled")
    if law.input_limit is not None:
        out.append("input saturation is NOT modelled (assumed inactive)")
    return out

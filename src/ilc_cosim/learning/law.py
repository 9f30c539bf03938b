"""PD-type iterative learning laws: fixed-gain PD-ILC and the paper's self-learning PD-ILC.

A law is a frozen object: gains (fixed or error-dependent), a feedback mode and the
standard options (Q-filter, forgetting factor, input limits). Its parts:

* the **per-step part**, applied at every communication point of a trial::

      u(t_k) = sat( u_ff(t_k) + [mode in {current, both}] * (kp(e) e + kd(e) de) )

  where ``e``, ``de`` are the error and error rate of the trial being run;
* the **between-trial update** of the stored (feed-forward) input::

      u_ff_next = Q( (1 - forgetting) * u_applied
                     + [mode in {previous, both}] * (kp(e) e + kd(e) de)(t + lead) )

  with ``e``, ``de`` the error of the trial just finished and ``Q`` an optional
  zero-phase low-pass filter.

``mode="current"`` is the paper's law (equations 1, 2, 5): ``u_{k+1} = u_k + kp e_{k+1} +
kd de_{k+1}`` with the stored signal the whole applied input. ``mode="previous"`` is the
offline Arimoto-type law ``u_{k+1} = u_k + kp e_k + kd de_k``; ``mode="both"`` is the
open-closed-loop law combining both with the same gains.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import casadi as ca
import numpy as np

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning.filters import QFilter
from ilc_cosim.learning.gains import FixedGains, GainFunction, SelfLearningGains, as_gain_tuple

__all__ = ["LearningLaw", "FEEDBACK_MODES"]

FEEDBACK_MODES = ("current", "previous", "both")
Mode = Literal["current", "previous", "both"]


@dataclass(frozen=True)
class LearningLaw:
    """A PD-type iterative learning law.

    Parameters
    ----------
    name : str
        Identifier used in results and reports (e.g. ``"pd"``, ``"self_learning"``).
    gains : FixedGains or SelfLearningGains
        The gain function.
    mode : {"current", "previous", "both"}
        Where the PD term acts: inside the trial being run (the paper), between trials
        on the previous trial's error, or both.
    lead : int
        Samples of lead of the previous-trial error (``e_k(t + lead*dt)``); 0 or 1.
        Only used by the ``previous`` and ``both`` modes.
    forgetting : float
        Forgetting factor in ``[0, 1)``: the stored input is scaled by ``1 - forgetting``.
    q_filter : QFilter or None
        Zero-phase low-pass filter applied to the stored input between trials.
    input_limit : tuple of float or None
        Symmetric saturation ``|u_i| <= input_limit_i`` of the applied input (input units).
    """

    name: str
    gains: GainFunction
    mode: Mode = "current"
    lead: int = 0
    forgetting: float = 0.0
    q_filter: QFilter | None = None
    input_limit: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise ConfigError(f"law name: expected an identifier, got {self.name!r}")
        if not isinstance(self.gains, (FixedGains, SelfLearningGains)):
            raise ConfigError(
                f"law {self.name!r}: gains must be FixedGains or SelfLearningGains, "
                f"got {type(self.gains).__name__}"
            )
        if self.mode not in FEEDBACK_MODES:
            raise ConfigError(
                f"law {self.name!r}: mode expected one of {FEEDBACK_MODES}, got {self.mode!r}"
            )
        if self.lead not in (0, 1) or isinstance(self.lead, bool):
            raise ConfigError(f"law {self.name!r}: lead expected 0 or 1, got {self.lead!r}")
        f = self.forgetting
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not (
            math.isfinite(f) and 0.0 <= f < 1.0
        ):
            raise ConfigError(f"law {self.name!r}: forgetting expected in [0, 1), got {f!r}")
        if self.input_limit is not None:
            limit = as_gain_tuple("input_limit", self.input_limit, positive=True)
            object.__setattr__(self, "input_limit", limit)

    # -- symbolic definition -----------------------------------------------------------
    def pd_term(self, e: ca.SX, de: ca.SX) -> ca.SX:
        """``kp(e) * e + kd(e) * de`` (elementwise), the learning/feedback increment."""
        kp, kd = self.gains.expressions(e)
        return kp * e + kd * de

    def _saturate(self, u: ca.SX) -> ca.SX:
        if self.input_limit is None:
            return u
        n = u.shape[0]
        lim = ca.DM(list(self.input_limit) * (n if len(self.input_limit) == 1 else 1))
        return ca.fmin(ca.fmax(u, -lim), lim)

    @property
    def acts_in_trial(self) -> bool:
        """Whether the PD term acts inside the trial (current-trial feedback)."""
        return self.mode in ("current", "both")

    @property
    def learns_between_trials(self) -> bool:
        """Whether the previous trial's error updates the stored input."""
        return self.mode in ("previous", "both")

    def check_size(self, n: int) -> None:
        """Raise :class:`ConfigError` unless every per-signal parameter fits ``n`` signals."""
        sizes = dict(self.gains.lengths)
        if self.input_limit is not None:
            sizes["input_limit"] = len(self.input_limit)
        for param, size in sizes.items():
            if size not in (1, n):
                raise ConfigError(
                    f"law {self.name!r}: {param} needs 1 or {n} values "
                    f"(one per tracked signal), got {size}"
                )

    def step_function(self, n: int) -> ca.Function:
        """The per-step part ``(u_ff, e, de) -> (u, kp, kd)`` for ``n`` tracked signals.

        ``kp`` and ``kd`` are the gains the law takes at this error (recorded for the
        paper's figure 9).
        """
        self.check_size(n)
        u_ff, e, de = ca.SX.sym("u_ff", n), ca.SX.sym("e", n), ca.SX.sym("de", n)
        kp, kd = self.gains.expressions(e)
        u = u_ff + (kp * e + kd * de if self.acts_in_trial else 0)
        return ca.Function(
            f"law_{self.name}",
            [u_ff, e, de],
            [self._saturate(u), kp, kd],
            ["u_ff", "e", "de"],
            ["u", "kp", "kd"],
        )

    def increment_jacobians(self, n: int) -> ca.Function:
        """``(e, de) -> (d inc/d e, d inc/d de)`` of ``inc = kp(e) e + kd(e) de``.

        The incremental gains used by the convergence analysis: for the self-learning law
        ``d(kp(e) e)/de = kp(e) + kp'(e) e`` and the derivative term adds ``kd'(e) de``.
        Both are diagonal ``(n, n)`` matrices.
        """
        self.check_size(n)
        e, de = ca.SX.sym("e", n), ca.SX.sym("de", n)
        inc = self.pd_term(e, de)
        return ca.Function(
            f"law_{self.name}_jac",
            [e, de],
            [ca.jacobian(inc, e), ca.jacobian(inc, de)],
            ["e", "de"],
            ["dinc_de", "dinc_dde"],
        )

    # -- between trials --------------------------------------------------------------
    def update(
        self,
        u_applied: np.ndarray,
        e: np.ndarray,
        de: np.ndarray,
        dt: float,
        increment: ca.Function | None = None,
    ) -> np.ndarray:
        """The stored input for the next trial.

        Parameters
        ----------
        u_applied : ndarray, shape (n_samples, n)
            The input applied in the trial just finished.
        e, de : ndarray, shape (n_samples, n)
            Its error and error rate.
        dt : float
            Communication step, s (used by the Q-filter).
        increment : casadi.Function or None
            A mapped ``pd_term`` function (cached by the caller), built if ``None``.

        Returns
        -------
        ndarray, shape (n_samples, n)
        """
        n_samples, n = u_applied.shape
        u_next = (1.0 - self.forgetting) * u_applied
        if self.learns_between_trials:
            if increment is None:
                increment = self.increment_function(n, n_samples)
            inc = np.asarray(increment(e.T, de.T)).T
            if self.lead:
                inc = np.vstack([inc[1:], inc[-1:]])
            u_next = u_next + inc
        if self.q_filter is not None:
            u_next = self.q_filter.apply(u_next, dt)
        if self.input_limit is not None:
            lim = np.broadcast_to(np.asarray(self.input_limit), (n,))
            u_next = np.clip(u_next, -lim, lim)
        return u_next

    def increment_function(self, n: int, n_samples: int) -> ca.Function:
        """``pd_term`` mapped over ``n_samples`` columns: ``(E, dE) -> inc`` (n x n_samples)."""
        self.check_size(n)
        e, de = ca.SX.sym("e", n), ca.SX.sym("de", n)
        f = ca.Function(f"inc_{self.name}", [e, de], [self.pd_term(e, de)])
        return f.map(n_samples)

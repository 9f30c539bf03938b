"""PD-type iterative learning laws: fixed-gain PD-ILC and the paper's self-learning PD-ILC.

A law is a frozen object: gains (fixed or error-dependent), a feedback mode and the
standard options (Q-filter, forgetting factor, input limits). Its parts:

* the **per-step part**, applied at every communication point of a trial::

      u(t_k) = sat( u_ff(t_k) + c(e, de) )

  with the in-trial term ``c = kp(e) e + kd(e) de`` in the modes ``current`` and
  ``both``, ``c = Kp_fb e + Kd_fb de`` (the fixed ``feedback`` gains) in the mode
  ``parallel``, and ``c = 0`` in the mode ``previous``; ``e``, ``de`` are the error and
  error rate of the trial being run and ``sat`` the law's ``input_limit`` (and the
  plant's actuator limits, passed in by the master);
* the **between-trial update** of the stored (feed-forward) input::

      u_ff_next = Q( (1 - forgetting) * s
                     + [mode in {previous, both, parallel}] * (kp(e) e + kd(e) de)(t + lead) )

  with ``s`` the input that was applied (modes ``current``, ``both``, ``previous``: the
  in-trial term is stored and learned from) or the stored feed-forward ``u_ff`` itself
  (mode ``parallel``: the feedback is not stored), ``e``, ``de`` the error of the trial
  just finished, shifted ``lead`` samples earlier (the tail repeats the last sample), and
  ``Q`` an optional zero-phase low-pass filter.

``mode="current"`` is the paper's law (equations 1, 2, 5): ``u_{k+1} = u_k + kp e_{k+1} +
kd de_{k+1}`` with the stored signal the whole applied input. ``mode="previous"`` is the
offline Arimoto-type law ``u_{k+1} = u_k + kp e_k + kd de_k``; ``mode="both"`` is the
open-closed-loop law combining both with the same gains. ``mode="parallel"`` is the
standard architecture of industrial ILC: a fixed PD feedback acts in every trial but is
not stored, and the feed-forward learns from the previous trial with a phase lead, under
a Q-filter that acts on the learned part only.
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
from ilc_cosim.learning.model_based import ModelBasedUpdate

__all__ = ["LearningLaw", "FEEDBACK_MODES"]

FEEDBACK_MODES = ("current", "previous", "both", "parallel")
Mode = Literal["current", "previous", "both", "parallel"]
_MAX_LEAD = 100_000


@dataclass(frozen=True)
class LearningLaw:
    """A PD-type iterative learning law.

    Parameters
    ----------
    name : str
        Identifier used in results and reports (e.g. ``"pd"``, ``"self_learning"``).
    gains : FixedGains or SelfLearningGains
        The gain function.
    mode : {"current", "previous", "both", "parallel"}
        Where the PD term acts: inside the trial being run (the paper), between trials
        on the previous trial's error, or both; ``parallel``: between trials, with the
        fixed ``feedback`` acting in the trial without being stored.
    lead : int
        Samples of lead of the previous-trial error (``e_k(t + lead*dt)``), >= 0.
        Only used by the ``previous``, ``both`` and ``parallel`` modes.
    forgetting : float
        Forgetting factor in ``[0, 1)``: the stored input is scaled by ``1 - forgetting``.
    q_filter : QFilter or None
        Zero-phase low-pass filter applied to the stored input between trials.
    input_limit : tuple of float or None
        Symmetric saturation ``|u_i| <= input_limit_i`` of the applied input (input units).
    feedback : FixedGains or None
        Mode ``parallel`` only (and required there): the in-trial PD feedback
        ``Kp_fb e + Kd_fb de``, applied but not stored.
    model_based : ModelBasedUpdate or None
        A model-based between-trial update (gradient, norm-optimal, Newton;
        :mod:`ilc_cosim.learning.model_based`) in place of the PD increment; the master
        runs it through a learner. Needs mode ``previous`` (no in-trial term) or
        ``parallel`` (fixed feedback, closed-loop model), zero ``gains``, no lead and no
        forgetting.
    """

    name: str
    gains: GainFunction
    mode: Mode = "current"
    lead: int = 0
    forgetting: float = 0.0
    q_filter: QFilter | None = None
    input_limit: tuple[float, ...] | None = None
    feedback: FixedGains | None = None
    model_based: ModelBasedUpdate | None = None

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
        if (isinstance(self.lead, bool) or not isinstance(self.lead, int)
                or not 0 <= self.lead <= _MAX_LEAD):
            raise ConfigError(f"law {self.name!r}: lead expected an integer number of samples "
                              f"in 0..{_MAX_LEAD}, got {self.lead!r}")
        if self.mode == "parallel":
            if not isinstance(self.feedback, FixedGains):
                raise ConfigError(f"law {self.name!r}: mode 'parallel' needs fixed feedback "
                                  f"gains (feedback = FixedGains(kp, kd)), got {self.feedback!r}")
        elif self.feedback is not None:
            raise ConfigError(f"law {self.name!r}: feedback gains are only used by mode "
                              f"'parallel', got mode {self.mode!r}")
        f = self.forgetting
        if isinstance(f, bool) or not isinstance(f, (int, float)) or not (
            math.isfinite(f) and 0.0 <= f < 1.0
        ):
            raise ConfigError(f"law {self.name!r}: forgetting expected in [0, 1), got {f!r}")
        if self.input_limit is not None:
            limit = as_gain_tuple("input_limit", self.input_limit, positive=True)
            object.__setattr__(self, "input_limit", limit)
        if self.model_based is not None:
            self._check_model_based()

    def _check_model_based(self) -> None:
        if not isinstance(self.model_based, ModelBasedUpdate):
            raise ConfigError(f"law {self.name!r}: model_based must be a ModelBasedUpdate, "
                              f"got {type(self.model_based).__name__}")
        if self.mode not in ("previous", "parallel"):
            raise ConfigError(f"law {self.name!r}: a model-based law acts between trials: mode "
                              f"expected 'previous' or 'parallel' (with feedback), got "
                              f"{self.mode!r}")
        if not (isinstance(self.gains, FixedGains)
                and not any(self.gains.kp) and not any(self.gains.kd)):
            raise ConfigError(f"law {self.name!r}: a model-based law has no PD learning "
                              "gains (expected FixedGains(0, 0))")
        if self.lead or self.forgetting:
            raise ConfigError(f"law {self.name!r}: lead and forgetting are not used by a "
                              "model-based law (expected 0)")

    @property
    def type_name(self) -> str:
        """The law's ``type`` in an experiment file: ``pd``, ``self_learning`` or the
        model-based kind (``gradient``, ``norm_optimal``, ``newton``)."""
        if self.model_based is not None:
            return self.model_based.kind
        return "self_learning" if isinstance(self.gains, SelfLearningGains) else "pd"

    # -- symbolic definition -----------------------------------------------------------
    def pd_term(self, e: ca.SX, de: ca.SX) -> ca.SX:
        """``kp(e) * e + kd(e) * de`` (elementwise), the learning/feedback increment."""
        kp, kd = self.gains.expressions(e)
        return kp * e + kd * de

    def in_trial_term(self, e: ca.SX, de: ca.SX) -> ca.SX | float:
        """What acts inside the trial: the law's PD term (``current``, ``both``), the fixed
        feedback (``parallel``) or nothing (``previous``)."""
        if self.mode == "parallel":
            kp, kd = self.feedback.expressions(e)
            return kp * e + kd * de
        if self.mode in ("current", "both"):
            return self.pd_term(e, de)
        return 0

    def _saturate(self, u: ca.SX, plant_limits: tuple | None = None) -> ca.SX:
        n = u.shape[0]
        if self.input_limit is not None:
            lim = ca.DM(list(self.input_limit) * (n if len(self.input_limit) == 1 else 1))
            u = ca.fmin(ca.fmax(u, -lim), lim)
        if plant_limits is not None:
            lo, hi = (np.broadcast_to(np.asarray(v, float), (n,)) for v in plant_limits)
            if np.any(np.isfinite(lo)):
                u = ca.fmax(u, ca.DM(np.where(np.isfinite(lo), lo, -1e300)))
            if np.any(np.isfinite(hi)):
                u = ca.fmin(u, ca.DM(np.where(np.isfinite(hi), hi, 1e300)))
        return u

    @property
    def acts_in_trial(self) -> bool:
        """Whether a feedback term acts inside the trial."""
        return self.mode in ("current", "both", "parallel")

    @property
    def learns_between_trials(self) -> bool:
        """Whether the previous trial's error updates the stored input."""
        return self.mode in ("previous", "both", "parallel")

    @property
    def stores_applied_input(self) -> bool:
        """Whether the next stored input starts from the applied input (the in-trial term
        is learned from) rather than from the stored feed-forward (mode ``parallel``)."""
        return self.mode != "parallel"

    def check_size(self, n: int) -> None:
        """Raise :class:`ConfigError` unless every per-signal parameter fits ``n`` signals."""
        sizes = dict(self.gains.lengths)
        if self.feedback is not None:
            sizes.update({f"feedback.{k}": v for k, v in self.feedback.lengths.items()})
        if self.input_limit is not None:
            sizes["input_limit"] = len(self.input_limit)
        if self.model_based is not None:
            self.model_based.check_size(n, f"law {self.name!r}")
        for param, size in sizes.items():
            if size not in (1, n):
                raise ConfigError(
                    f"law {self.name!r}: {param} needs 1 or {n} values "
                    f"(one per tracked signal), got {size}"
                )

    def step_function(self, n: int, plant_limits: tuple | None = None) -> ca.Function:
        """The per-step part ``(u_ff, e, de) -> (u, kp, kd)`` for ``n`` tracked signals.

        ``kp`` and ``kd`` are the gains the law's gain function takes at this error
        (recorded for the paper's figure 9). ``plant_limits = (lo, hi)`` (per input, may
        be infinite) are the plant's actuator limits: the applied input is clipped into
        them, inside the same compiled function.
        """
        self.check_size(n)
        u_ff, e, de = ca.SX.sym("u_ff", n), ca.SX.sym("e", n), ca.SX.sym("de", n)
        kp, kd = self.gains.expressions(e)
        u = u_ff + self.in_trial_term(e, de)
        return ca.Function(
            f"law_{self.name}",
            [u_ff, e, de],
            [self._saturate(u, plant_limits), kp, kd],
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
        u_ff: np.ndarray | None = None,
    ) -> np.ndarray:
        """The stored input for the next trial.

        Parameters
        ----------
        u_applied : ndarray, shape (n_samples, n)
            The input applied in the trial just finished.
        u_ff : ndarray, shape (n_samples, n) or None
            The stored input of that trial; required by mode ``parallel`` (which learns
            on it instead of on the applied input).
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
        if self.model_based is not None:
            raise ConfigError(f"law {self.name!r}: a model-based update runs in the master's "
                              "learner (ilc_cosim.master.model_learning), not in update()")
        n_samples, n = u_applied.shape
        if self.stores_applied_input:
            base = u_applied
        elif u_ff is None:
            raise ConfigError(f"law {self.name!r}: mode 'parallel' learns on the stored input; "
                              "pass u_ff to update()")
        else:
            base = u_ff
        u_next = (1.0 - self.forgetting) * base
        if self.learns_between_trials:
            if increment is None:
                increment = self.increment_function(n, n_samples)
            inc = np.asarray(increment(e.T, de.T)).T
            if self.lead:
                shift = min(self.lead, n_samples - 1)
                inc = np.vstack([inc[shift:], np.repeat(inc[-1:], shift, axis=0)])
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

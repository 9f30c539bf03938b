"""Model-based between-trial updates: gradient, norm-optimal and Newton (inverse-model) ILC.

A model-based law is a :class:`~ilc_cosim.learning.LearningLaw` whose between-trial update
is replaced by one of these, described by the small frozen :class:`ModelBasedUpdate`
(what the TOML says); the heavy state (the linearisation, Riccati gains, an identified
lifted plant) lives in the *learner* the master builds once per law
(:mod:`ilc_cosim.master.model_learning`). With the lifted plant ``G`` of the model (inputs
held over the steps ``0 .. N-1`` to the learning signal at the samples ``1 .. N``), the
error ``e_k`` of trial ``k`` (reference - output: tracked positions, optionally rates) and
``W``, ``R``, ``S`` diagonal weights::

    gradient       u_{k+1} = P( u_k + beta G^T W e_k )           (P: projection on limits)
    norm_optimal   u_{k+1} = argmin ||e_{k+1}||_W^2 + ||u_{k+1} - u_k||_R^2 + ||u_{k+1}||_S^2
                           = u_k + (G^T W G + R + S)^{-1} (G^T W e_k - S u_k)
    newton         the same solve with ``G`` re-linearised along the last trial and a small
                   regularisation ``R`` (Gauss-Newton / inverse model).

``u_k`` is the applied input (mode ``previous``) or the stored feed-forward (mode
``parallel``: a fixed PD feedback acts in every trial, and the model is the closed loop).
The input at the last sample ``t_N`` acts on nothing; the update holds ``u_{N-1}`` there.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning.gains import as_gain_tuple

__all__ = ["ModelBasedUpdate", "MODEL_BASED_KINDS", "MODEL_SOURCES"]

MODEL_BASED_KINDS = ("gradient", "norm_optimal", "newton")
MODEL_SOURCES = ("reference", "last_trial", "identified")
IDENTIFY_METHODS = ("auto", "state", "pulse")

#: default input weight R per kind, 1/(input unit)^2: norm-optimal trades speed for
#: robustness; Newton only regularises (the smallest singular values of the lifted arm are
#: ~1e-7 rad/(N m), so 1e-16 leaves them essentially unregularised while keeping the
#: Riccati recursion well posed)
_DEFAULT_R = {"gradient": 0.0, "norm_optimal": 1e-14, "newton": 1e-20}


@dataclass(frozen=True)
class ModelBasedUpdate:
    """What a model-based law does between trials (see the module docstring).

    Parameters
    ----------
    kind : {"gradient", "norm_optimal", "newton"}
    model : {"reference", "last_trial", "identified"} or None
        The linearisation the update uses: the exact CasADi model along the reference
        (computed once), along the last trial (re-linearised every trial), or the lifted
        plant of the (third-party) plant identified by central differences before the
        first trial. Default: ``last_trial`` for ``newton``, else ``reference``.
    weights : tuple of float
        ``W`` on the tracked position errors, one value or one per signal, 1/unit^2
        (1/rad^2 for the arm), > 0.
    rate_weights : tuple of float or None
        ``W`` on the error rates (needs velocity outputs); None: positions only.
    input_weights : tuple of float or None
        ``R`` on the input change, 1/(input unit)^2 (N m for the arm), >= 0; default per
        kind (``1e-8`` norm-optimal, ``1e-16`` Newton; unused by ``gradient``).
    input_penalty : tuple of float or None
        ``S`` on the input itself (norm-optimal, Newton), >= 0; None: none.
    step : float or None
        Gradient step ``beta`` (> 0); None: ``1 / ||W^(1/2) G||_2^2`` estimated by power
        iteration on the model.
    model_parameters : Mapping[str, float]
        Parameters of the law's model that differ from the plant's (a deliberately wrong
        model, e.g. ``m_pl = 0`` while the plant carries 2 kg).
    identification : {"auto", "state", "pulse"}
        Method of the identification (``model = "identified"``).
    """

    kind: str
    model: str | None = None
    weights: tuple[float, ...] = (1.0,)
    rate_weights: tuple[float, ...] | None = None
    input_weights: tuple[float, ...] | None = None
    input_penalty: tuple[float, ...] | None = None
    step: float | None = None
    model_parameters: Mapping[str, float] = field(default_factory=dict)
    identification: str = "auto"

    def __post_init__(self) -> None:
        if self.kind not in MODEL_BASED_KINDS:
            raise ConfigError(f"type: expected one of {', '.join(MODEL_BASED_KINDS)}, "
                              f"got {self.kind!r}")
        model = self.model if self.model is not None else (
            "last_trial" if self.kind == "newton" else "reference")
        if model not in MODEL_SOURCES:
            raise ConfigError(f"model: expected one of {', '.join(MODEL_SOURCES)}, got {model!r}")
        if self.kind == "newton" and model != "last_trial":
            raise ConfigError(f"model: newton re-linearises along the last trial, so it needs "
                              f"model = 'last_trial', got {model!r}")
        object.__setattr__(self, "model", model)
        object.__setattr__(self, "weights", as_gain_tuple("weights", self.weights, positive=True))
        for key, positive in (("rate_weights", False), ("input_penalty", False)):
            if getattr(self, key) is not None:
                object.__setattr__(self, key, as_gain_tuple(key, getattr(self, key),
                                                            positive=positive))
        if self.kind == "gradient" and self.input_weights is not None:
            raise ConfigError("input_weights: only used by norm_optimal and newton (the "
                              "gradient law's step is 'step')")
        r = self.input_weights if self.input_weights is not None else (_DEFAULT_R[self.kind],)
        object.__setattr__(self, "input_weights", as_gain_tuple("input_weights", r))
        if self.kind == "gradient" and self.input_penalty is not None:
            raise ConfigError("input_penalty: only used by norm_optimal and newton")
        if self.step is not None:
            s = self.step
            if isinstance(s, bool) or not isinstance(s, (int, float)) or not (
                    math.isfinite(s) and s > 0):
                raise ConfigError(f"step: expected a number > 0, got {s!r}")
            if self.kind != "gradient":
                raise ConfigError(f"step: only used by the gradient law, not {self.kind!r}")
        if self.identification not in IDENTIFY_METHODS:
            raise ConfigError(f"identification: expected one of {', '.join(IDENTIFY_METHODS)}, "
                              f"got {self.identification!r}")
        params = {}
        for k, v in dict(self.model_parameters).items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(f"model_parameters.{k}: expected a finite number, got {v!r}")
            params[str(k)] = float(v)
        object.__setattr__(self, "model_parameters", params)

    def __hash__(self) -> int:  # model_parameters is a dict
        return hash((self.kind, self.model, self.weights, self.rate_weights,
                     self.input_weights, self.input_penalty, self.step,
                     tuple(sorted(self.model_parameters.items())), self.identification))

    def check_size(self, n: int, where: str = "law") -> None:
        """Raise :class:`ConfigError` unless every per-signal weight fits ``n`` signals."""
        for key in ("weights", "rate_weights", "input_weights", "input_penalty"):
            v = getattr(self, key)
            if v is not None and len(v) not in (1, n):
                raise ConfigError(f"{where}: {key} needs 1 or {n} values (one per tracked "
                                  f"signal / input), got {len(v)}")

    def as_dict(self) -> dict[str, Any]:
        """Plain-data view (for run records and reports)."""
        out: dict[str, Any] = {"kind": self.kind, "model": self.model,
                               "weights": list(self.weights)}
        if self.kind != "gradient":
            out["input_weights"] = list(self.input_weights)
        for key in ("rate_weights", "input_penalty", "step"):
            v = getattr(self, key)
            if v is not None:
                out[key] = list(v) if isinstance(v, tuple) else v
        if self.model_parameters:
            out["model_parameters"] = dict(self.model_parameters)
        if self.model == "identified":
            out["identification"] = self.identification
        return out

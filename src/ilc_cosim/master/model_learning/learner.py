"""The between-trial learner of a model-based law: built once per law by the master,
it turns a finished trial into the next stored input.

Per trial, with ``eps`` the learning signal of the trial (errors at the samples ``1 .. N``)
and ``u`` the input it learns on (applied input, or stored feed-forward in mode
``parallel``)::

    gradient      du = beta G^T W eps                  (two sweeps)
    norm_optimal  du = (G^T W G + R + S)^-1 (G^T W eps - S u)   (Riccati: two sweeps)
    newton        the same, G re-linearised along the trial (the Riccati gains too)

then ``u_next = clip(u + du)`` into the input limits (projected gradient), the last sample
holds ``u_next[N-1]`` (the input at ``t_N`` acts on nothing), and the law's Q-filter, if
any, is applied.
"""

from __future__ import annotations

import time

import numpy as np

from ilc_cosim.learning.law import LearningLaw
from ilc_cosim.master.model_learning.lq import (
    DenseModel,
    DenseSolver,
    RiccatiSolver,
    StateSpaceModel,
    estimate_norm,
)
from ilc_cosim.master.model_learning.sources import (
    LearnerContext,
    ModelLineariser,
    feedback_matrix,
    identified_model,
)
from ilc_cosim.master.trial import TrialResult

__all__ = ["ModelBasedLearner", "make_learner"]


def _per_signal(values: tuple[float, ...] | None, n: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(values if values is not None else (0.0,), float),
                           (n,)).copy()


class ModelBasedLearner:
    """Next stored inputs of one model-based law (see the module docstring).

    Parameters
    ----------
    law : LearningLaw
        With ``law.model_based`` set.
    ctx : LearnerContext

    Attributes
    ----------
    timings : list of float
        Seconds each :meth:`next_input` took (linearisation and solve included).
    setup_seconds : float
        Seconds the construction took (reference linearisation, Riccati gains,
        identification).
    info : dict
        What the model is (source, identification figures, gradient step).
    """

    def __init__(self, law: LearningLaw, ctx: LearnerContext) -> None:
        t0 = time.perf_counter()
        spec = law.model_based
        self.law, self.spec, self.ctx = law, spec, ctx
        n = ctx.r.shape[1]
        self.n = n
        self.n_steps = ctx.r.shape[0] - 1
        self.rates = spec.rate_weights is not None
        if self.rates and not ctx.plant_config.velocities:
            from ilc_cosim.exceptions import ConfigError

            raise ConfigError(f"law {law.name!r}: rate_weights need plant.velocities")
        self.n_signal = 2 * n if self.rates else n
        self.w = np.concatenate([_per_signal(spec.weights, n)]
                                + ([_per_signal(spec.rate_weights, n)] if self.rates else []))
        s = _per_signal(spec.input_penalty, n) if spec.input_penalty is not None else None
        self.s = s
        self.r_total = _per_signal(spec.input_weights, n) + (s if s is not None else 0.0)
        self.kfb = feedback_matrix(law, n)
        self.lo, self.hi = self._limits()
        self.timings: list[float] = []
        self.info: dict = {"model": spec.model, "kind": spec.kind}
        self._lineariser: ModelLineariser | None = None
        self._model: StateSpaceModel | DenseModel | None = None
        self._solver: RiccatiSolver | DenseSolver | None = None
        self._beta: float | None = spec.step
        self._power_start: np.ndarray | None = None
        if spec.model == "identified":
            model, info = identified_model(law, ctx, self.n_signal, self.kfb)
            self.info["identification"] = {k: info[k] for k in ("method", "steps", "seconds")}
            self._set_model(model)
        else:
            self._lineariser = ModelLineariser(law, ctx)
            if spec.model == "reference":
                x, u = self._lineariser.reference(ctx.r, ctx.rd)
                self._set_model(self._state_space(x, u))
        self.setup_seconds = time.perf_counter() - t0

    def _limits(self) -> tuple[np.ndarray, np.ndarray]:
        lo, hi = np.full(self.n, -np.inf), np.full(self.n, np.inf)
        if self.ctx.limits is not None:
            lo = np.maximum(lo, self.ctx.limits[0])
            hi = np.minimum(hi, self.ctx.limits[1])
        if self.law.input_limit is not None:
            lim = np.broadcast_to(np.asarray(self.law.input_limit, float), (self.n,))
            lo, hi = np.maximum(lo, -lim), np.minimum(hi, lim)
        return lo, hi

    def _state_space(self, x: np.ndarray, u: np.ndarray) -> StateSpaceModel:
        lin = self._lineariser
        a, b, c = lin.linearise(x, u)
        return lin.state_space(a, b, c, self.n_signal, self.kfb)

    def _set_model(self, model: StateSpaceModel | DenseModel) -> None:
        self._model = model
        if self.spec.kind == "gradient":
            if self.spec.step is None:
                sigma, self._power_start = estimate_norm(
                    model, self.w, start=self._power_start,
                    iterations=60 if self._power_start is None else 8)
                self._beta = 1.0 / sigma ** 2
                self.info["norm_estimate"] = sigma
            self.info["step"] = self._beta
        elif isinstance(model, DenseModel):
            self._solver = DenseSolver(model, self.w, self.r_total, self.s)
        else:
            self._solver = RiccatiSolver(model, self.w, self.r_total, self.s)

    @property
    def model(self) -> StateSpaceModel | DenseModel | None:
        """The lifted model the last update used (None before the first one for
        ``last_trial``)."""
        return self._model

    def signal(self, trial: TrialResult) -> np.ndarray:
        """The learning signal ``eps`` (N, n_signal) of ``trial``: errors at ``1 .. N``."""
        parts = [trial.e[1:]] + ([trial.de[1:]] if self.rates else [])
        return np.hstack(parts)

    def next_input(self, trial: TrialResult) -> np.ndarray:
        """The stored input for the next trial, shape (N + 1, n)."""
        t0 = time.perf_counter()
        n_steps = self.n_steps
        base = (trial.u if self.law.stores_applied_input else trial.u_ff)[:n_steps]
        if self.spec.model == "last_trial":
            x = self._lineariser.states_of(trial.y)
            self._set_model(self._state_space(x, trial.u[:n_steps]))
        eps = self.signal(trial)
        if self.spec.kind == "gradient":
            du = self._beta * self._model.adjoint(self.w * eps)
        else:
            du = self._solver.solve(eps, base)
        u_next = np.empty((n_steps + 1, self.n))
        u_next[:n_steps] = np.clip(base + du, self.lo, self.hi)
        u_next[n_steps] = u_next[n_steps - 1]
        if self.law.q_filter is not None:
            u_next = self.law.q_filter.apply(u_next, self.ctx.dt)
        self.timings.append(time.perf_counter() - t0)
        return u_next


def make_learner(law: LearningLaw, ctx: LearnerContext) -> ModelBasedLearner:
    """The learner the master runs between the trials of ``law`` (model-based only)."""
    return ModelBasedLearner(law, ctx)

"""Convergence of the model-based laws under model mismatch.

The law learns with the lifted model ``G`` (its own parameters) while the plant is
``G_true``. With ``L`` the law's learning operator (``beta G^T W`` for the gradient law,
``H^-1 G^T W`` with ``H = G^T W G + R + S`` for norm-optimal and Newton) the error and
the input change of the linearised iteration evolve as::

    e_{k+1} = (I - G_true L) e_k,        du_{k+1} = (I - L G_true) du_k   (S = 0)

Figures, all from the thin SVD ``W^(1/2) G = Q Sigma V^T`` and ``M = Q^T W^(1/2) G_true V``
(``M = Sigma`` without mismatch), so that nothing is formed at the scale of
``sigma_min^2`` (1e-18 for the arm):

* **positivity** ``lambda_min(sym(M Sigma^-1))`` -- the standard condition of robust
  gradient ILC, ``G^T W G_true + G_true^T W G > 0``, made scale-free by the congruence with
  ``(G^T W G)^(-1/2)`` (1 without mismatch). Positive: some step ``beta`` (some weight
  ``R``) gives monotonic convergence; negative: none does, in the direction found.
* **error contraction** ``||I - G_true L||_W = ||I - M Sigma_L||_2`` (``Sigma_L = beta Sigma``
  or ``Hv^-1 Sigma``, ``Hv = Sigma^2 + V^T (R + S) V``): below 1, ``||e||_W`` decreases every
  trial from every error -- the exact monotonic-convergence condition of the law as
  configured (for norm-optimal: the robust condition of Owens and Chu, evaluated).
* **input contraction** ``||I - L G_true||`` in the law's natural norm (Euclidean for the
  gradient, ``H`` for norm-optimal).

Dense on the first ``max_samples`` steps of the trial (the trial-domain matrices of a
10 s, 1 ms trial are 30000 x 30000), the model and the plant both linearised along the
reference (closed loop under the law's feedback).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ilc_cosim.analysis.verdict import ConvergenceReport
from ilc_cosim.config import ExperimentConfig
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning.law import LearningLaw
from ilc_cosim.reference import time_grid

#: tolerance of the contraction test: the dense SVD resolves ||.||_2 to ~1e-15
ROUNDING = 1e-10

__all__ = ["ROUNDING", "MismatchCondition", "mismatch_condition", "lifted_pair",
           "analyze_model_based_law", "analyze_identified_law", "predicted_errors"]


@dataclass(frozen=True)
class MismatchCondition:
    """The figures of the module docstring for one law and one plant."""

    kind: str
    positivity: float
    error_contraction: float
    input_contraction: float
    step: float | None = None

    @property
    def monotonic(self) -> bool:
        """``||e||_W`` does not grow in any trial from any error (linearised): the error
        contraction is at most 1 within ``ROUNDING`` (directions the law hardly moves,
        ``sigma^2 << R`` or ``beta sigma^2 ~ 1e-16``, keep a factor of 1 to rounding)."""
        return bool(self.error_contraction <= 1.0 + ROUNDING)

    def to_dict(self) -> dict:
        """Plain-data view."""
        return {"kind": self.kind, "positivity": self.positivity,
                "error_contraction": self.error_contraction,
                "input_contraction": self.input_contraction, "step": self.step,
                "monotonic": self.monotonic}


def _diag(values: np.ndarray | float | None, size: int, block: int) -> np.ndarray:
    if values is None:
        return np.zeros(size)
    return np.tile(np.broadcast_to(np.asarray(values, float), (block,)), size // block)


def mismatch_condition(
    g: np.ndarray, g_true: np.ndarray, kind: str, *, n_samples: int,
    w: np.ndarray | float = 1.0, r: np.ndarray | float | None = None,
    s: np.ndarray | float | None = None, step: float | None = None,
) -> MismatchCondition:
    """The mismatch figures of a model-based law on dense lifted plants.

    Parameters
    ----------
    g, g_true : ndarray, shape (N ny, N nu)
        The law's model and the true plant (same layout, sample by sample).
    kind : {"gradient", "norm_optimal", "newton"}
    n_samples : int
        ``N`` (to tile the per-signal weights).
    w, r, s : per-signal ``W``, per-input ``R`` and ``S`` (scalars or arrays).
    step : float or None
        Gradient step; None: ``1 / ||W^(1/2) G||^2`` (the law's default).
    """
    ny, nu = g.shape[0] // n_samples, g.shape[1] // n_samples
    wt = _diag(w, g.shape[0], ny)
    sq = np.sqrt(wt)[:, None]
    q, sigma, vt = np.linalg.svd(sq * g, full_matrices=False)
    v = vt.T
    m = q.T @ (sq * g_true) @ v
    # positivity: lambda_min sym(M Sigma^-1) (congruent to G^T W G_true + its transpose)
    ms = m / sigma[None, :]
    positivity = float(np.linalg.eigvalsh(0.5 * (ms + ms.T))[0])
    k = sigma.size
    if kind == "gradient":
        beta = step if step is not None else 1.0 / sigma[0] ** 2
        sig_l = beta * np.diag(sigma)
        err = np.eye(k) - m @ sig_l
        inp = np.eye(k) - sig_l @ m
        return MismatchCondition(kind, positivity, float(np.linalg.norm(err, 2)),
                                 float(np.linalg.norm(inp, 2)), beta)
    rs = _diag(r, g.shape[1], nu) + _diag(s, g.shape[1], nu)
    hv = np.diag(sigma ** 2) + v.T @ (rs[:, None] * v)
    sig_l = np.linalg.solve(hv, np.diag(sigma))
    err = np.eye(k) - m @ sig_l
    inp = np.eye(k) - sig_l @ m
    if s is not None:
        inp = inp - np.linalg.solve(hv, v.T @ (_diag(s, g.shape[1], nu)[:, None] * v))
    hl = np.linalg.cholesky(0.5 * (hv + hv.T))  # H = Hl Hl^T: ||A||_H = ||Hl^T A Hl^-T||
    inp_h = np.linalg.solve(hl, (hl.T @ inp).T).T
    return MismatchCondition(kind, positivity, float(np.linalg.norm(err, 2)),
                             float(np.linalg.norm(inp_h, 2)))


def lifted_pair(
    config: ExperimentConfig, law: LearningLaw, *, plant_parameters: dict | None = None,
    max_samples: int = 400,
) -> tuple[np.ndarray, np.ndarray, int]:
    """Dense ``(G, G_true, N)`` of a model-based ``law`` on ``config``'s built-in model:
    the law's model (plant parameters with ``model_parameters``) and the plant
    (``plant_parameters``, default ``config.plant.parameters``), both closed under the
    law's feedback and linearised along the reference over the first ``max_samples``
    steps."""
    from ilc_cosim.master.model_learning import LearnerContext
    from ilc_cosim.master.model_learning.sources import ModelLineariser, feedback_matrix

    pc = config.plant
    if pc.model is None:
        raise ConfigError(f"law {law.name!r}: the mismatch analysis needs a built-in model "
                          "(plant.model)")
    dt = config.trial.step
    n_steps = min(int(round(config.trial.duration / dt)), int(max_samples))
    t = time_grid(n_steps * dt, dt)
    values, rates = config.reference.evaluate(t)
    order = [config.reference.signal_names.index(nm) for nm in pc.outputs]
    r, rd = values[:, order], rates[:, order]
    true_params = dict(pc.parameters if plant_parameters is None else plant_parameters)
    spec = law.model_based
    n = len(pc.outputs)
    n_signal = 2 * n if spec.rate_weights is not None else n
    kfb = feedback_matrix(law, n)
    out = []
    for params, overrides in ((pc.parameters, spec.model_parameters), (true_params, {})):
        cfg = dataclasses.replace(pc, parameters=dict(params))
        one = dataclasses.replace(law, model_based=dataclasses.replace(
            spec, model_parameters=dict(overrides)))
        lin = ModelLineariser(one, LearnerContext(cfg, None, r, rd, dt), compiled=False)
        x, u = lin.reference(r, rd)
        a, b, c = lin.linearise(x, u)
        out.append(lin.state_space(a, b, c, n_signal, kfb).dense())
    return out[0], out[1], n_steps


def analyze_model_based_law(
    config: ExperimentConfig, law: LearningLaw, *, plant_parameters: dict | None = None,
    max_samples: int = 400,
) -> ConvergenceReport:
    """A :class:`ConvergenceReport` of a model-based law from :func:`mismatch_condition`
    (``norm_bound`` is the error contraction ``||I - G_true L||_W``) on a built-in model:
    the law's model against the plant (``plant_parameters``, default the experiment's)."""
    spec = law.model_based
    g, g_true, n_steps = lifted_pair(config, law, plant_parameters=plant_parameters,
                                     max_samples=max_samples)
    cond = mismatch_condition(g, g_true, spec.kind, n_samples=n_steps,
                              w=_weights(law, len(config.plant.outputs)),
                              r=spec.input_weights, s=spec.input_penalty, step=spec.step)
    plant = dict(config.plant.parameters if plant_parameters is None else plant_parameters)
    own = {**config.plant.parameters, **spec.model_parameters}
    keys = sorted(k for k in set(plant) | set(own) if plant.get(k) != own.get(k))
    text = ", ".join(f"{k}: model {_value(own.get(k))}, plant {_value(plant.get(k))}"
                     for k in keys) or "none"
    return _report(law, cond, n_steps, config,
                   "the law's model against the plant, both linearised along the reference",
                   ("linear: model and plant linearised along the reference (closed loop "
                    "under the law's feedback); valid near the converged trajectory",
                    f"model parameters that differ from the plant's: {text}",
                    "model 'last_trial' analysed with the reference linearisation"))


def _value(v: float | None) -> str:
    return "default" if v is None else f"{v:g}"


def _report(law: LearningLaw, cond: MismatchCondition, n_steps: int,
            config: ExperimentConfig, what: str, assumptions: tuple[str, ...]
            ) -> ConvergenceReport:
    spec = law.model_based
    verdict = "monotonic" if cond.monotonic else "not monotonic"
    text = (f"{verdict}: ||I - G_true L||_W = {cond.error_contraction:.6g} on the first "
            f"{n_steps} steps; positivity of G^T W G_true + G_true^T W G (scale-free, 1 "
            f"without mismatch): {cond.positivity:.4g}; input-change contraction "
            f"{cond.input_contraction:.6g}")
    total = int(round(config.trial.duration / config.trial.step))
    return ConvergenceReport(
        law=law.name, mode=law.mode, spectral_radius=float("nan"),
        norm_bound=cond.error_contraction, converges=cond.monotonic,
        monotonic=cond.monotonic, predicted_contraction=cond.error_contraction,
        linearisation=f"model-based law ({spec.kind}, model {spec.model!r}): {what}",
        assumptions=(*assumptions,
                     f"dense trial-domain matrices over the first {n_steps} of {total} steps",
                     "the input limits (projection) are not modelled"),
        verdict=verdict, verdict_text=text, mismatch=cond.to_dict(),
    )


def _weights(law: LearningLaw, n: int) -> np.ndarray:
    spec = law.model_based
    w = np.broadcast_to(np.asarray(spec.weights, float), (n,))
    if spec.rate_weights is None:
        return w.copy()
    return np.concatenate([w, np.broadcast_to(np.asarray(spec.rate_weights, float), (n,))])


def analyze_identified_law(config: ExperimentConfig, law: LearningLaw,
                           identified: tuple[np.ndarray, dict]) -> ConvergenceReport:
    """The nominal figures of a model-based law on a third-party FMU's identified lifted
    plant (rows: outputs then velocities, :func:`identify_experiment`): the law's model
    is that identification, so there is no mismatch to analyse beyond it."""
    from ilc_cosim.master.model_learning.sources import dense_learning_plant, feedback_matrix

    spec = law.model_based
    g, info = identified
    n = len(config.plant.outputs)
    nz = len(info["rows"])
    n_steps = g.shape[0] // nz
    n_signal = 2 * n if spec.rate_weights is not None else n
    kfb = feedback_matrix(law, n)
    if (kfb is not None or n_signal > n) and nz < 2 * n:
        raise ConfigError(f"law {law.name!r}: feedback and rate weights need the velocity "
                          "outputs (plant.velocities)")
    gl = dense_learning_plant(g, n_steps, nz, n_signal, kfb)
    cond = mismatch_condition(gl, gl, spec.kind, n_samples=n_steps, w=_weights(law, n),
                              r=spec.input_weights, s=spec.input_penalty, step=spec.step)
    return _report(law, cond, n_steps, config,
                   f"identified lifted plant ({info['method']!r}, {n_steps} steps) as both "
                   "model and plant", ("linear: the identified lifted plant about the zero "
                                       "input",))


def predicted_errors(
    config: ExperimentConfig, law: LearningLaw, trials: int, *,
    plant_parameters: dict | None = None, compiled: bool = True,
) -> np.ndarray:
    """``||e_k||_2``, ``k = 1 .. trials``, of the linearised iteration on the whole trial.

    Matrix-free (the learners' O(N) sweeps): the model and the plant linearised along the
    reference, the first error ``e_1 = G_true u_ref`` (the closed loop from the zero
    stored input, ``u_ref`` the plant's inverse-dynamics input), then
    ``e_{k+1} = e_k - G_true du_k`` with the law's own update ``du_k`` on its model. Where
    the worst-case condition (:func:`mismatch_condition`) is conservative, this says what
    the experiment's own error does (to first order).
    """
    from ilc_cosim.master.model_learning import (
        LearnerContext,
        RiccatiSolver,
        estimate_norm,
    )
    from ilc_cosim.master.model_learning.sources import ModelLineariser, feedback_matrix

    pc = config.plant
    spec = law.model_based
    dt = config.trial.step
    t = time_grid(config.trial.duration, dt)
    values, rates = config.reference.evaluate(t)
    order = [config.reference.signal_names.index(nm) for nm in pc.outputs]
    r, rd = values[:, order], rates[:, order]
    n = len(pc.outputs)
    kfb = feedback_matrix(law, n)
    true_params = dict(pc.parameters if plant_parameters is None else plant_parameters)
    models, u_true = [], None
    for params, overrides in ((pc.parameters, spec.model_parameters), (true_params, {})):
        one = dataclasses.replace(law, model_based=dataclasses.replace(
            spec, model_parameters=dict(overrides)))
        ctx = LearnerContext(dataclasses.replace(pc, parameters=dict(params)), None, r, rd, dt)
        lin = ModelLineariser(one, ctx, compiled=compiled)
        x, u_true = lin.reference(r, rd)
        a, b, c = lin.linearise(x, u_true)
        models.append(lin.state_space(a, b, c, n, kfb))
    model, plant = models
    w = _weights(law, n)[:n]
    e = plant.apply(u_true)  # e_1 = r - y(f = 0) = G_true (u_ref - 0), to first order
    if spec.kind == "gradient":
        beta = spec.step or 1.0 / estimate_norm(model, w)[0] ** 2
        update = lambda err: beta * model.adjoint(w * err)  # noqa: E731
    else:
        rs = np.broadcast_to(np.asarray(spec.input_weights, float), (n,)) + (
            0.0 if spec.input_penalty is None else np.asarray(spec.input_penalty, float))
        solver = RiccatiSolver(model, w, rs)
        update = solver.solve
    out = [np.linalg.norm(e)]
    for _ in range(trials - 1):
        e = e - plant.apply(update(e))
        out.append(np.linalg.norm(e))
    return np.array(out)

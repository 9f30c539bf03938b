"""Linearisation of an FMU without a symbolic model, for the convergence analysis.

Four routes, from the most to the least the FMU must offer:

* :func:`linearise_fmu_along`: the FMU provides directional derivatives and declares its
  states (``ModelStructure/Derivatives``): the continuous Jacobians ``A(t) = df/dx``,
  ``B(t) = df/du``, ``C(t) = dh/dx`` are read at the samples of a nominal trial and
  discretised by ZOH (``expm`` of the augmented matrix) into a
  :class:`~ilc_cosim.analysis.linearise.LinearisedTrajectory`, so the matrix-free LTV
  machinery applies to trials of any length.
* :func:`identify_lifted_plant` with ``method="state"``: the FMU can get and set its
  state. The nominal trial is run once, saving the state at every sample; each column
  of the lifted plant ``G`` is a central difference of two short continuations from the
  saved state (cost ``~ nu N^2`` steps).
* ``method="batched"``: nothing; the plant is LTI about the operating point. One pulse
  pair per input channel gives its Markov parameters, every shifted pulse follows by
  superposition (cost ``(2 nu + 1) N`` steps; :mod:`~ilc_cosim.plants.identify_batched`).
  ``method="auto"`` starts here and falls back to ``"state"`` when the error estimate
  (one extra random input) says the plant is not LTI there.
* ``method="pulse"``: nothing. Each column is a central difference of two whole trials
  from reset with a pulse ``+-eps e_j`` on ``u_k`` (cost ``~ 2 nu N^2`` steps; the slow
  LTV-exact reference).

``G`` has the layout of :func:`~ilc_cosim.analysis.lifted.lifted_dense`: it maps the
inputs ``u_0 .. u_{N-1}`` (held over ``[t_k, t_k + dt)``) to the output deviations at the
samples ``1 .. N``, stacked sample by sample. :func:`analyze_fmu_law` turns it into the
trial-to-trial operator of a law (:func:`~ilc_cosim.analysis.dense.dense_trial_operator`,
the dense form of :class:`~ilc_cosim.analysis.operators.IlcOperator`) and a
:class:`~ilc_cosim.analysis.conditions.ConvergenceReport`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg as sla

from ilc_cosim.analysis.dense import dense_trial_operator, finite_difference_rates
from ilc_cosim.analysis.linearise import LinearisedTrajectory
from ilc_cosim.analysis.operators import gain_matrices
from ilc_cosim.analysis.verdict import ConvergenceReport, assumptions_of, zero_error_gains
from ilc_cosim.config import ExperimentConfig
from ilc_cosim.exceptions import ConfigError, FmuError, ModelError
from ilc_cosim.learning.law import LearningLaw
from ilc_cosim.plants.identify import (  # re-exported: the identification is a plant's
    _inputs,
    identify_lifted_plant,
    supports_state,
)

__all__ = [
    "FmuLinearisation",
    "supports_state",
    "identify_lifted_plant",
    "linearise_fmu_along",
    "identify_experiment",
    "analyze_fmu_law",
]

@dataclass(frozen=True)
class FmuLinearisation:
    """LTV linearisation of an FMU from its directional derivatives.

    Attributes
    ----------
    lin : LinearisedTrajectory
        ZOH-discretised step Jacobians ``A_k``, ``B_k`` and output Jacobians ``C_k``.
    a_cont, b_cont : ndarray, shapes (N + 1, nx, nx), (N + 1, nx, nu)
        Continuous ``df/dx``, ``df/du`` at ``(x_k, u_k)`` (``u_N = u_{N-1}``).
    state_names, derivative_names : tuple of str
    discretisation : str
    """

    lin: LinearisedTrajectory
    a_cont: np.ndarray
    b_cont: np.ndarray
    state_names: tuple[str, ...]
    derivative_names: tuple[str, ...]
    discretisation: str


def _jacobian(plant: Any, unknowns: Sequence[str], knowns: Sequence[str]) -> np.ndarray:
    eye = np.eye(len(knowns))
    return np.column_stack([plant.directional_derivative(unknowns, knowns, e) for e in eye])


def _zoh(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    nx, nu = b.shape
    m = np.zeros((nx + nu, nx + nu))
    m[:nx, :nx], m[:nx, nx:] = a, b
    e = sla.expm(m * dt)
    return e[:nx, :nx], e[:nx, nx:]


def linearise_fmu_along(
    plant: Any,
    u_nominal: np.ndarray,
    dt: float,
    *,
    outputs: Sequence[str] | None = None,
    discretisation: str = "trapezoid",
) -> FmuLinearisation:
    """LTV linearisation of an FMU along a nominal trial from its directional derivatives.

    Parameters
    ----------
    plant : FmuPlant
        An FMU that provides directional derivatives and declares its states; reset first.
    u_nominal : ndarray, shape (N, nu)
        Input held over step ``k``.
    dt : float
        Communication step, s.
    outputs : sequence of str or None
        Variables whose Jacobians form ``C`` (default ``plant.output_names``).
    discretisation : {"trapezoid", "zoh"}
        ``"zoh"``: exact ZOH of the Jacobians frozen at ``(x_k, u_k)`` (local error
        ``O(dt^2)`` against the true step Jacobian); ``"trapezoid"``: ZOH of the mean of the
        Jacobians at ``(x_k, u_k)`` and ``(x_{k+1}, u_k)`` (``O(dt^3)``; the RK4 step
        Jacobians of the CasADi model agree with the exact flow to ``O(dt^5)``).

    Raises
    ------
    FmuError
        If the FMU provides no directional derivatives or declares no states.
    ModelError
        If a selected output depends directly on the input (``D != 0``).
    """
    if discretisation not in ("trapezoid", "zoh"):
        raise ConfigError(f"linearise_fmu_along: discretisation expected 'trapezoid' or "
                          f"'zoh', got {discretisation!r}")
    u = _inputs(plant, u_nominal)
    md = plant.model_description
    ders = tuple(d.variable.name for d in md.derivatives)
    states = tuple(getattr(d.variable.derivative, "name", None) for d in md.derivatives)
    if not ders or None in states:
        raise FmuError(f"{plant.path}: the FMU declares no states (ModelStructure/Derivatives "
                       "with derivative attributes): use identify_lifted_plant")
    outs = tuple(plant.output_names if outputs is None else outputs)
    knowns = states + tuple(plant.input_names)
    nx, n = len(states), u.shape[0]
    unknowns = list(ders) + list(outs)

    def point() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        j = _jacobian(plant, unknowns, knowns)
        return j[:nx, :nx], j[:nx, nx:], j[nx:, :nx], j[nx:, nx:]

    plant.reset()
    ac, bc = np.empty((n + 1, nx, nx)), np.empty((n + 1, nx, len(plant.input_names)))
    c = np.empty((n + 1, len(outs), nx))
    a_end, b_end = np.empty_like(ac[:n]), np.empty_like(bc[:n])
    x = np.empty((n + 1, nx))
    d_max = 0.0
    for k in range(n + 1):
        uk = u[min(k, n - 1)]
        plant.set_inputs(uk)
        x[k] = plant.get_real(states)
        ac[k], bc[k], c[k], d = point()
        d_max = max(d_max, float(np.max(np.abs(d))))
        if k < n:
            plant.step(uk, dt)
            a_end[k], b_end[k], _, _ = point()  # at (x_{k+1}, u_k): the input is still u_k
    if d_max != 0.0:
        raise ModelError(f"{plant.path}: outputs {outs} depend directly on the input; "
                         "expected D = 0")
    ad, bd = np.empty_like(a_end), np.empty_like(b_end)
    for k in range(n):
        if discretisation == "zoh":
            ad[k], bd[k] = _zoh(ac[k], bc[k], dt)
        else:
            ad[k], bd[k] = _zoh(0.5 * (ac[k] + a_end[k]), 0.5 * (bc[k] + b_end[k]), dt)
    lin = LinearisedTrajectory(A=ad, B=bd, C=c, x=x, u=u, dt=float(dt))
    return FmuLinearisation(lin, ac, bc, states, ders, discretisation)


def _settings(config: ExperimentConfig, **given: Any) -> dict[str, Any]:
    """Identification settings: arguments given (not None) override ``config.analysis``."""
    a = config.analysis
    out = {"max_samples": a.horizon, "method": a.method, "eps": a.eps, "check": a.check,
           "seed": a.seed, "u_nominal": None}
    if a.operating_point:
        out["u_nominal"] = np.asarray(a.operating_point, float)
    out.update({k: v for k, v in given.items() if v is not None})
    return out


def identify_experiment(
    config: ExperimentConfig,
    *,
    fmu_path: str | Path | None = None,
    u_nominal: np.ndarray | None = None,
    max_samples: int | None = None,
    method: str | None = None,
    eps: float | Sequence[float] | None = None,
    check: bool | None = None,
    seed: int | None = None,
) -> tuple[np.ndarray, dict[str, Any]]:
    """:func:`identify_lifted_plant` of ``config``'s plant over its first ``max_samples`` steps.

    Settings left at ``None`` come from ``config.analysis`` (``horizon``, ``method``,
    ``operating_point``, ``eps``, ``check``, ``seed``). ``u_nominal`` may be one row (a
    constant operating input) or ``(>= N, nu)``. The rows of ``G`` are the tracked
    outputs, then their velocity outputs (if mapped); the plant is opened as in a run
    (parameters, start values, scales, ``align_start``).
    """
    from ilc_cosim.master.plant_setup import open_plant

    opt = _settings(config, u_nominal=u_nominal, max_samples=max_samples, method=method,
                    eps=eps, check=check, seed=seed)
    pc = config.plant
    if fmu_path is not None:
        pc = dataclasses.replace(pc, fmu=str(fmu_path), model=None)
    if opt["method"] == "state" and pc.isolated:
        # get/set-state sweeps need the FMU in this process: the isolated worker's
        # protocol transfers signals, not FMU states
        pc = dataclasses.replace(pc, isolated=False)
    dt = config.trial.step
    n = min(int(round(config.trial.duration / dt)), int(opt["max_samples"]))
    nout = len(pc.outputs) * (2 if pc.velocities else 1)
    values, rates = config.reference.evaluate(np.zeros(1))
    order = [config.reference.signal_names.index(nm) for nm in pc.outputs]
    with open_plant(pc, r0=values[0, order], rd0=rates[0, order]) as handle:
        plant = handle.plant
        nu = len(plant.input_names)
        un = opt["u_nominal"]
        if un is None:
            u = np.zeros((n, nu))
        else:
            un = np.asarray(un, float)
            u = np.broadcast_to(un, (n, nu)).copy() if un.ndim == 1 else un[:n]
        g, info = identify_lifted_plant(plant, u, dt, method=opt["method"], eps=opt["eps"],
                                        outputs=list(range(nout)), check=opt["check"],
                                        seed=opt["seed"])
        info["fmu"] = handle.info.get("fmu", str(pc.fmu))
    return g, info


def analyze_fmu_law(
    config: ExperimentConfig,
    law: LearningLaw,
    *,
    fmu_path: str | Path | None = None,
    u_nominal: np.ndarray | None = None,
    max_samples: int | None = None,
    method: str | None = None,
    eps: float | Sequence[float] | None = None,
    identified: tuple[np.ndarray, dict] | None = None,
):
    """Convergence report of ``law`` on an FMU from its identified lifted plant.

    Parameters
    ----------
    config : ExperimentConfig
        Its plant (``plant.fmu``, or the built-in model's FMU) is opened as in a run.
    law : LearningLaw
    fmu_path : path-like or None
        Analyse this FMU instead of ``config.plant``'s (same variable mapping).
    u_nominal : ndarray, shape (>= N, nu) or None
        Input to linearise about (default zero: the first stored input of a run).
    max_samples : int or None
        Steps ``N`` analysed at most (default ``config.analysis.horizon``; the lifted
        matrices are dense: ``O((N nu)^3)`` for the norm).
    method, eps
        See :func:`identify_lifted_plant` (default: ``config.analysis``).
    identified : (G, info) or None
        A lifted plant to reuse (all outputs and velocities of ``config.plant``).

    Returns
    -------
    ConvergenceReport
    """
    pc = config.plant
    if fmu_path is not None:
        pc = dataclasses.replace(pc, fmu=str(fmu_path), model=None)
    opt = _settings(config, u_nominal=u_nominal, max_samples=max_samples)
    u_nominal = opt["u_nominal"]
    dt = config.trial.step
    n_full = int(round(config.trial.duration / dt))
    n = min(n_full, int(opt["max_samples"]))
    nout, has_vel = len(pc.outputs), bool(pc.velocities)
    kp, kd = zero_error_gains(law, nout)
    fd_rates = not has_vel and np.any(kd != 0)
    if identified is None:
        g, info = identify_experiment(config, fmu_path=fmu_path, u_nominal=u_nominal,
                                      max_samples=max_samples, method=method, eps=eps)
    else:
        g, info = identified
    source = info.get("fmu", str(pc.fmu))
    nz_id = len(info["rows"])
    steps = g.shape[0] // nz_id
    if steps < n:
        raise ConfigError(f"analyze_fmu_law: the identified G has {steps} steps, "
                          f"expected at least {n}")
    g = g.reshape(steps, nz_id, steps, -1)[:n, :, :n].reshape(n * nz_id, -1)
    if has_vel:
        k_mat = gain_matrices(kp, kd, n + 1)
    elif fd_rates:
        g = finite_difference_rates(g, nout, dt)
        k_mat = gain_matrices(kp, kd, n + 1)
    else:
        k_mat = gain_matrices(kp, None, n + 1)
    t_mat = dense_trial_operator(g, k_mat, current=law.acts_in_trial,
                                 previous=law.learns_between_trials, lead=law.lead)
    nu = k_mat.shape[1]
    blocks = np.stack([t_mat[i * nu:(i + 1) * nu, i * nu:(i + 1) * nu] for i in range(n)])
    radii = np.max(np.abs(np.linalg.eigvals(blocks)), axis=1)
    rho = float(np.max(radii))
    norm = float(np.linalg.norm(t_mat, 2))
    assumptions = assumptions_of(law)
    assumptions[0] = ("linear: the plant is replaced by its lifted plant identified by central "
                      "differences about the nominal input (valid near it)")
    assumptions.append(
        "nominal input: " + ("zero (the first stored input of a run)" if u_nominal is None
                             else "as given"))
    err = info.get("relative_error")
    if err is not None:
        assumptions.append(f"identification error estimate: {err:.2g} (relative, response "
                           "to one random input of pulse size)")
    if n < n_full:
        assumptions.append(f"trial truncated to its first {n} of {n_full} steps "
                           f"({n * dt:g} s) for the dense lifted plant")
    if fd_rates:
        assumptions.append("error rate: the master's backward difference (e_k - e_{k-1})/dt")
    assumptions.append("gains at zero error only (no gain-box worst case); no frozen-time "
                       "symbol rate or frequency response (no state-space model)")
    err_text = "" if err is None else f", error estimate {err:.2g}"
    text = (f"lifted plant of FMU {source} identified by {info['method']!r} central "
            f"differences (eps = {info['eps']}, {info['steps']} FMU steps, "
            f"{info['seconds']:.2f} s{err_text}), {n} steps of dt = {dt:g} s")
    return ConvergenceReport(
        law=law.name, mode=law.mode, spectral_radius=rho, norm_bound=norm,
        converges=rho < 1.0, monotonic=norm < 1.0, predicted_contraction=norm,
        linearisation=text, assumptions=tuple(assumptions),
        curves={"t": np.arange(n) * dt, "block_radii": radii},
    )

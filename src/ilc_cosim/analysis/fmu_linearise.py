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
  superposition (cost ``(2 nu + 1) N`` steps; :mod:`~ilc_cosim.analysis.fmu_identify`).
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
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg as sla

from ilc_cosim.analysis.dense import dense_trial_operator, finite_difference_rates
from ilc_cosim.analysis.fmu_identify import (
    batched_lifted_plant,
    identification_error,
    warn_if_near_zero,
)
from ilc_cosim.analysis.linearise import LinearisedTrajectory
from ilc_cosim.analysis.operators import gain_matrices
from ilc_cosim.analysis.verdict import ConvergenceReport, assumptions_of, zero_error_gains
from ilc_cosim.config import ExperimentConfig
from ilc_cosim.exceptions import ConfigError, FmuError, IdentificationWarning, ModelError
from ilc_cosim.learning.law import LearningLaw

__all__ = [
    "FmuLinearisation",
    "supports_state",
    "identify_lifted_plant",
    "linearise_fmu_along",
    "identify_experiment",
    "analyze_fmu_law",
]

_METHODS = ("auto", "batched", "state", "pulse")


def supports_state(plant: Any) -> bool:
    """Whether ``plant`` can snapshot and restore its state (``get_state``/``set_state``)."""
    if not (hasattr(plant, "get_state") and hasattr(plant, "set_state")):
        return False
    require = getattr(plant, "_require", None)
    if require is None:
        return True
    try:
        require("canGetAndSetFMUstate", "canGetAndSetFMUState", "getting the FMU state")
    except FmuError:
        return False
    return True


def _rows(plant: Any, outputs: Sequence[str | int] | None) -> np.ndarray:
    names = list(plant.output_names)
    if outputs is None:
        return np.arange(len(names))
    rows = []
    for o in outputs:
        if isinstance(o, str):
            if o not in names:
                raise ConfigError(f"identify_lifted_plant: expected one of the plant outputs "
                                  f"{tuple(names)}, got {o!r}")
            rows.append(names.index(o))
        else:
            rows.append(int(o))
    return np.asarray(rows, int)


def _inputs(plant: Any, u_nominal: np.ndarray) -> np.ndarray:
    u = np.atleast_2d(np.asarray(u_nominal, float))
    nu = len(plant.input_names)
    if u.ndim != 2 or u.shape[1] != nu or u.shape[0] < 1:
        raise ConfigError(f"expected u_nominal of shape (N, {nu}), got {np.shape(u_nominal)}")
    return u


def _default_eps(u: np.ndarray, eps: float | Sequence[float] | None) -> np.ndarray:
    if eps is None:
        # the perturbed trajectory must stay in the linear range (relative 1e-3 of the
        # input scale) while its output change stays far above the rounding of y
        return 1e-3 * np.maximum(1.0, np.max(np.abs(u), axis=0))
    out = np.broadcast_to(np.asarray(eps, float), (u.shape[1],)).copy()
    if np.any(out <= 0):
        raise ConfigError(f"identify_lifted_plant: expected eps > 0, got {eps!r}")
    return out


def _run(plant: Any, u: np.ndarray, dt: float, rows: np.ndarray, start: int = 0,
         first: np.ndarray | None = None) -> np.ndarray:
    """Outputs at the samples ``start+1 .. N`` after stepping ``u[start:]`` from now
    (``first`` replacing ``u[start]``)."""
    buf = np.zeros(len(plant.output_names))
    out = np.empty((u.shape[0] - start, rows.size))
    for i, k in enumerate(range(start, u.shape[0])):
        plant.step(first if first is not None and k == start else u[k], dt)
        plant.read(buf)
        out[i] = buf[rows]
    return out


def _state_sweeps(plant: Any, u: np.ndarray, dt: float, rows: np.ndarray,
                  h: np.ndarray) -> tuple[np.ndarray, int]:
    """``G`` by get/set-state sweeps: central differences of continuations from the saved
    state at every sample (LTV-exact; ``~ nu N^2`` steps). Returns ``(G, steps)``."""
    n, nu = u.shape
    ny = rows.size
    g = np.zeros((n * ny, n * nu))
    plant.reset()
    states = []
    buf = np.zeros(len(plant.output_names))
    steps = n
    try:
        for k in range(n):
            states.append(plant.get_state())
            plant.step(u[k], dt)
            plant.read(buf)
        for k in range(n):
            for j in range(nu):
                pair = []
                for sign in (1.0, -1.0):
                    plant.set_state(states[k])
                    uk = u[k].copy()
                    uk[j] += sign * h[j]
                    pair.append(_run(plant, u, dt, rows, start=k, first=uk))
                    steps += n - k
                col = (pair[0] - pair[1]) / (2.0 * h[j])
                g[k * ny:, k * nu + j] = col.ravel()
    finally:
        free = getattr(plant, "free_state", None)
        for state in states if free is not None else ():
            free(state)
    return g, steps


def _pulse_trials(plant: Any, u: np.ndarray, dt: float, rows: np.ndarray,
                  h: np.ndarray) -> tuple[np.ndarray, int, float]:
    """``G`` from one pair of whole trials per pulse (``~ 2 nu N^2`` steps; the slow
    reference). Returns ``(G, trials, causality violation)``."""
    n, nu = u.shape
    ny = rows.size
    g = np.zeros((n * ny, n * nu))
    trials, violation = 0, 0.0
    for k in range(n):
        for j in range(nu):
            pair = []
            for sign in (1.0, -1.0):
                up = u.copy()
                up[k, j] += sign * h[j]
                plant.reset()
                pair.append(_run(plant, up, dt, rows))
                trials += 1
            col = (pair[0] - pair[1]) / (2.0 * h[j])
            violation = max(violation, float(np.max(np.abs(col[:k]), initial=0.0)))
            g[k * ny:, k * nu + j] = col[k:].ravel()
    return g, trials, violation


#: ``method="auto"``: the batched (LTI) result is kept when its error estimate is at most
#: this; otherwise get/set-state sweeps are used where the FMU allows them.
AUTO_TOLERANCE = 1e-3


def identify_lifted_plant(
    plant: Any,
    u_nominal: np.ndarray,
    dt: float,
    *,
    method: str = "auto",
    eps: float | Sequence[float] | None = None,
    outputs: Sequence[str | int] | None = None,
    check: bool = True,
    seed: int = 0,
) -> tuple[np.ndarray, dict[str, Any]]:
    """The lifted plant ``G`` of an FMU (or any plant) about a nominal input, by central
    differences.

    Parameters
    ----------
    plant : FmuPlant or Plant
        Opened plant; it is reset first (and left after some trial).
    u_nominal : ndarray, shape (N, nu)
        Input held over step ``k`` (input units, e.g. N m).
    dt : float
        Communication step, s.
    method : {"auto", "batched", "state", "pulse"}
        ``"batched"``: one pulse pair per input channel, shifted pulses by superposition
        (exact for a plant LTI about the nominal input, :mod:`~ilc_cosim.analysis.fmu_identify`);
        ``"state"``: get/set-state sweeps (LTV-exact, ``~ nu N^2`` steps); ``"pulse"``: a
        trial pair per pulse (``~ 2 nu N^2`` steps, no requirement on the FMU);
        ``"auto"``: ``"batched"``, replaced by ``"state"`` when its error estimate exceeds
        :data:`AUTO_TOLERANCE` and the plant can get/set its state.
    eps : float, array of shape (nu,) or None
        Pulse amplitude per input (default ``1e-3 max(1, max|u_j|)``).
    outputs : sequence of str or int or None
        Outputs (names or indices into ``plant.output_names``) forming the rows of ``G``
        (default: all), e.g. positions then velocities.
    check : bool
        Estimate the error of ``G`` against one extra random input (2 more trials);
        always done for ``"auto"``.
    seed : int
        Seed of that random input.

    Returns
    -------
    G : ndarray, shape (N ny, N nu)
        Block lower triangular; ``G[k ny + i, s nu + j] = d y_i(t_{k+1}) / d u_j(t_s)``.
    info : dict
        ``method`` (the one used), ``eps``, ``steps`` (FMU steps), ``trials`` (resets),
        ``seconds``, ``relative_error`` (the check, or None), ``no_effect`` (inputs
        warned about), and for ``"pulse"`` ``causality_violation`` (largest output
        change before the pulse: non-zero means the FMU is not deterministic from reset).

    Warns
    -----
    IdentificationWarning
        When the plant is (near) zero for an input, or ``"auto"`` keeps a batched result
        whose error estimate exceeds :data:`AUTO_TOLERANCE` (no get/set state).
    """
    if method not in _METHODS:
        raise ConfigError(f"identify_lifted_plant: method expected one of {_METHODS}, "
                          f"got {method!r}")
    u = _inputs(plant, u_nominal)
    rows = _rows(plant, outputs)
    n, nu = u.shape
    h = _default_eps(u, eps)
    has_state = supports_state(plant)
    source = str(getattr(plant, "path", "plant"))
    if method == "state" and not has_state:
        raise FmuError(f"{source}: method 'state' needs get/set FMU state, which the plant "
                       "does not support (use method='batched' or 'pulse')")
    t0 = time.perf_counter()
    info: dict[str, Any] = {"eps": h.tolist(), "n_steps": n, "rows": rows.tolist(),
                            "relative_error": None}
    used = "batched" if method == "auto" else method
    if used == "batched":
        g, trials = batched_lifted_plant(plant, u, dt, rows, h)
        steps = trials * n
    elif used == "state":
        g, steps = _state_sweeps(plant, u, dt, rows, h)
        trials = 1
    else:
        g, trials, violation = _pulse_trials(plant, u, dt, rows, h)
        steps = trials * n
        info["causality_violation"] = violation
    if check or method == "auto":
        err = identification_error(plant, g, u, dt, rows, h, seed)
        trials, steps = trials + 2, steps + 2 * n
        if method == "auto" and err > AUTO_TOLERANCE and has_state:
            info["batched_error"] = err
            used = "state"
            g, more = _state_sweeps(plant, u, dt, rows, h)
            err = identification_error(plant, g, u, dt, rows, h, seed)
            trials, steps = trials + 3, steps + more + 2 * n
        elif method == "auto" and err > AUTO_TOLERANCE:
            warnings.warn(
                f"{source}: the batched (LTI) identification misses {err:.2g} of the response "
                f"to a random input (> {AUTO_TOLERANCE:g}): the plant is not linear "
                "time-invariant about the operating point, and it cannot get/set its state; "
                "use [analysis] method = 'pulse' for the exact (slow) LTV identification",
                IdentificationWarning, stacklevel=2)
        info["relative_error"] = err
    names = tuple(getattr(plant, "input_names", ()))
    last = np.zeros(len(plant.output_names))
    plant.read(last)  # outputs at the end of the last trial: the scale of y
    scale = float(np.max(np.abs(last[rows]), initial=0.0))
    info["no_effect"] = warn_if_near_zero(g, nu, rows.size, h, names, scale, source)
    info.update(method=used, steps=steps, trials=trials, seconds=time.perf_counter() - t0)
    return g, info


# -- directional derivatives -----------------------------------------------------------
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

"""Convergence conditions of PD-type ILC laws on the linearised 3R arm (or any built-in model).

The plant is linearised along the reference (states read off the reference, inputs by
inverse dynamics) with the exact RK4/ZOH step Jacobians, and each law's trial-to-trial
operator ``T`` (:class:`~ilc_cosim.analysis.operators.IlcOperator`) is examined:

* ``spectral_radius = rho(T)``: decided exactly by the diagonal blocks of the block
  lower-triangular ``T`` (``I`` for current-trial feedback and lead 0, so ``rho = 1``
  there: no finite-horizon guarantee; ``I - K_{k+1} C_{k+1} B_k`` with lead 1). It is the
  rate as the iteration count goes to infinity, reached only after transients that grow
  with the trial length (``T`` is far from normal).
* ``norm_bound = ||T||_2``: the smallest ``c`` with ``||u_{j+1} - u_j|| <= c ||u_j -
  u_{j-1}||`` for every trial; it is attained (by the top singular vector), so it is the
  per-iteration factor that can be checked against a simulation.

For current-trial PD on a sampled plant, ``rho(T) = 1`` always (no input acts within its
own sample) and ``||T||_2 >= 1``: the D-term on the measured rate sees the velocity one
step late, so near the Nyquist frequency ``S ~ 1 / (1 - kd dt / (2 m))`` per joint (m the
effective inertia) and high-frequency error is amplified, not learned. The low-frequency
band, where the tracking error of a smooth reference lives, contracts strongly; see the
``frequency`` entry of the report.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np

from ilc_cosim.analysis.frequency import (
    frozen_symbol_rate,
    sensitivity_response,
    sensitivity_system,
)
from ilc_cosim.analysis.lifted import largest_singular_value
from ilc_cosim.analysis.linearise import (
    LinearisedTrajectory,
    linearise_along,
    lti_rk4,
    reference_states,
)
from ilc_cosim.analysis.operators import IlcOperator, gain_matrices
from ilc_cosim.analysis.verdict import (
    ConvergenceReport,
    WorstCase,
    assumptions_of,
    zero_error_gains,
)
from ilc_cosim.config import ExperimentConfig
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning.gains import SelfLearningGains
from ilc_cosim.learning.law import LearningLaw
from ilc_cosim.reference import time_grid

__all__ = [
    "LinearisedExperiment",
    "linearise_experiment",
    "operator_for",
    "analyze_law",
]


@dataclass(frozen=True)
class LinearisedExperiment:
    """The plant of an experiment linearised along its reference (shared by its laws)."""

    lin: LinearisedTrajectory
    lti_plant: Any
    n: int
    has_velocity: bool
    t: np.ndarray
    description: str


def linearise_experiment(
    config: ExperimentConfig, *, duration: float | None = None
) -> LinearisedExperiment:
    """Linearise ``config``'s built-in model along its reference.

    Parameters
    ----------
    config : ExperimentConfig
    duration : float or None
        Analyse only the first ``duration`` s of the trial (default: the whole trial).

    Raises
    ------
    ConfigError
        For a third-party FMU (no symbolic model to differentiate).
    """
    from ilc_cosim.model import load_builtin_model

    pc = config.plant
    if pc.model is None:
        raise ConfigError("analysis: expected a built-in model (plant.model), got an FMU")
    model = load_builtin_model(pc.model)
    p = model.parameter_vector(pc.parameters)
    dt = config.trial.step
    t = time_grid(duration or config.trial.duration, dt)
    values, rates = config.reference.evaluate(t)
    order = [config.reference.signal_names.index(nm) for nm in pc.outputs]
    r, rd = values[:, order], rates[:, order]
    x, u = reference_states(model, pc.outputs, pc.velocities, r, rd, p, dt)
    rows = tuple(pc.outputs) + tuple(pc.velocities)
    lin = linearise_along(model, x, u, p, dt, rows, pc.n_substeps)
    lti = lti_rk4(model, x[0], u[0], p, rows, dt, pc.n_substeps)
    text = (
        f"LTV along the reference of model {pc.model!r}: exact CasADi Jacobians of the RK4 "
        f"step ({pc.n_substeps} substep(s), dt = {dt:g} s, ZOH input), {len(t)} samples "
        f"over {t[-1]:g} s; inputs by inverse dynamics of the reference"
    )
    return LinearisedExperiment(lin, lti, len(pc.outputs), bool(pc.velocities), t, text)


def operator_for(
    le: LinearisedExperiment, law: LearningLaw, kp: np.ndarray, kd: np.ndarray
) -> IlcOperator:
    """The trial-to-trial operator of ``law`` with frozen gains ``kp``, ``kd`` on ``le``."""
    lin = le.lin
    if not le.has_velocity:
        if np.any(kd != 0):
            raise ConfigError(
                f"law {law.name!r}: the analysis needs velocity outputs for a D-term "
                "(finite-difference error rates are not modelled)"
            )
        lin = LinearisedTrajectory(lin.A, lin.B, lin.C[:, : le.n], lin.x, lin.u, lin.dt)
        k = gain_matrices(kp, None, lin.n_steps + 1)
    else:
        k = gain_matrices(kp, kd, lin.n_steps + 1)
    return IlcOperator(lin, k, law.acts_in_trial, law.learns_between_trials, law.lead)


def analyze_law(
    config: ExperimentConfig,
    law: LearningLaw,
    *,
    linearised: LinearisedExperiment | None = None,
    norm_tol: float = 1e-4,
    worst_case_duration: float | None = 2.0,
    grid: int = 5,
    n_frozen: int = 21,
    _cache: dict | None = None,
) -> ConvergenceReport:
    """Convergence report of ``law`` on ``config``'s plant along the reference.

    Parameters
    ----------
    config : ExperimentConfig
    law : LearningLaw
    linearised : LinearisedExperiment or None
        A linearisation to reuse (:func:`linearise_experiment`).
    norm_tol : float
        Relative tolerance of the ARPACK norm estimate.
    worst_case_duration : float or None
        Horizon (s) of the norms at the gain-box corners (``None``: the whole trial).
    grid : int
        Points per axis of the gain-box grid (spectral radius only).
    n_frozen : int
        Frozen times (evenly spread) at which the LTI symbol rate is evaluated.
    """
    le = linearised if linearised is not None else linearise_experiment(config)
    cache = {} if _cache is None else _cache
    n = le.n
    kp0, kd0 = zero_error_gains(law, n)
    rho, norm, radii = _evaluate(le, law, kp0, kd0, norm_tol, cache)
    assumptions = assumptions_of(law)
    worst = None
    if isinstance(law.gains, SelfLearningGains):
        le_wc = le
        if worst_case_duration is not None and worst_case_duration < le.t[-1]:
            le_wc = linearise_experiment(config, duration=worst_case_duration)
            assumptions.append(f"gain-box corner norms on the first {worst_case_duration:g} s")
        worst = _worst_case(le_wc, law, norm_tol, grid, cache)
    freq, curves = None, {"t": le.t[:-1], "block_radii": radii}
    if law.acts_in_trial:
        kd = kd0 if le.has_velocity else None
        plant = le.lti_plant if le.has_velocity else le.lti_plant[: n, :]
        resp = sensitivity_response(sensitivity_system(plant, kp0, kd))
        freq = {"point": "first sample of the reference (LTI, RK4 step Jacobians)",
                **resp.to_dict()}
        curves.update(omega=resp.omega, sensitivity=resp.magnitude)
    op = operator_for(le, law, kp0, kd0)
    lin = op.lin
    times = np.unique(np.linspace(0, lin.n_steps - 1, n_frozen).astype(int))
    rate = max(
        frozen_symbol_rate(lin.A[i], lin.B[i], lin.C[i], op.K[i], lin.dt, current=op.current,
                           previous=op.previous, lead=op.lead)[0]
        for i in times
    )
    return ConvergenceReport(
        law=law.name, mode=law.mode, spectral_radius=rho, norm_bound=norm,
        asymptotic_rate=rate,
        converges=rho < 1.0, monotonic=norm < 1.0, predicted_contraction=norm,
        linearisation=le.description, assumptions=tuple(assumptions), worst_case=worst,
        frequency=freq, curves=curves,
    )


def _evaluate(
    le: LinearisedExperiment, law: LearningLaw, kp: np.ndarray, kd: np.ndarray,
    tol: float, cache: dict,
) -> tuple[float, float, np.ndarray]:
    key = (id(le), law.mode, law.lead, kp.tobytes(), kd.tobytes())
    if key not in cache:
        op = operator_for(le, law, kp, kd)
        norm = largest_singular_value(op.operator(), tol=tol)
        cache[key] = (op.spectral_radius(), norm, op.block_radii())
    return cache[key]


def _worst_case(
    le: LinearisedExperiment, law: LearningLaw, tol: float, grid: int, cache: dict
) -> WorstCase:
    (kp_lo, kp_hi), (kd_lo, kd_hi) = (
        tuple(np.asarray(b, float).ravel() for b in pair) for pair in law.gains.bounds(le.n)
    )
    corners = []
    for (pn, kp), (dn, kd) in itertools.product(
        (("kp_min", kp_lo), ("kp_max", kp_hi)), (("kd_min", kd_lo), ("kd_max", kd_hi))
    ):
        rho, norm, _ = _evaluate(le, law, kp, kd, tol, cache)
        corners.append({"corner": f"{pn},{dn}", "kp": kp.tolist(), "kd": kd.tolist(),
                        "spectral_radius": rho, "norm_bound": norm})
    grid_rho = 0.0
    for a, b in itertools.product(np.linspace(0, 1, grid), repeat=2):
        op = operator_for(le, law, kp_lo + a * (kp_hi - kp_lo), kd_lo + b * (kd_hi - kd_lo))
        grid_rho = max(grid_rho, op.spectral_radius())
    worst = max(corners, key=lambda c: (c["spectral_radius"], c["norm_bound"]))
    return WorstCase(
        converges=max(grid_rho, *(c["spectral_radius"] for c in corners)) < 1.0,
        monotonic=all(c["norm_bound"] < 1.0 for c in corners),
        worst_corner=worst["corner"], corners=tuple(corners),
        grid_max_spectral_radius=grid_rho,
    )

"""Convergence conditions of ILC laws on the linearised plant (any built-in model).

The plant is linearised along the reference (states read off the reference, inputs by
inverse dynamics) with the exact RK4/ZOH step Jacobians. Each law, with everything it
does between trials (Q-filter, forgetting, lead, stored or unstored feedback), is the
linear map ``T`` of :class:`~ilc_cosim.analysis.learning_map.LearningMap` on the stored
input, and its verdict (:mod:`ilc_cosim.analysis.verdict`) is worded from ``||T||_2``, the
transient growth ``max_k ||T^k||`` and the rate per trial the iteration settles to over a
stated horizon. The frozen-time symbol rate (frequency view) is reported beside it.

For current-trial PD on a sampled plant without a Q-filter, ``rho(T) = 1`` exactly (no
input acts within its own sample) and ``||T||_2 >= 1``: the D-term on the measured rate
sees the velocity one step late and high-frequency error is amplified, not learned.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ilc_cosim.analysis.frequency import (
    learning_symbol_rate,
    sensitivity_response,
    sensitivity_system,
)
from ilc_cosim.analysis.growth import transient_growth
from ilc_cosim.analysis.learning_map import LearningMap
from ilc_cosim.analysis.lifted import largest_singular_value
from ilc_cosim.analysis.linearise import (
    LinearisedTrajectory,
    linearise_along,
    lti_rk4,
    reference_states,
)
from ilc_cosim.analysis.operators import IlcOperator, gain_matrices
from ilc_cosim.analysis.qfilter_operator import QFilterOperator
from ilc_cosim.analysis.verdict import (
    ConvergenceReport,
    assumptions_of,
    word_verdict,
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
    "law_gain_arrays",
    "learning_map_for",
    "analyze_law",
    "map_figures",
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


def law_gain_arrays(
    law: LearningLaw, n: int, n_samples: int, has_velocity: bool,
    e: np.ndarray | None = None, de: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-sample incremental gains ``(Kc, Kl)``, each ``(n_samples, n, nz)``.

    ``Kc`` acts in the trial (the law's own PD term in modes ``current`` / ``both``, the
    fixed ``feedback`` in mode ``parallel``), ``Kl`` between trials (modes ``previous``,
    ``both``, ``parallel``). The law's gains are the Jacobian of its PD term
    ``kp(e) e + kd(e) de`` with respect to ``(e, de)``: at zero error, or along the
    recorded ``e``, ``de`` (``(n_samples, n)`` arrays) when given. ``nz = 2 n`` with
    velocity outputs, else ``n`` (P-type only).

    Raises
    ------
    ConfigError
        For a D-term without velocity outputs (finite-difference rates are not modelled).
    """
    if e is None:
        kp, kd = zero_error_gains(law, n)
        kp, kd = np.broadcast_to(kp, (n_samples, n)), np.broadcast_to(kd, (n_samples, n))
    else:
        jac = law.increment_jacobians(n).map(n_samples)
        dp, dd = (np.asarray(m) for m in jac(np.asarray(e, float).T, np.asarray(de, float).T))
        # mapped jacobians come back as (n, n * n_samples) blocks: take each diagonal
        kp = np.stack([np.diag(dp[:, i * n:(i + 1) * n]) for i in range(n_samples)])
        kd = np.stack([np.diag(dd[:, i * n:(i + 1) * n]) for i in range(n_samples)])
    fb_kp = fb_kd = None
    if law.feedback is not None:
        fb_kp, fb_kd = zero_error_gains(dataclass_law(law.feedback), n)
    if not has_velocity:
        used = [kd] if law.mode != "parallel" else [kd, fb_kd]
        if any(np.any(k != 0) for k in used if k is not None):
            raise ConfigError(
                f"law {law.name!r}: the analysis needs velocity outputs for a D-term "
                "(finite-difference error rates are not modelled)")
    learn = gain_matrices(kp, kd if has_velocity else None, n_samples)
    zero = np.zeros_like(learn)
    if law.mode == "current":
        return learn, zero
    if law.mode == "previous":
        return zero, learn
    if law.mode == "both":
        return learn, learn.copy()
    fb = gain_matrices(fb_kp, fb_kd if has_velocity else None, n_samples)
    return fb, learn


def dataclass_law(gains: Any) -> LearningLaw:
    """A throw-away current-mode law with ``gains`` (to differentiate its PD term)."""
    return LearningLaw(name="feedback", gains=gains)


def learning_map_for(
    le: LinearisedExperiment, law: LearningLaw, *, e: np.ndarray | None = None,
    de: np.ndarray | None = None,
) -> LearningMap:
    """The :class:`LearningMap` of ``law`` on ``le`` (gains at zero error or along ``e``)."""
    lin = le.lin
    n_samples = lin.n_steps + 1
    if not le.has_velocity:
        lin = LinearisedTrajectory(lin.A, lin.B, lin.C[:, : le.n], lin.x, lin.u, lin.dt)
    kc, kl = law_gain_arrays(law, le.n, n_samples, le.has_velocity, e, de)
    q = QFilterOperator(law.q_filter, n_samples, lin.dt) if law.q_filter is not None else None
    return LearningMap(lin, kc, kl, lead=law.lead, store_applied=law.stores_applied_input,
                       forgetting=law.forgetting, q=q)


def _map_figures(tmap: LearningMap, horizon: int, norm_tol: float) -> dict[str, Any]:
    import dataclasses

    norm = largest_singular_value(tmap.operator(), tol=norm_tol)
    growth = transient_growth(tmap, horizon)
    if norm > growth.amplification[0]:  # ||T^1|| = ||T||_2: the ARPACK figure is tighter
        amp = growth.amplification.copy()
        amp[0] = norm
        i = int(np.argmax(amp))
        growth = dataclasses.replace(growth, amplification=amp, peak=float(amp[i]),
                                     peak_trial=i + 1)
    rho = tmap.spectral_radius() if tmap.block_triangular() else float("nan")
    return {"norm": norm, "growth": growth, "rho": rho}


def map_figures(tmap: LearningMap, *, horizon: int = 60, norm_tol: float = 1e-3
                ) -> dict[str, Any]:
    """``||T||_2``, the transient growth over ``horizon`` trials and ``rho(T)`` (exact
    when block triangular, else NaN) of a learning map."""
    return _map_figures(tmap, horizon, norm_tol)


def _symbol(le: LinearisedExperiment, law: LearningLaw, tmap: LearningMap, n_frozen: int
            ) -> tuple[float, np.ndarray, np.ndarray]:
    lin = tmap.lin
    q_gain = None
    omega = np.linspace(0.0, np.pi / lin.dt, 400)
    if law.q_filter is not None:
        from scipy.signal import freqz

        b, a = law.q_filter.coefficients(lin.dt)
        q_gain = np.abs(freqz(b, a, worN=omega * lin.dt)[1]) ** 2
    times = np.unique(np.linspace(0, lin.n_steps - 1, n_frozen).astype(int))
    best, radius = 0.0, None
    for i in times:
        rate, _, om, rad = learning_symbol_rate(
            lin.A[i], lin.B[i], lin.C[i], tmap.kc[i], tmap.kl[i], lin.dt, lead=law.lead,
            store_applied=law.stores_applied_input, forgetting=law.forgetting,
            q_gain=q_gain, n_freq=len(omega))
        if rate > best or radius is None:
            best = max(best, rate)
            radius = np.fmax(radius, rad) if radius is not None else rad
        else:
            radius = np.fmax(radius, rad)
    return best, omega, radius


def analyze_law(
    config: ExperimentConfig,
    law: LearningLaw,
    *,
    linearised: LinearisedExperiment | None = None,
    horizon: int = 60,
    norm_tol: float = 1e-3,
    n_frozen: int = 11,
    along: tuple[np.ndarray, np.ndarray] | None = None,
) -> ConvergenceReport:
    """Convergence report of ``law`` on ``config``'s plant along the reference.

    Parameters
    ----------
    config : ExperimentConfig
    law : LearningLaw
    linearised : LinearisedExperiment or None
        A linearisation to reuse (:func:`linearise_experiment`).
    horizon : int
        Trials over which the transient growth and the settled rate are estimated.
    norm_tol : float
        Relative tolerance of the ARPACK norm estimate.
    n_frozen : int
        Frozen times (evenly spread) at which the symbol rate is evaluated.
    along : (e, de) or None
        A recorded trial's error and rate, ``(n_samples, n)``: self-learning laws are also
        analysed with the incremental gains along it (``along_trial``).
    """
    le = linearised if linearised is not None else linearise_experiment(config)
    n = le.n
    tmap = learning_map_for(le, law)
    figs = _map_figures(tmap, horizon, norm_tol)
    growth = figs["growth"]
    kind, text = word_verdict(figs["norm"], growth.rate, growth.peak, growth.peak_trial,
                              horizon)
    symbol, omega, radius = _symbol(le, law, tmap, n_frozen)
    curves: dict[str, np.ndarray] = {"t": le.t, "omega": omega, "symbol": radius,
                                     "amplification": growth.amplification}
    freq = None
    if law.acts_in_trial:
        kp0, kd0 = (zero_error_gains(law, n) if law.feedback is None
                    else zero_error_gains(dataclass_law(law.feedback), n))
        kd = kd0 if le.has_velocity else None
        plant = le.lti_plant if le.has_velocity else le.lti_plant[: n, :]
        resp = sensitivity_response(sensitivity_system(plant, kp0, kd))
        freq = {"point": "first sample of the reference (LTI, RK4 step Jacobians)",
                **resp.to_dict()}
        curves.update(sensitivity_omega=resp.omega, sensitivity=resp.magnitude)
    along_trial = None
    if along is not None and isinstance(law.gains, SelfLearningGains):
        along_trial = _along_trial(le, law, along, horizon, norm_tol)
    return ConvergenceReport(
        law=law.name, mode=law.mode, spectral_radius=figs["rho"], norm_bound=figs["norm"],
        converges=kind in ("monotonic", "converges"), monotonic=kind == "monotonic",
        predicted_contraction=figs["norm"], linearisation=le.description,
        assumptions=tuple(assumptions_of(law)), asymptotic_rate=symbol,
        growth_rate=growth.rate, transient=growth.to_dict(), verdict=kind,
        verdict_text=text, along_trial=along_trial, frequency=freq, curves=curves,
    )


def _along_trial(le: LinearisedExperiment, law: LearningLaw,
                 along: tuple[np.ndarray, np.ndarray], horizon: int, norm_tol: float
                 ) -> dict[str, Any]:
    e, de = (np.asarray(a, float)[: le.lin.n_steps + 1, : le.n] for a in along)
    tmap = learning_map_for(le, law, e=e, de=de)
    figs = _map_figures(tmap, horizon, norm_tol)
    g = figs["growth"]
    kind, text = word_verdict(figs["norm"], g.rate, g.peak, g.peak_trial, horizon)
    kc_or_kl = tmap.kc if law.acts_in_trial else tmap.kl
    n = le.n
    kp_inc = np.stack([np.diagonal(kc_or_kl[:, :, :n], axis1=1, axis2=2)], 0)[0]
    (kp_lo, kp_hi), _ = (tuple(np.asarray(b, float).ravel() for b in pair)
                         for pair in law.gains.bounds(n))
    width = np.maximum(kp_hi - kp_lo, 1e-300)
    outside = (kp_inc < kp_lo - 0.1 * width) | (kp_inc > kp_hi + 0.1 * width)
    return {
        "norm_bound": figs["norm"], "growth_rate": g.rate, "transient_peak": g.peak,
        "verdict": kind, "verdict_text": text,
        "kp_incremental_range": [float(np.min(kp_inc)), float(np.max(kp_inc))],
        "fraction_outside_gain_box": [float(x) for x in outside.mean(axis=0)],
        "note": "incremental gain d(kp(e) e + kd(e) de)/de = kp(e) + kp'(e) e + kd'(e) de "
                "along the recorded trial; the box [a_p, a_p + b_p] bounds kp(e) only, "
                "not the incremental gain",
    }

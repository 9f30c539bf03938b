"""Design: the largest Q-filter bandwidth for which a law's learning map contracts.

For a zero-phase Q-filter the frozen-time symbol of the learning map factors as
``T(w) = Q(w) M(w)`` with ``Q(w) = |H(e^{jw dt})|^2`` real in ``[0, 1]`` and ``M`` the
unfiltered map (:func:`~ilc_cosim.analysis.frequency.learning_symbol_rate`), so

    rate(f_c) = max_w Q_{f_c}(w) rho(M(w))

is computed from ``rho(M)`` on a grid once, and it grows with the cut-off ``f_c`` (a
Butterworth gain grows with its cut-off at every frequency). The design is the largest
``f_c`` with ``rate(f_c) <= 1 - margin``, found by bisection on a log scale, over the
frequencies a frozen-time view can speak for: ``f >= f_low`` (default ``3 / T``; below a
few periods per trial the time-varying plant has no meaningful frequency response, and
gravity's pose-dependent stiffness makes the frozen symbol there say nothing about the
lifted map). The candidate is then checked on the lifted map itself (the rate per trial
the block power iteration settles to); if the check fails, the cut-off is lowered by 20 %
until it passes. The bandwidth
trades what is learned for robustness: error components below the cut-off are learned
away at the law's own rate; components above it are not learned (``Q ~ 0``) and remain
in the settled error, the floor. The designed map is then checked on the lifted operator
(``||T||_2``, the transient growth and the settled rate over a horizon).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ilc_cosim.analysis.conditions import (
    LinearisedExperiment,
    learning_map_for,
    map_figures,
)
from ilc_cosim.analysis.frequency import learning_symbol_rate
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning.filters import QFilter
from ilc_cosim.learning.law import LearningLaw

__all__ = ["BandwidthDesign", "design_bandwidth", "unfiltered_radius", "filtered_rate"]


@dataclass(frozen=True)
class BandwidthDesign:
    """The designed Q-filter of one law and the checks of the designed map.

    Attributes
    ----------
    law : str
    cutoff : float or None
        Designed cut-off, Hz; None when the unfiltered map already meets the margin
        (no filter needed) -- then ``law`` is returned unchanged.
    feasible : bool
        Whether some cut-off in the search range meets the margin.
    rate : float
        ``rate(cutoff)`` of the symbol (<= 1 - margin when feasible).
    unfiltered_rate : float
        ``max_w rho(M(w))`` without a filter.
    margin : float
    norm_bound, growth_rate, transient_peak : float
        Lifted checks of the designed map (``||T||_2``, the settled rate, ``max ||T^k||``).
    verdict : str
        Verdict kind of the designed map.
    designed : LearningLaw
        The law with the designed filter.
    reason : str
        One sentence: why this cut-off.
    """

    law: str
    cutoff: float | None
    feasible: bool
    rate: float
    unfiltered_rate: float
    margin: float
    norm_bound: float
    growth_rate: float
    transient_peak: float
    verdict: str
    designed: LearningLaw
    reason: str

    def to_dict(self) -> dict:
        """JSON-ready form (without the law object)."""
        d = dataclasses.asdict(self)
        d.pop("designed")
        return d


def unfiltered_radius(le: LinearisedExperiment, law: LearningLaw, *, n_frozen: int = 11,
                      n_freq: int = 2000) -> tuple[np.ndarray, np.ndarray]:
    """``(omega, max_t rho(M_t(w)))``: the unfiltered symbol radius, worst over frozen times."""
    base = dataclasses.replace(law, q_filter=None)
    tmap = learning_map_for(le, base)
    lin = tmap.lin
    times = np.unique(np.linspace(0, lin.n_steps - 1, n_frozen).astype(int))
    radius = None
    omega = None
    for i in times:
        _, _, omega, rad = learning_symbol_rate(
            lin.A[i], lin.B[i], lin.C[i], tmap.kc[i], tmap.kl[i], lin.dt, lead=base.lead,
            store_applied=base.stores_applied_input, forgetting=base.forgetting,
            n_freq=n_freq)
        radius = rad if radius is None else np.fmax(radius, rad)
    return omega, radius


def filtered_rate(q: QFilter, omega: np.ndarray, radius: np.ndarray, dt: float,
                  f_low: float = 0.0) -> float:
    """``max_{f >= f_low} Q(w) rho(M(w))`` for the filter ``q`` (its ``|H|^2``)."""
    from scipy.signal import freqz

    b, a = q.coefficients(dt)
    gain = np.abs(freqz(b, a, worN=omega * dt)[1]) ** 2
    keep = omega >= 2 * np.pi * f_low
    return float(np.nanmax((gain * radius)[keep]))


def design_bandwidth(
    le: LinearisedExperiment, law: LearningLaw, *, margin: float = 0.01, order: int = 2,
    method: str = "dct", f_min: float = 0.01, horizon: int = 60, n_frozen: int = 11,
    f_low: float | None = None,
) -> BandwidthDesign:
    """The largest Q-filter cut-off for which ``law``'s map contracts with ``margin``.

    Parameters
    ----------
    le : LinearisedExperiment
    law : LearningLaw
        Its own Q-filter, if any, is replaced.
    margin : float
        Required ``1 - rate`` (e.g. 0.01: every frequency contracts by at least 1 % per
        trial once past the transient).
    order, method : int, str
        Of the designed :class:`~ilc_cosim.learning.QFilter`.
    f_min : float
        Lowest cut-off tried, Hz (the search range ends at 0.45 / dt).
    horizon : int
        Trials of the lifted check.
    f_low : float or None
        Lowest frequency the symbol criterion looks at, Hz (default ``3 / T``).
    """
    if not 0.0 < margin < 1.0:
        raise ConfigError(f"design: margin expected in (0, 1), got {margin!r}")
    dt = le.lin.dt
    if f_low is None:
        f_low = 3.0 / (le.lin.n_steps * dt)
    omega, radius = unfiltered_radius(le, law, n_frozen=n_frozen)
    radius = np.where(omega >= 2 * np.pi * f_low, radius, 0.0)
    unfiltered = float(np.nanmax(radius))
    target = 1.0 - margin
    f_max = 0.45 / dt
    if unfiltered <= target:
        cutoff, rate, feasible = None, unfiltered, True
        designed = dataclasses.replace(law, q_filter=None)
        reason = (f"the unfiltered map already contracts with margin {margin:g} at every "
                  f"frequency above {f_low:.3g} Hz (rate {unfiltered:.4g}); no Q-filter needed")
    else:
        def rate_at(fc: float) -> float:
            return filtered_rate(QFilter(fc, order, method), omega, radius, dt, f_low)

        lo, hi = np.log(f_min), np.log(f_max)
        feasible = rate_at(f_min) <= target
        if feasible:
            if rate_at(f_max) <= target:
                lo = hi
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if rate_at(float(np.exp(mid))) <= target:
                    lo = mid
                else:
                    hi = mid
        cutoff = float(np.exp(lo))
        rate = rate_at(cutoff)
        designed = dataclasses.replace(law, q_filter=QFilter(float(f"{cutoff:.4g}"), order,
                                                             method))
        worst_hz = float(omega[int(np.nanargmax(radius))] / (2 * np.pi))
        reason = (f"unfiltered, the map grows by up to {unfiltered:.4g} per trial (at "
                  f"{worst_hz:.3g} Hz); the largest {method} Butterworth cut-off (order "
                  f"{order}) that brings every frequency above {f_low:.3g} Hz to <= "
                  f"{target:.4g} is "
                  f"{cutoff:.4g} Hz" if feasible else
                  f"no cut-off above {f_min:g} Hz brings the map below {target:.4g} "
                  f"(rate {rate:.4g} at {f_min:g} Hz): change the gains or the structure")
    from ilc_cosim.analysis.verdict import word_verdict

    for _ in range(10):
        figs = map_figures(learning_map_for(le, designed), horizon=horizon)
        g = figs["growth"]
        kind, _ = word_verdict(figs["norm"], g.rate, g.peak, g.peak_trial, horizon)
        if kind == "monotonic" or g.rate <= target or cutoff is None or not feasible:
            break
        cutoff *= 0.8  # the lifted map disagrees with the frozen-time view: back off
        designed = dataclasses.replace(law, q_filter=QFilter(float(f"{cutoff:.4g}"), order,
                                                             method))
        rate = filtered_rate(designed.q_filter, omega, radius, dt, f_low)
        reason += f"; lowered to {cutoff:.4g} Hz by the lifted check"
    else:
        feasible = False
    return BandwidthDesign(
        law=law.name, cutoff=None if cutoff is None else designed.q_filter.cutoff,
        feasible=feasible, rate=rate, unfiltered_rate=unfiltered, margin=margin,
        norm_bound=figs["norm"], growth_rate=g.rate, transient_peak=g.peak, verdict=kind,
        designed=designed, reason=reason,
    )


@dataclass(frozen=True)
class ExperimentDesign:
    """The designed experiment: one :class:`BandwidthDesign` per law, the experiment with
    the designed filters, its TOML text, and the co-simulation check.

    Attributes
    ----------
    designs : tuple of BandwidthDesign
    config : ExperimentConfig
    toml : str
    check : dict
        Per law: ``trials`` run, ``verdict``, max |e| of the tracked signals at the first,
        the middle and the last trial, ``settled`` (last within 5 % of the middle),
        ``peak_input`` (largest over all trials, input units) and ``saturated_trials``.
    seconds : float
        Wall time of the design and its check, s.
    """

    designs: tuple[BandwidthDesign, ...]
    config: object
    toml: str
    check: dict
    seconds: float


def design_experiment(config, *, margin: float = 0.01, check_trials: int = 100,
                      order: int = 2, method: str = "dct", horizon: int = 60,
                      quiet: bool = True) -> ExperimentDesign:
    """Design the Q-filter of every law of ``config`` (:func:`design_bandwidth`) and check
    the designed experiment by a co-simulation of ``check_trials`` trials (0: no check)."""
    import time

    from ilc_cosim.analysis.conditions import linearise_experiment
    from ilc_cosim.config_writer import experiment_toml

    start = time.perf_counter()
    le = linearise_experiment(config)
    designs = tuple(design_bandwidth(le, law, margin=margin, order=order, method=method,
                                     horizon=horizon) for law in config.laws)
    designed = dataclasses.replace(config, laws=tuple(d.designed for d in designs))
    check: dict = {}
    if check_trials > 0:
        check = _check(dataclasses.replace(designed, iterations=check_trials), quiet)
    header = (f"Designed by `ilc-cosim design` from {config.source}: the largest Q-filter\n"
              f"cut-off per law for which the linearised learning map contracts by at least\n"
              f"{margin:g} per trial at every frequency (frozen-time symbol), checked on the\n"
              f"lifted map over {horizon} trials"
              + (f" and by a co-simulation of {check_trials} trials." if check_trials else "."))
    comments = {}
    for d in designs:
        lines = [d.reason, f"lifted check: {d.verdict}, ||T||_2 = {d.norm_bound:.4g}, rate "
                 f"{d.growth_rate:.4g} per trial, peak ||T^k|| {d.transient_peak:.3g}"]
        c = check.get(d.law)
        if c:
            lines.append(f"co-simulation ({c['trials']} trials): max|e| {c['first']:.3g} -> "
                         f"{c['last']:.3g} rad, {'settled' if c['settled'] else 'NOT settled'}"
                         f", peak |u| {c['peak_input']:.4g}")
        comments[d.law] = "\n".join(lines)
    text = experiment_toml(designed, header=header, law_comments=comments)
    return ExperimentDesign(designs, designed, text, check, time.perf_counter() - start)


def _check(cfg, quiet: bool) -> dict:
    from ilc_cosim.master.experiment import run_experiment

    result = run_experiment(cfg, quiet=quiet)
    out = {}
    for lr in result.laws:
        errs = [m.max_tracked_error for m in lr.metrics]
        mid = errs[(len(errs) - 1) // 2]
        out[lr.law.name] = {
            "trials": len(errs), "verdict": lr.verdict.status, "first": errs[0],
            "middle": mid, "last": errs[-1],
            "settled": bool(len(errs) > 1 and abs(errs[-1] - mid) <= 0.05 * mid),
            "peak_input": max(max(m.peak_input.values()) for m in lr.metrics),
            "saturated_trials": sum(1 for m in lr.metrics if m.saturated),
        }
    return out

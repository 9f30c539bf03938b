"""The paper's claim, judged: is self-learning PD-ILC "faster" and "more accurate" than
fixed-gain PD-ILC, and under which protocol of comparison?

Definitions (max |e| over the tracked joints of a trial, rad):

* **faster**: fewer trials to reach 1e-2 rad and 1e-3 rad; the error at trials 1-5;
* **more accurate**: the error at trial 30 and the best error within the first 100.

Protocols:

* **(a) equal gains at zero error** -- the laws as configured (``kp(0) = Kp``,
  ``kd(0) = Kd``);
* **(b) equal peak torque in trial 1** -- the fixed law's gains ``(Kp, Kd)`` scaled by one
  factor until its trial-1 peak |u| equals the self-learning law's (bisection);
* **(c) each law's best over a gain sweep** under one torque cap and one Nyquist-growth
  bound: the high-frequency growth of current-trial PD depends on ``Kd`` only, so ``Kd``
  (``kd(0)`` for self-learning) is held equal and the P gain (``Kp``; ``a_p = b_p``) is
  swept; a run counts only up to the last trial whose peak |u| stays under the cap.

Every figure comes from co-simulated runs of the experiment's own plant.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ilc_cosim.config import ExperimentConfig
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning import FixedGains, LearningLaw, SelfLearningGains

__all__ = ["ClaimStudy", "LawFigures", "claim_study", "law_figures", "format_claim"]

THRESHOLDS = (1e-2, 1e-3)
#: errors within this relative difference are a tie (the laws share their settled floor)
TIE_RTOL = 0.01
#: shown when a run stopped (diverged, or hit the torque cap) before the trials measured
NA = "n/a (run stopped)"


@dataclass(frozen=True)
class LawFigures:
    """Figures of one law's run (errors in rad, trials 1-based; None: not reached)."""

    errors: tuple[float, ...]
    to_1e2: int | None
    to_1e3: int | None
    early: tuple[float, ...]
    at_30: float | None
    best_100: float
    usable: int
    peak_first: float

    def to_dict(self) -> dict:
        """JSON-ready form (without the per-trial errors)."""
        d = dataclasses.asdict(self)
        d.pop("errors")
        return d


def law_figures(errors: Sequence[float], peaks: Sequence[float], cap: float | None
                ) -> LawFigures:
    """:class:`LawFigures` of one run's per-trial max |e| and peak |u|, cut at the first
    trial whose peak exceeds ``cap`` (and at the first non-finite error)."""
    e = np.asarray(errors, float)
    p = np.asarray(peaks, float)
    usable = len(e)
    bad = ~np.isfinite(e) | (p > cap if cap is not None else np.zeros(len(p), bool))
    if bad.any():
        usable = int(np.argmax(bad))
    e_ok = e[:usable]

    def first(thr: float) -> int | None:
        hit = np.nonzero(e_ok <= thr)[0]
        return int(hit[0]) + 1 if len(hit) else None

    return LawFigures(
        errors=tuple(map(float, e)), to_1e2=first(1e-2), to_1e3=first(1e-3),
        early=tuple(map(float, e_ok[:5])), at_30=float(e_ok[29]) if usable >= 30 else None,
        best_100=float(np.min(e_ok[:100])) if usable else float("nan"), usable=usable,
        peak_first=float(p[0]) if len(p) else float("nan"),
    )


@dataclass(frozen=True)
class ClaimStudy:
    """The claim table of one experiment.

    Attributes
    ----------
    experiment : str
    rows : tuple of dict
        ``claim``, ``protocol``, ``measure``, ``pd``, ``self_learning`` (figures as text)
        and ``verdict`` ("holds", "does not hold", "tie").
    protocols : dict
        Per protocol: the figures of both laws and how they were set up.
    """

    experiment: str
    rows: tuple[dict, ...]
    protocols: dict

    def to_dict(self) -> dict:
        """JSON-ready form."""
        return {"experiment": self.experiment, "rows": list(self.rows),
                "protocols": self.protocols}


def _run(cfg: ExperimentConfig, law: LearningLaw, trials: int) -> tuple[list, list]:
    import warnings

    from ilc_cosim.master.experiment import run_experiment

    stop = dataclasses.replace(cfg.stop, tolerance=None)
    with warnings.catch_warnings():  # the study's many runs would repeat the run's warnings
        warnings.simplefilter("ignore")
        result = run_experiment(dataclasses.replace(cfg, laws=(law,), iterations=trials,
                                                    stop=stop), quiet=True)
    ms = result.laws[0].metrics
    return [m.max_tracked_error for m in ms], [max(m.peak_input.values()) for m in ms]


def _scaled(law: LearningLaw, p_scale: float, d_scale: float) -> LearningLaw:
    g = law.gains
    if isinstance(g, FixedGains):
        gains = FixedGains(tuple(p_scale * v for v in g.kp), tuple(d_scale * v for v in g.kd))
    else:
        gains = dataclasses.replace(
            g, a_p=tuple(p_scale * v for v in g.a_p), b_p=tuple(p_scale * v for v in g.b_p),
            a_d=tuple(d_scale * v for v in g.a_d), b_d=tuple(d_scale * v for v in g.b_d))
    return dataclasses.replace(law, gains=gains)


def _pair(cfg: ExperimentConfig) -> tuple[LearningLaw, LearningLaw]:
    fixed = [law for law in cfg.laws if isinstance(law.gains, FixedGains)
             and law.mode == "current"]
    self_l = [law for law in cfg.laws if isinstance(law.gains, SelfLearningGains)]
    if not fixed or not self_l:
        raise ConfigError(f"{cfg.source}: the claim study needs a fixed-gain current-mode law "
                          "and a self-learning law")
    return fixed[0], self_l[0]


def _fmt(v: float | int | None, missing: str = "not reached") -> str:
    if v is None:
        return missing
    return str(v) if isinstance(v, int) else f"{v:.3g}"


def _compare(claim: str, protocol: str, measure: str, a: float | int | None,
             b: float | int | None, missing: str = "not reached") -> dict:
    """Row where lower is better; verdict on 'self-learning is better'. Errors within 1 %
    of each other are a tie (trial counts must be equal)."""
    big = float("inf")
    av, bv = (big if a is None else a), (big if b is None else b)
    close = (isinstance(av, float) and isinstance(bv, float) and np.isfinite(av)
             and np.isfinite(bv) and abs(av - bv) <= TIE_RTOL * max(abs(av), abs(bv)))
    if av == bv or close or (not np.isfinite(av) and not np.isfinite(bv)):
        verdict = "tie"
    else:
        verdict = "holds" if bv < av else "does not hold"
    return {"claim": claim, "protocol": protocol, "measure": measure, "pd": _fmt(a, missing),
            "self_learning": _fmt(b, missing), "verdict": verdict}


def _rows(protocol: str, pd: LawFigures, sl: LawFigures) -> list[dict]:
    rows = [
        _compare("faster", protocol, "trials to 1e-2 rad", pd.to_1e2, sl.to_1e2),
        _compare("faster", protocol, "trials to 1e-3 rad", pd.to_1e3, sl.to_1e3),
        _compare("faster", protocol, "mean max|e| trials 1-5 (rad)",
                 float(np.mean(pd.early)) if len(pd.early) == 5 else None,
                 float(np.mean(sl.early)) if len(sl.early) == 5 else None, NA),
        _compare("more accurate", protocol, "max|e| at trial 30 (rad)", pd.at_30, sl.at_30,
                 NA),
        _compare("more accurate", protocol, "best max|e| within 100 trials (rad)",
                 pd.best_100, sl.best_100),
    ]
    return rows


def _equal_peak_scale(cfg: ExperimentConfig, pd: LearningLaw, target: float) -> float:
    lo, hi = np.log(0.05), np.log(20.0)
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        s = float(np.exp(mid))
        _, peaks = _run(cfg, _scaled(pd, s, s), 1)
        if peaks[0] < target:
            lo = mid
        else:
            hi = mid
    return float(np.exp(0.5 * (lo + hi)))


def claim_study(cfg: ExperimentConfig, *, trials: int = 100, cap: float | None = None,
                p_scales: Sequence[float] = (0.5, 0.75, 1.0, 1.5, 2.0),
                protocols: Sequence[str] = ("a", "b", "c")) -> ClaimStudy:
    """Run the protocols of the module docstring on ``cfg``'s fixed and self-learning laws.

    Parameters
    ----------
    trials : int
        Trials per run (>= 30 so that "at trial 30" exists; 100 for "best within 100").
    cap : float or None
        Torque cap of protocol (c), input units (default: the largest configured plant
        limit, else 300).
    p_scales : sequence of float
        P-gain factors swept in protocol (c).
    """
    if trials < 30:
        raise ConfigError(f"claim_study: expected trials >= 30, got {trials}")
    pd, sl = _pair(cfg)
    if cap is None:
        cap = max(cfg.plant.input_limits) if cfg.plant.input_limits else 300.0
    rows: list[dict] = []
    info: dict = {}
    if "a" in protocols:
        fa, fb = (law_figures(*_run(cfg, law, trials), None) for law in (pd, sl))
        rows += _rows("(a) equal gains at zero error", fa, fb)
        info["a"] = {"pd": fa.to_dict(), "self_learning": fb.to_dict()}
    if "b" in protocols:
        _, sl_peaks = _run(cfg, sl, 1)
        s = _equal_peak_scale(cfg, pd, sl_peaks[0])
        fa = law_figures(*_run(cfg, _scaled(pd, s, s), trials), None)
        fb = law_figures(*_run(cfg, sl, trials), None)
        rows += _rows("(b) equal peak torque in trial 1", fa, fb)
        info["b"] = {"pd_gain_scale": s, "target_peak": sl_peaks[0], "pd": fa.to_dict(),
                     "self_learning": fb.to_dict()}
    if "c" in protocols:
        best: dict = {}
        for name, law in (("pd", pd), ("self_learning", sl)):
            figs = {float(s): law_figures(*_run(cfg, _scaled(law, s, 1.0), trials), cap)
                    for s in p_scales}
            best[name] = figs
        rows += _best_rows(best)
        info["c"] = {"cap": cap, "p_scales": list(map(float, p_scales)),
                     **{name: {str(s): f.to_dict() for s, f in figs.items()}
                        for name, figs in best.items()}}
    return ClaimStudy(cfg.name, tuple(rows), info)


def _best_rows(best: dict) -> list[dict]:
    protocol = "(c) best over Kp, equal Kd, torque cap"

    def pick(name: str, key: str) -> float | int | None:
        vals = [getattr(f, key) for f in best[name].values()]
        vals = [v for v in vals if v is not None and np.isfinite(v)]
        return min(vals) if vals else None

    def early(name: str) -> float | None:
        vals = [float(np.mean(f.early)) for f in best[name].values() if len(f.early) == 5]
        return min(vals) if vals else None

    return [
        _compare("faster", protocol, "trials to 1e-2 rad", pick("pd", "to_1e2"),
                 pick("self_learning", "to_1e2")),
        _compare("faster", protocol, "trials to 1e-3 rad", pick("pd", "to_1e3"),
                 pick("self_learning", "to_1e3")),
        _compare("faster", protocol, "mean max|e| trials 1-5 (rad)", early("pd"),
                 early("self_learning"), NA),
        _compare("more accurate", protocol, "max|e| at trial 30 (rad)", pick("pd", "at_30"),
                 pick("self_learning", "at_30"), NA),
        _compare("more accurate", protocol, "best max|e| within 100 trials (rad)",
                 pick("pd", "best_100"), pick("self_learning", "best_100")),
    ]


def format_claim(study: ClaimStudy) -> str:
    """A fixed-width text table of the claim rows (for the CLI)."""
    head = ("claim", "protocol", "measure", "pd", "self_learning", "verdict")
    rows = [head] + [tuple(str(r[k]) for k in head) for r in study.rows]
    widths = [max(len(row[i]) for row in rows) for i in range(len(head))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip()
             for row in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)

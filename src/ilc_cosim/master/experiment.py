"""The ILC master: runs the trials of every law of an experiment and decides when to stop.

``Experiment(config).run()`` returns an :class:`ExperimentResult`; the CLI and the
report only read it (or the run directory written by :mod:`ilc_cosim.results.run_store`).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ilc_cosim.config import ExperimentConfig
from ilc_cosim.exceptions import InitialConditionWarning
from ilc_cosim.learning.law import LearningLaw
from ilc_cosim.master.metrics import TrialMetrics, trial_metrics
from ilc_cosim.master.plant_setup import PlantHandle, open_plant
from ilc_cosim.master.trial import TrialResult, TrialRunner
from ilc_cosim.plants.protocol import Plant
from ilc_cosim.reference import time_grid

__all__ = ["Experiment", "ExperimentResult", "LawResult", "Verdict", "run_experiment"]


@dataclass(frozen=True)
class Verdict:
    """How a law's run ended.

    Attributes
    ----------
    status : {"converged", "iteration_limit", "diverged", "fmu_error"}
        ``fmu_error``: an FMI call failed (or the isolated FMU crashed or hung) during a
        trial; separate from ``diverged`` (the learning itself failed). A failure after the
        tracked error exceeded ``divergence_factor`` x max |r| (or x the first trial's
        error) counts as ``diverged``: the FMU only reported the blow-up.
    reason : str
        One line, e.g. ``"max |e| 3.1e+02 rad exceeds 100 x the first trial's"``; for
        ``fmu_error`` the FMU file, the call, the FMI status, the time and the FMU's log.
    iterations : int
        Trials run.
    """

    status: str
    reason: str
    iterations: int

    @property
    def ok(self) -> bool:
        """False when the law diverged or its FMU failed."""
        return self.status not in ("diverged", "fmu_error")


@dataclass(frozen=True)
class LawResult:
    """All trials of one law, their metrics and the verdict."""

    law: LearningLaw
    trials: tuple[TrialResult, ...]
    metrics: tuple[TrialMetrics, ...]
    verdict: Verdict


@dataclass(frozen=True)
class ExperimentResult:
    """Everything a run produced (the run directory holds the same).

    Attributes
    ----------
    config : ExperimentConfig
    t : ndarray, shape (n_samples,)
        Time grid, s.
    r, rd : ndarray, shape (n_samples, n_ref)
        Reference values and rates of ``reference_names``.
    reference_names : tuple of str
        Tracked outputs then monitored outputs.
    output_names : tuple of str
        Columns of every trial's ``y``.
    laws : tuple of LawResult
    plant_info : dict
        Plant identity (kind, model, FMU path and checksum, FMI version).
    warnings : tuple of str
        Warnings raised during the run.
    """

    config: ExperimentConfig
    t: np.ndarray
    r: np.ndarray
    rd: np.ndarray
    reference_names: tuple[str, ...]
    output_names: tuple[str, ...]
    laws: tuple[LawResult, ...]
    plant_info: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

    def law(self, name: str) -> LawResult:
        """The result of the law called ``name``."""
        for lr in self.laws:
            if lr.law.name == name:
                return lr
        raise KeyError(f"no law named {name!r}; have {[lr.law.name for lr in self.laws]}")

    @property
    def ok(self) -> bool:
        """True when no law diverged and no FMU failed."""
        return all(lr.verdict.ok for lr in self.laws)


ProgressFactory = Callable[[int, str], object]


class Experiment:
    """Runs an :class:`ExperimentConfig`.

    Parameters
    ----------
    config : ExperimentConfig
    quiet : bool
        No progress bar.
    compiled : bool
        Compile the laws' per-step parts to C (falls back to CasADi if impossible).
    plant : Plant or None
        A plant object to use instead of opening ``config.plant`` (its outputs must be
        ordered as ``config.plant.output_order``); the caller keeps ownership.
    """

    def __init__(
        self,
        config: ExperimentConfig,
        *,
        quiet: bool = False,
        compiled: bool = True,
        plant: Plant | None = None,
    ):
        self.config = config
        self.quiet = quiet
        self.compiled = compiled
        self.plant = plant

    def run(self) -> ExperimentResult:
        """Run every law for up to ``config.iterations`` trials."""
        cfg = self.config
        t = time_grid(cfg.trial.duration, cfg.trial.step)
        ref_names = tuple(cfg.plant.outputs) + tuple(cfg.plant.monitor)
        values, rates = cfg.reference.evaluate(t)
        order = [cfg.reference.signal_names.index(n) for n in ref_names]
        r, rd = values[:, order], rates[:, order]
        n = len(cfg.plant.outputs)
        caught: list[str] = []
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            if self.plant is not None:
                handle = PlantHandle(self.plant, {"kind": type(self.plant).__name__})
                law_results = tuple(self._run_law(law, handle, t, r, rd) for law in cfg.laws)
                plant_info = handle.info
            else:
                with open_plant(cfg.plant, r0=r[0, :n], rd0=rd[0, :n]) as handle:
                    law_results = tuple(
                        self._run_law(law, handle, t, r, rd) for law in cfg.laws
                    )
                    plant_info = handle.info
        for w in record:
            caught.append(f"{w.category.__name__}: {w.message}")
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return ExperimentResult(
            config=cfg, t=t, r=r, rd=rd, reference_names=ref_names,
            output_names=cfg.plant.output_order, laws=law_results,
            plant_info=plant_info, warnings=tuple(dict.fromkeys(caught)),
        )

    def _run_law(
        self, law: LearningLaw, handle: PlantHandle, t: np.ndarray, r: np.ndarray,
        rd: np.ndarray,
    ) -> LawResult:
        cfg = self.config
        n = len(cfg.plant.outputs)
        dt = cfg.trial.step
        runner = TrialRunner(
            handle.plant, law, r[:, :n], rd[:, :n], dt,
            has_velocity=bool(cfg.plant.velocities), compiled=self.compiled,
        )
        u_ff = np.zeros((len(t), n))
        ref_scale = float(np.max(np.abs(r[:, :n]), initial=0.0))
        trials: list[TrialResult] = []
        metrics: list[TrialMetrics] = []
        verdict = None
        bar = _progress(cfg.iterations, law.name, self.quiet)
        try:
            for k in range(1, cfg.iterations + 1):
                trial = runner.run(u_ff, k)
                m = trial_metrics(trial, t, r, cfg.plant, dt)
                trials.append(trial)
                metrics.append(m)
                if k == 1:
                    _warn_initial_error(trial, law, cfg.plant.outputs)
                if bar is not None:
                    bar.set_postfix_str(f"max|e| {m.max_tracked_error:.3e}")
                    bar.update(1)
                verdict = _judge(metrics, cfg, k, ref_scale)
                if verdict is not None:
                    break
                u_ff = runner.next_input(trial)
        finally:
            if bar is not None:
                bar.close()
        if verdict is None:
            verdict = Verdict(
                "iteration_limit",
                f"stopped at the iteration limit ({cfg.iterations}); final max |e| "
                f"{metrics[-1].max_tracked_error:.3e}",
                len(trials),
            )
        return LawResult(law, tuple(trials), tuple(metrics), verdict)


def _progress(total: int, name: str, quiet: bool):
    if quiet:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=f"{name:>14}", unit="trial", leave=True)


def _judge(metrics: list[TrialMetrics], cfg: ExperimentConfig, k: int,
           ref_scale: float = 0.0) -> Verdict | None:
    m = metrics[-1]
    first = metrics[0].max_tracked_error
    factor = cfg.stop.divergence_factor
    if m.nonfinite is not None:
        return Verdict("diverged", f"trial {k}: {m.nonfinite}", k)
    if m.failure is not None:
        # an FMU that fails after the error has blown up (e.g. it refuses a non-finite
        # state) reports the divergence, not a fault of its own
        scale = max(ref_scale, first if k > 1 else 0.0, np.finfo(float).tiny)
        if m.max_tracked_error > factor * scale:
            return Verdict("diverged", f"trial {k}: max |e| {m.max_tracked_error:.3e} exceeded "
                           f"{factor:g} x {scale:.3e} (max |r|, or the first trial's max |e|) "
                           f"before the FMU failed: {m.failure}", k)
        return Verdict("fmu_error", f"trial {k}: {m.failure}", k)
    if k > 1 and m.max_tracked_error > factor * max(first, np.finfo(float).tiny):
        return Verdict(
            "diverged",
            f"trial {k}: max |e| {m.max_tracked_error:.3e} exceeds {factor:g} x the first "
            f"trial's {first:.3e}",
            k,
        )
    tol = cfg.stop.tolerance
    if tol is not None and m.max_tracked_error <= tol:
        return Verdict(
            "converged", f"trial {k}: max |e| {m.max_tracked_error:.3e} <= tolerance {tol:g}", k
        )
    return None


def _warn_initial_error(trial: TrialResult, law: LearningLaw, names: tuple[str, ...]) -> None:
    e0, de0 = trial.e[0], trial.de[0]
    scale = max(1.0, float(np.max(np.abs(trial.e[np.isfinite(trial.e)]), initial=0.0)))
    bad = [
        f"{n} (e={e:.3g}, de={d:.3g})" for n, e, d in zip(names, e0, de0, strict=True)
        if abs(e) > 1e-9 * scale or abs(d) > 1e-9 * scale
    ]
    if bad:
        warnings.warn(
            f"law {law.name!r}: the plant does not start on the reference at t = 0: "
            f"{', '.join(bad)}. No input can remove this error, so the learned input near "
            f"t = 0 grows every trial (see start_abs in inputs.csv); remedies: "
            f"plant.align_start = true, a reference that starts at the plant's state, or a "
            f"forgetting factor.",
            InitialConditionWarning,
            stacklevel=3,
        )


def run_experiment(
    config: ExperimentConfig,
    *,
    quiet: bool = False,
    compiled: bool = True,
    plant: Plant | None = None,
) -> ExperimentResult:
    """Run ``config`` and return its :class:`ExperimentResult` (see :class:`Experiment`)."""
    return Experiment(config, quiet=quiet, compiled=compiled, plant=plant).run()

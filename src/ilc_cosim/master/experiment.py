"""The ILC master: runs the trials of every law of an experiment and decides when to stop.

``Experiment(config).run()`` returns an :class:`ExperimentResult`; the CLI and the
report only read it (or the run directory written by :mod:`ilc_cosim.results.run_store`).
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ilc_cosim.config import ExperimentConfig
from ilc_cosim.exceptions import InitialConditionWarning, RunInterrupted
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
    status : {"converged", "iteration_limit", "diverged", "fmu_error", "interrupted"}
        ``"fmu_error"``: the FMU failed (an FMI error, a crash, a hang, ``exit()``);
        ``"interrupted"``: the user stopped the run (Ctrl-C) after ``iterations`` trials.
    reason : str
        One line, e.g. ``"max |e| 3.1e+02 rad exceeds 100 x the first trial's"``.
    iterations : int
        Trials run.
    """

    status: str
    reason: str
    iterations: int

    @property
    def ok(self) -> bool:
        """False when the law diverged, the FMU failed or the run was interrupted."""
        return self.status not in ("diverged", "fmu_error", "interrupted")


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
        """True when no law diverged."""
        return all(lr.verdict.ok for lr in self.laws)


ProgressFactory = Callable[[int, str], object]

#: what the generated FMUs log when a step makes the state non-finite (ilc_core.h)
_NONFINITE_STATE = "became non-finite"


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
        law_results: list[LawResult] = []
        plant_info: dict = {}
        interrupted = False
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            try:
                if self.plant is not None:
                    handle = PlantHandle(self.plant, {"kind": type(self.plant).__name__})
                    plant_info = handle.info
                    for law in cfg.laws:
                        law_results.append(self._run_law(law, handle, t, r, rd))
                else:
                    with open_plant(cfg.plant, r0=r[0, :n], rd0=rd[0, :n]) as handle:
                        plant_info = handle.info
                        for law in cfg.laws:
                            law_results.append(self._run_law(law, handle, t, r, rd))
            except _LawInterrupted as stop:  # Ctrl-C: keep the completed trials
                interrupted = True
                if stop.partial is not None:
                    law_results.append(stop.partial)
            except KeyboardInterrupt:  # before the first trial of a law, or while closing
                interrupted = True
        for w in record:
            caught.append(f"{w.category.__name__}: {w.message}")
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        result = ExperimentResult(
            config=cfg, t=t, r=r, rd=rd, reference_names=ref_names,
            output_names=cfg.plant.output_order, laws=tuple(law_results),
            plant_info=plant_info, warnings=tuple(dict.fromkeys(caught)),
        )
        if interrupted:
            raise RunInterrupted(result if law_results else None)
        return result

    def _run_law(
        self, law: LearningLaw, handle: PlantHandle, t: np.ndarray, r: np.ndarray,
        rd: np.ndarray,
    ) -> LawResult:
        cfg = self.config
        n = len(cfg.plant.outputs)
        dt = cfg.trial.step
        limits = combined_limits(getattr(handle.plant, "input_limits", None),
                                 cfg.plant.input_limits, n)
        runner = TrialRunner(
            handle.plant, law, r[:, :n], rd[:, :n], dt,
            has_velocity=bool(cfg.plant.velocities), compiled=self.compiled,
            input_limits=limits,
        )
        if law.model_based is not None:  # gradient / norm-optimal / Newton: a learner
            from ilc_cosim.master.model_learning import LearnerContext, make_learner

            runner.learner = make_learner(law, LearnerContext(
                cfg.plant, handle.plant, r[:, :n], rd[:, :n], dt, limits, self.compiled,
                run_trial=lambda u: runner.run(u, 0)))
        u_ff = np.zeros((len(t), n))
        trials: list[TrialResult] = []
        metrics: list[TrialMetrics] = []
        verdict = None
        bar = _progress(cfg.iterations, law.name, self.quiet)
        k = 0
        try:
            for k in range(1, cfg.iterations + 1):
                trial = runner.run(u_ff, k)
                m = trial_metrics(trial, t, r, cfg.plant, dt)
                m = dataclasses.replace(m, saturated=runner.saturated_samples())
                trials.append(trial)
                metrics.append(m)
                if k == 1:
                    _warn_initial_error(trial, law, cfg.plant.outputs)
                if bar is not None:
                    bar.set_postfix_str(f"max|e| {m.max_tracked_error:.3e}")
                    bar.update(1)
                verdict = _judge(metrics, cfg, k)
                if verdict is not None:
                    break
                u_next = runner.next_input(trial)
                metrics[-1] = dataclasses.replace(
                    m, input_change=float(np.linalg.norm(u_next - u_ff)))
                u_ff = u_next
        except KeyboardInterrupt:  # Ctrl-C: the completed trials are kept
            done = min(len(trials), len(metrics))
            partial = None
            if done:
                partial = LawResult(law, tuple(trials[:done]), tuple(metrics[:done]), Verdict(
                    "interrupted", f"interrupted (Ctrl-C) in trial {k}; the {done} completed "
                    "trials are kept", done))
            raise _LawInterrupted(partial) from None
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


def combined_limits(declared: tuple | None, configured: tuple[float, ...] | None, n: int
                    ) -> tuple[np.ndarray, np.ndarray] | None:
    """The tighter of the plant's declared ``(lo, hi)`` and the configured symmetric limits.

    Returns ``(lo, hi)`` arrays of ``n`` values (may be infinite), or None without limits.
    """
    if declared is None and configured is None:
        return None
    lo = np.full(n, -np.inf)
    hi = np.full(n, np.inf)
    if declared is not None:
        lo = np.maximum(lo, np.broadcast_to(np.asarray(declared[0], float), (n,)))
        hi = np.minimum(hi, np.broadcast_to(np.asarray(declared[1], float), (n,)))
    if configured is not None:
        lim = np.broadcast_to(np.asarray(configured, float), (n,))
        lo, hi = np.maximum(lo, -lim), np.minimum(hi, lim)
    return lo, hi
class _LawInterrupted(KeyboardInterrupt):
    """Ctrl-C during a law's trials; ``partial`` holds its completed trials (or None)."""

    def __init__(self, partial: LawResult | None) -> None:
        super().__init__()
        self.partial = partial


def _progress(total: int, name: str, quiet: bool):
    if quiet:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=f"{name:>14}", unit="trial", leave=True)


def _judge(metrics: list[TrialMetrics], cfg: ExperimentConfig, k: int) -> Verdict | None:
    m = metrics[-1]
    if m.nonfinite is not None:
        return Verdict("diverged", f"trial {k}: {m.nonfinite}", k)
    if m.failure is not None:
        # the project's FMUs refuse a step whose state "became non-finite": the law
        # diverged; any other failure is the FMU's
        status = "diverged" if _NONFINITE_STATE in m.failure else "fmu_error"
        return Verdict(status, f"trial {k}: {m.failure}", k)
    first = metrics[0].max_tracked_error
    factor = cfg.stop.divergence_factor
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

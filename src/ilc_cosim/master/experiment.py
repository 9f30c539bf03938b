"""The ILC master: runs the trials of every law of an experiment and decides when to stop.

``Experiment(config).run()`` returns an :class:`ExperimentResult`; each trial goes to a
sink as it ends (the run store, :mod:`ilc_cosim.results.store`), and the master keeps only
what the next trial and the stop rules need. The CLI and the report read the run
directory.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ilc_cosim.config import ExperimentConfig
from ilc_cosim.exceptions import (
    ConfigError,
    ImplausibleInputWarning,
    InitialConditionWarning,
    RunInterrupted,
)
from ilc_cosim.learning.law import LearningLaw
from ilc_cosim.master.interrupt import InterruptGuard
from ilc_cosim.master.metrics import TrialMetrics, trial_metrics
from ilc_cosim.master.plant_setup import PlantHandle, open_plant
from ilc_cosim.master.sink import (
    LawProgress,
    MemorySink,
    RunHeader,
    TrialSink,
    Verdict,
    _Fanout,
)
from ilc_cosim.master.trial import TrialResult, TrialRunner
from ilc_cosim.plants.protocol import Plant
from ilc_cosim.reference import time_grid

__all__ = ["Experiment", "ExperimentResult", "LawResult", "Verdict", "run_experiment",
           "combined_limits"]

#: the project's FMUs refuse a step whose state "became non-finite": the law diverged
_NONFINITE_STATE = "became non-finite"


@dataclass(frozen=True)
class LawResult:
    """One law's run: the metrics of every trial, the verdict, the last trial.

    The master does not keep every trial's signals (they go to the sink, e.g. the run
    store); ``trials`` holds them only when the run was made with ``keep_trials=True``.

    Attributes
    ----------
    law : LearningLaw
    metrics : tuple of TrialMetrics
        Every trial, 1..n (a resumed run includes the trials run before).
    verdict : Verdict
    last_trial : TrialResult or None
        The last trial run (None if a resumed law ran no trial in this session).
    kept_trials : tuple of TrialResult or None
        Every trial of this session, with ``keep_trials=True``; else None.
    """

    law: LearningLaw
    metrics: tuple[TrialMetrics, ...]
    verdict: Verdict
    last_trial: TrialResult | None = None
    kept_trials: tuple[TrialResult, ...] | None = None

    @property
    def trials(self) -> tuple[TrialResult, ...]:
        """Every trial's signals, if kept (``run_experiment(cfg, keep_trials=True)``).

        Raises
        ------
        AttributeError
            If the run did not keep them (read them from the run store instead:
            ``load_run(dir).trial(law, k)``).
        """
        if self.kept_trials is None:
            raise AttributeError(
                f"law {self.law.name!r}: the trials' signals were not kept in memory; run "
                "with keep_trials=True or read them from the run store "
                "(load_run(dir).trial(law, k))"
            )
        return self.kept_trials


@dataclass(frozen=True)
class ExperimentResult:
    """Everything a run produced, except the signals of every trial (those went to the
    sink; see :class:`LawResult`).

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
    sink : TrialSink or None
        Receives every trial as it ends (e.g. a :class:`~ilc_cosim.results.store.RunStore`).
    keep_trials : bool
        Also keep every trial's signals in memory (``LawResult.trials``); memory then
        grows with the iterations.
    resume : Mapping[str, LawProgress] or None
        Continue each named law from where it stopped (see :class:`LawProgress`); the
        trials continue with the same numbers and give the same results as an
        uninterrupted run.
    """

    def __init__(
        self,
        config: ExperimentConfig,
        *,
        quiet: bool = False,
        compiled: bool = True,
        plant: Plant | None = None,
        sink: TrialSink | None = None,
        keep_trials: bool = False,
        resume: Mapping[str, LawProgress] | None = None,
    ):
        self.config = config
        self.quiet = quiet
        self.compiled = compiled
        self.plant = plant
        self._memory = MemorySink() if keep_trials else None
        sinks = [s for s in (sink, self._memory) if s is not None]
        self.sink: TrialSink | None = _Fanout(sinks) if len(sinks) > 1 else (
            sinks[0] if sinks else None)
        self.resume = dict(resume or {})
        self._guard = InterruptGuard()  # a Ctrl-C swallowed by a callback stops the run too
        unknown = sorted(set(self.resume) - {law.name for law in config.laws})
        if unknown:
            raise ConfigError(f"resume: no law named {unknown[0]!r} in the experiment")

    def run(self) -> ExperimentResult:
        """Run every law for up to ``config.iterations`` trials."""
        cfg = self.config
        t = time_grid(cfg.trial.duration, cfg.trial.step)
        ref_names = tuple(cfg.plant.outputs) + tuple(cfg.plant.monitor)
        values, rates = cfg.reference.evaluate(t)
        order = [cfg.reference.signal_names.index(n) for n in ref_names]
        r, rd = values[:, order], rates[:, order]
        n = len(cfg.plant.outputs)
        self._done: list[LawResult] = []
        self._plant_info: dict = {}
        interrupted = False
        with warnings.catch_warnings(record=True) as record, self._guard:
            warnings.simplefilter("always")
            self._record, self._forwarded = record, 0
            try:
                if self.plant is not None:
                    handle = PlantHandle(self.plant, {"kind": type(self.plant).__name__})
                    self._run_laws(handle, t, r, rd, ref_names)
                else:
                    with open_plant(cfg.plant, r0=r[0, :n], rd0=rd[0, :n]) as handle:
                        self._run_laws(handle, t, r, rd, ref_names)
            except _LawInterrupted as stop:  # Ctrl-C: keep the completed trials
                interrupted = True
                if stop.partial is not None:
                    self._done.append(stop.partial)
            except KeyboardInterrupt:  # before the first trial of a law, or while closing
                interrupted = True
            self._forward_warnings()
        caught = [_describe(w) for w in record]
        for w in record:
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        result = ExperimentResult(
            config=cfg, t=t, r=r, rd=rd, reference_names=ref_names,
            output_names=cfg.plant.output_order, laws=tuple(self._done),
            plant_info=self._plant_info, warnings=tuple(dict.fromkeys(caught)),
        )
        if interrupted:
            # the sink (the run store) already holds every completed trial; the law that
            # was running is not ended, so a resume continues it
            raise RunInterrupted(result if self._done else None)
        return result

    def _run_laws(self, handle: PlantHandle, t, r, rd, ref_names) -> None:
        cfg = self.config
        self._plant_info = handle.info
        if self.sink is not None:
            self.sink.begin(RunHeader(cfg, t, r, rd, ref_names, cfg.plant.output_order,
                                      handle.info))
        for law in cfg.laws:
            lr = self._run_law(law, handle, t, r, rd)
            if self.sink is not None:
                self._forward_warnings()
                self.sink.end_law(law.name, lr.verdict)
            self._done.append(lr)

    def _forward_warnings(self) -> None:
        new = self._record[self._forwarded:]
        if new and self.sink is not None:
            self._forwarded = len(self._record)
            self.sink.warnings([_describe(w) for w in new])

    def _run_law(
        self, law: LearningLaw, handle: PlantHandle, t: np.ndarray, r: np.ndarray,
        rd: np.ndarray,
    ) -> LawResult:
        cfg = self.config
        n = len(cfg.plant.outputs)
        dt = cfg.trial.step
        progress = self.resume.get(law.name)
        metrics: list[TrialMetrics] = list(progress.metrics) if progress else []
        verdict = progress.verdict if progress else None
        if verdict is not None and verdict.status == "iteration_limit":
            verdict = None  # the limit may have been raised: continue
        ref_scale = float(np.max(np.abs(r[:, :n]), initial=0.0))
        if verdict is None and metrics:
            verdict = _judge(metrics, cfg, len(metrics), ref_scale)
        if verdict is None and len(metrics) >= cfg.iterations:
            verdict = _limit_verdict(metrics, cfg)
        if verdict is not None:  # nothing left to run
            return LawResult(law, tuple(metrics), verdict, None,
                             () if self._memory is not None else None)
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
        if metrics:
            if progress.next_input is None:
                raise ConfigError(f"resume: law {law.name!r} has {len(metrics)} trials but "
                                  "no stored input for the next one")
            u_ff = progress.next_input
        trial = None
        sink = self.sink
        bar = _progress(cfg.iterations, law.name, self.quiet, initial=len(metrics))
        try:
            for k in range(len(metrics) + 1, cfg.iterations + 1):
                self._guard.check()  # the trials before k are complete and saved
                trial = runner.run(u_ff, k)
                m = trial_metrics(trial, t, r, cfg.plant, dt)
                m = dataclasses.replace(m, saturated=runner.saturated_samples())
                if k == 1:
                    _warn_initial_error(trial, law, cfg.plant.outputs)
                if bar is not None:
                    bar.set_postfix_str(f"max|e| {m.max_tracked_error:.3e}")
                    bar.update(1)
                verdict = _judge([*metrics, m], cfg, k, ref_scale)
                last = verdict is not None or k == cfg.iterations
                u_next = None if verdict is not None else runner.next_input(trial)
                if u_next is not None:
                    m = dataclasses.replace(m, input_change=float(np.linalg.norm(u_next - u_ff)))
                metrics.append(m)
                u_ff = u_next
                if sink is not None:
                    self._forward_warnings()
                    sink.trial(law.name, trial, m, u_ff, last)
                if verdict is not None:
                    break
        except KeyboardInterrupt:  # Ctrl-C: the completed trials are kept
            partial = None
            if metrics:
                kept = (tuple(self._memory.trials.get(law.name, ()))
                        if self._memory is not None else None)
                partial = LawResult(law, tuple(metrics), Verdict(
                    "interrupted", f"interrupted (Ctrl-C) in trial {len(metrics) + 1}; the "
                    f"{len(metrics)} completed trials are kept", len(metrics)), trial, kept)
            raise _LawInterrupted(partial) from None
        finally:
            if bar is not None:
                bar.close()
        _warn_implausible_input(law, metrics)
        if verdict is None:
            verdict = _limit_verdict(metrics, cfg)
        kept = None
        if self._memory is not None:
            kept = tuple(self._memory.trials.get(law.name, ()))
        return LawResult(law, tuple(metrics), verdict, trial, kept)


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


def _describe(w: warnings.WarningMessage) -> str:
    return f"{w.category.__name__}: {w.message}"


def _limit_verdict(metrics: list[TrialMetrics], cfg: ExperimentConfig) -> Verdict:
    return Verdict(
        "iteration_limit",
        f"stopped at the iteration limit ({cfg.iterations}); final max |e| "
        f"{metrics[-1].max_tracked_error:.3e}",
        len(metrics),
    )


def _progress(total: int, name: str, quiet: bool, initial: int = 0):
    from ilc_cosim.master.progress import progress

    return progress(total, f"{name:>14}", "trial", initial=initial, quiet=quiet)


def _judge(metrics: list[TrialMetrics], cfg: ExperimentConfig, k: int,
           ref_scale: float = 0.0) -> Verdict | None:
    m = metrics[-1]
    first = metrics[0].max_tracked_error
    factor = cfg.stop.divergence_factor
    if m.nonfinite is not None:
        return Verdict("diverged", f"trial {k}: {m.nonfinite}", k)
    if m.failure is not None:
        # an FMU that fails after the error has blown up reports the divergence, not a
        # fault of its own; so does the project's FMU refusing a non-finite state
        scale = max(ref_scale, first if k > 1 else 0.0, np.finfo(float).tiny)
        if m.max_tracked_error > factor * scale:
            return Verdict("diverged", f"trial {k}: max |e| {m.max_tracked_error:.3e} exceeded "
                           f"{factor:g} x {scale:.3e} (max |r|, or the first trial's max |e|) "
                           f"before the FMU failed: {m.failure}", k)
        if _NONFINITE_STATE in m.failure:
            return Verdict("diverged", f"trial {k}: {m.failure}", k)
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


#: a peak input this many times the first trial's is flagged as implausible
IMPLAUSIBLE_GROWTH = 10.0


def _warn_implausible_input(law: LearningLaw, metrics: list[TrialMetrics]) -> None:
    """Warn once when the peak |u| of some trial exceeds ``IMPLAUSIBLE_GROWTH`` times the
    first trial's: the learned input then asks for far more than the plant needed at
    first (e.g. 28 kN m on a 10 kg arm that needed 143 N m) -- no real actuator delivers
    it, so the run says nothing about a real system unless input limits are declared."""
    if len(metrics) < 2:
        return
    first = metrics[0].peak_input
    worst = None
    for m in metrics[1:]:
        for name, value in m.peak_input.items():
            base = first.get(name, 0.0)
            if (np.isfinite(value) and base > 0 and value > IMPLAUSIBLE_GROWTH * base
                    and (worst is None or value / base > worst[0])):
                worst = (value / base, name, value, base, m.iteration)
    if worst is not None:
        ratio, name, value, base, k = worst
        warnings.warn(
            f"law {law.name!r}: the peak |{name}| grew to {value:.3g} in trial {k}, "
            f"{ratio:.0f} x the first trial's {base:.3g}: far above what the plant needed "
            "and beyond any real actuator of it; declare plant.input_limits or use a "
            "converging law (ilc-cosim design)",
            ImplausibleInputWarning, stacklevel=3,
        )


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
    sink: TrialSink | None = None,
    keep_trials: bool = False,
    resume: Mapping[str, LawProgress] | None = None,
) -> ExperimentResult:
    """Run ``config`` and return its :class:`ExperimentResult` (see :class:`Experiment`).

    Without a ``sink`` and without ``keep_trials`` only the metrics and each law's last
    trial are kept; ``keep_trials=True`` keeps every trial in memory (for tests and small
    studies); a :class:`~ilc_cosim.results.store.RunStore` sink streams them to disk.
    """
    return Experiment(config, quiet=quiet, compiled=compiled, plant=plant, sink=sink,
                      keep_trials=keep_trials, resume=resume).run()

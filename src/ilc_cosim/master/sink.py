"""Where the master sends each trial as it ends, and what it needs to continue a run.

The master keeps only what the next trial and the stop rules need (the stored input, the
metrics, the last trial); every finished trial goes to a :class:`TrialSink`. The run store
(:class:`ilc_cosim.results.store.RunStore`) is the sink that writes to disk;
:class:`MemorySink` keeps every trial in memory (opt-in: about 2 MB per 10 s / 1 ms trial
of the 3R arm).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from ilc_cosim.config import ExperimentConfig
from ilc_cosim.master.metrics import TrialMetrics
from ilc_cosim.master.trial import TrialResult

__all__ = ["Verdict", "RunHeader", "LawProgress", "TrialSink", "MemorySink"]


@dataclass(frozen=True)
class Verdict:
    """How a law's run ended.

    Attributes
    ----------
    status : {"converged", "iteration_limit", "diverged", "fmu_error", "interrupted"}
        ``"fmu_error"``: the FMU failed (an FMI error, a crash, a hang, ``exit()``) during a
        trial; separate from ``diverged`` (the learning itself failed). A failure after the
        tracked error exceeded ``divergence_factor`` x max |r| (or x the first trial's
        error), or the project's own FMU refusing a non-finite state, counts as
        ``diverged``: the FMU only reported the blow-up.
        ``"interrupted"``: the user stopped the run (Ctrl-C) after ``iterations`` trials.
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
        """False when the law diverged, the FMU failed or the run was interrupted."""
        return self.status not in ("diverged", "fmu_error", "interrupted")


@dataclass(frozen=True)
class RunHeader:
    """What is known about a run before its first trial.

    Attributes
    ----------
    config : ExperimentConfig
    t : ndarray, shape (n_samples,)
        Time grid, s.
    r, rd : ndarray, shape (n_samples, n_ref)
        Reference values and rates of ``reference_names``.
    reference_names, output_names : tuple of str
    plant_info : dict
        Plant identity (kind, model, FMU path and checksum).
    """

    config: ExperimentConfig
    t: np.ndarray
    r: np.ndarray
    rd: np.ndarray
    reference_names: tuple[str, ...]
    output_names: tuple[str, ...]
    plant_info: dict = field(default_factory=dict)


@dataclass(frozen=True)
class LawProgress:
    """Where a law's run stopped, to continue it (``Experiment.run(resume=...)``).

    Attributes
    ----------
    metrics : tuple of TrialMetrics
        Metrics of the complete trials 1..k.
    next_input : ndarray or None
        The stored input of trial k + 1, ``(n_samples, n_inputs)``; None if the law ended.
    verdict : Verdict or None
        How the law ended, if it did.
    """

    metrics: tuple[TrialMetrics, ...]
    next_input: np.ndarray | None
    verdict: Verdict | None = None


class TrialSink(Protocol):
    """Receives a run as it happens. Calls come in this order: ``begin`` once, then per
    law ``trial`` for each trial and ``end_law``; ``warnings`` at any time after ``begin``.
    """

    def begin(self, header: RunHeader) -> None:
        """The run starts (or resumes)."""

    def trial(self, law: str, trial: TrialResult, metrics: TrialMetrics,
              next_input: np.ndarray | None, last: bool) -> None:
        """Trial ``trial.iteration`` of ``law`` ended; ``next_input`` is the stored input of
        the next trial (None when a stop rule ended the law); ``last``: no further trial
        of this law follows in this run."""

    def warnings(self, messages: Sequence[str]) -> None:
        """New warnings raised by the run (``"Category: message"``)."""

    def end_law(self, law: str, verdict: Verdict) -> None:
        """``law`` ended with ``verdict``."""


class MemorySink:
    """A sink that keeps every trial in memory: ``sink.trials["pd"]`` is the list of the
    law's :class:`TrialResult` in order. ``run_experiment(cfg, keep_trials=True)`` uses it.
    """

    def __init__(self) -> None:
        self.header: RunHeader | None = None
        self.trials: dict[str, list[TrialResult]] = {}

    def begin(self, header: RunHeader) -> None:
        self.header = header

    def trial(self, law: str, trial: TrialResult, metrics: TrialMetrics,
              next_input: np.ndarray | None, last: bool) -> None:
        self.trials.setdefault(law, []).append(trial)

    def warnings(self, messages: Sequence[str]) -> None:
        pass

    def end_law(self, law: str, verdict: Verdict) -> None:
        pass


class _Fanout:
    """Sends every call to several sinks, in order."""

    def __init__(self, sinks: Sequence[TrialSink]) -> None:
        self.sinks = tuple(sinks)

    def begin(self, header: RunHeader) -> None:
        for s in self.sinks:
            s.begin(header)

    def trial(self, law, trial, metrics, next_input, last) -> None:
        for s in self.sinks:
            s.trial(law, trial, metrics, next_input, last)

    def warnings(self, messages: Sequence[str]) -> None:
        for s in self.sinks:
            s.warnings(messages)

    def end_law(self, law: str, verdict) -> None:
        for s in self.sinks:
            s.end_law(law, verdict)

"""The master streams trials to a sink and keeps only what the next trial needs; it
continues a run from a LawProgress with the same results as an uninterrupted run."""

from __future__ import annotations

import numpy as np
import pytest
from linear_plants import ScalarDelayPlant

from ilc_cosim.config import ExperimentConfig, PlantConfig, StopConfig, TrialConfig
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning import FixedGains, LearningLaw
from ilc_cosim.master import LawProgress, MemorySink, run_experiment
from ilc_cosim.reference import Reference


def _config(iterations: int, divergence_factor: float = 1e12) -> ExperimentConfig:
    return ExperimentConfig(
        name="scalar",
        plant=PlantConfig(model="robot3r", inputs=("u",), outputs=("y",), velocities=(),
                          monitor=()),
        trial=TrialConfig(duration=1.0, step=0.01),
        reference=Reference(expressions={"y": "sin(2*pi*t)"}),
        laws=(LearningLaw("p", FixedGains(kp=0.5, kd=0.0), mode="previous", lead=1),
              LearningLaw("wild", FixedGains(kp=2.5, kd=0.0), mode="previous", lead=1)),
        iterations=iterations,
        stop=StopConfig(divergence_factor=divergence_factor),
    )


class Recorder:
    def __init__(self) -> None:
        self.calls: list[tuple] = []

    def begin(self, header) -> None:
        self.calls.append(("begin", header.config.name, header.t.shape))

    def trial(self, law, trial, metrics, next_input, last) -> None:
        assert trial.iteration == metrics.iteration
        self.calls.append(("trial", law, trial.iteration, next_input is None, last))

    def warnings(self, messages) -> None:
        self.calls.append(("warnings", len(messages)))

    def end_law(self, law, verdict) -> None:
        self.calls.append(("end", law, verdict.status, verdict.iterations))


def test_every_trial_goes_to_the_sink_in_order_with_its_last_flag() -> None:
    # |1 - kp g| = 1.5 > 1: the wild law's error grows 1.5x per trial and the
    # divergence rule (10 x the first trial's) stops it at trial 7 (1.5^6 = 11.4 > 10)
    rec = Recorder()
    result = run_experiment(_config(9, divergence_factor=10.0), quiet=True,
                            plant=ScalarDelayPlant(1.0), sink=rec)
    trials = [c for c in rec.calls if c[0] == "trial"]
    assert [c[2] for c in trials if c[1] == "p"] == list(range(1, 10))
    assert [c[4] for c in trials if c[1] == "p"] == [False] * 8 + [True]
    assert not any(c[3] for c in trials if c[1] == "p")  # the limit: a next input is kept
    wild = [c for c in trials if c[1] == "wild"]
    assert wild[-1][2] == result.law("wild").verdict.iterations == 7
    assert wild[-1][3] and wild[-1][4]  # stopped by a rule: no next input, last
    assert rec.calls[0] == ("begin", "scalar", (101,))
    assert ("end", "p", "iteration_limit", 9) in rec.calls
    assert ("end", "wild", "diverged", 7) in rec.calls
    assert result.law("p").kept_trials is None and result.law("p").last_trial.iteration == 9


def test_memory_sink_keeps_what_keep_trials_keeps() -> None:
    sink = MemorySink()
    kept = run_experiment(_config(3), quiet=True, plant=ScalarDelayPlant(1.0), sink=sink,
                          keep_trials=True)
    for lr in kept.laws:
        assert [t.iteration for t in sink.trials[lr.law.name]] == [1, 2, 3]
        for a, b in zip(sink.trials[lr.law.name], lr.trials, strict=True):
            np.testing.assert_array_equal(a.u, b.u)


def test_resume_from_law_progress_is_the_uninterrupted_run() -> None:
    whole = run_experiment(_config(8), quiet=True, plant=ScalarDelayPlant(1.0),
                           keep_trials=True)

    class Next:  # what a store keeps: the metrics and the next stored input
        def __init__(self) -> None:
            self.progress = {}

        def begin(self, header) -> None:
            pass

        def trial(self, law, trial, metrics, next_input, last) -> None:
            done = self.progress.get(law, LawProgress((), None)).metrics
            self.progress[law] = LawProgress((*done, metrics), next_input)

        def warnings(self, messages) -> None:
            pass

        def end_law(self, law, verdict) -> None:
            pass

    first = Next()
    run_experiment(_config(3), quiet=True, plant=ScalarDelayPlant(1.0), sink=first)
    rest = run_experiment(_config(8), quiet=True, plant=ScalarDelayPlant(1.0),
                          resume=first.progress, keep_trials=True)
    for a, b in zip(whole.laws, rest.laws, strict=True):
        assert [m.iteration for m in b.metrics] == list(range(1, 9))
        assert [t.iteration for t in b.trials] == [4, 5, 6, 7, 8]
        for ta, tb in zip(a.trials[3:], b.trials, strict=True):
            for f in ("y", "u", "u_ff", "e", "de", "kp", "kd"):
                np.testing.assert_array_equal(getattr(ta, f), getattr(tb, f))
        assert a.verdict == b.verdict
        assert a.metrics == b.metrics


def test_resume_of_an_unknown_law_is_refused() -> None:
    with pytest.raises(ConfigError, match="no law named 'nope'"):
        run_experiment(_config(2), quiet=True, plant=ScalarDelayPlant(1.0),
                       resume={"nope": LawProgress((), None)})


def test_memory_is_flat_only_the_last_trial_stays_alive() -> None:
    """Without keep_trials the master holds no trial but each law's last: a sink that
    only watches (weak references) sees every earlier trial freed."""
    import gc
    import weakref

    refs: dict[str, list] = {}

    class Watch(Recorder):
        def trial(self, law, trial, metrics, next_input, last) -> None:
            refs.setdefault(law, []).append(weakref.ref(trial))

    result = run_experiment(_config(40), quiet=True, plant=ScalarDelayPlant(1.0),
                            sink=Watch())
    gc.collect()
    for law, rs in refs.items():
        alive = [r() for r in rs if r() is not None]
        assert len(rs) == 40
        assert alive == [result.law(law).last_trial]  # one trial, not forty
    kept = run_experiment(_config(5), quiet=True, plant=ScalarDelayPlant(1.0),
                          keep_trials=True)
    assert [len(lr.trials) for lr in kept.laws] == [5, 5]

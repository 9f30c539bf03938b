"""The experiment's stop rules, verdicts, warnings and limits on small plants whose
error sequence is known in closed form (y(t+1) = g u(t) under P-type ILC with lead 1:
every error contracts by exactly |1 - gamma g| per trial)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from linear_plants import ScalarDelayPlant

from ilc_cosim.config import ExperimentConfig, PlantConfig, StopConfig, TrialConfig
from ilc_cosim.exceptions import (
    FmuError,
    ImplausibleInputWarning,
    InitialConditionWarning,
)
from ilc_cosim.learning import FixedGains, LearningLaw
from ilc_cosim.master.experiment import combined_limits, run_experiment
from ilc_cosim.reference import Reference


def config(gamma: float, iterations: int = 12, tolerance: float | None = None,
           factor: float = 1e12, expression: str = "sin(2*pi*t)", **plant) -> ExperimentConfig:
    return ExperimentConfig(
        name="scalar",
        plant=PlantConfig(model="robot3r", inputs=("u",), outputs=("y",), velocities=(),
                          monitor=(), **plant),
        trial=TrialConfig(duration=1.0, step=0.01),
        reference=Reference(expressions={"y": expression}),
        laws=(LearningLaw("p", FixedGains(kp=gamma, kd=0.0), mode="previous", lead=1),),
        iterations=iterations,
        stop=StopConfig(tolerance=tolerance, divergence_factor=factor),
    )


def test_tolerance_stops_at_the_first_trial_below_it() -> None:
    # |1 - 0.5| = 0.5 per trial from max|e| = 1 (trial 1, u = 0): 2^-(k-1) in trial k
    errors = [m.max_tracked_error for m in run_experiment(
        config(0.5), quiet=True, plant=ScalarDelayPlant(1.0)).laws[0].metrics]
    tol = errors[4]  # exactly the error of trial 5: "<=" stops there
    lr = run_experiment(config(0.5, tolerance=tol), quiet=True,
                        plant=ScalarDelayPlant(1.0)).laws[0]
    assert lr.verdict.status == "converged" and lr.verdict.iterations == 5
    assert f"<= tolerance {tol:g}" in lr.verdict.reason
    assert np.isnan(lr.metrics[-1].input_change)  # no next input after the last trial
    assert all(np.isfinite(m.input_change) for m in lr.metrics[:-1])
    just_below = run_experiment(config(0.5, tolerance=np.nextafter(tol, 0)), quiet=True,
                                plant=ScalarDelayPlant(1.0)).laws[0]
    assert just_below.verdict.iterations == 6


def test_iteration_limit_verdict() -> None:
    result = run_experiment(config(0.5, iterations=3), quiet=True,
                            plant=ScalarDelayPlant(1.0))
    lr = result.laws[0]
    assert lr.verdict.status == "iteration_limit" and lr.verdict.iterations == 3
    assert lr.verdict.reason == (f"stopped at the iteration limit (3); final max |e| "
                                 f"{lr.metrics[-1].max_tracked_error:.3e}")
    assert result.ok and len(lr.metrics) == 3
    # at the limit the next input is still computed (a resume continues from it)
    assert np.isfinite(lr.metrics[-1].input_change)


def test_divergence_factor_is_relative_to_the_first_trial() -> None:
    # |1 - 2.5| = 1.5 per trial: 1.5^(k-1) > 4 first at k = 5 (1.5^4 = 5.06; 1.5^3 = 3.4)
    lr = run_experiment(config(2.5, factor=4.0), quiet=True,
                        plant=ScalarDelayPlant(1.0)).laws[0]
    assert lr.verdict.status == "diverged" and lr.verdict.iterations == 5
    assert "exceeds 4 x the first trial's" in lr.verdict.reason
    # exactly at the factor does not stop (">"): 1.5^2 = 2.25
    lr = run_experiment(config(2.5, factor=2.25, iterations=4), quiet=True,
                        plant=ScalarDelayPlant(1.0)).laws[0]
    assert lr.verdict.iterations == 4 and lr.verdict.status in ("diverged",
                                                               "iteration_limit")


class FailingPlant(ScalarDelayPlant):
    """Fails in trial ``trial`` at step ``step`` with ``message``."""

    def __init__(self, g: float, trial: int, step: int, message: str) -> None:
        super().__init__(g)
        self.fail_trial, self.fail_step, self.message = trial, step, message
        self.trial, self.k = 0, 0

    def reset(self) -> None:
        super().reset()
        self.trial += 1
        self.k = 0

    def step(self, u, dt) -> None:
        if self.trial == self.fail_trial and self.k == self.fail_step:
            raise FmuError(self.message)
        self.k += 1
        super().step(u, dt)


@pytest.mark.parametrize(("gamma", "message", "status"), [
    (0.5, "doStep: the FMU refused", "fmu_error"),
    (0.5, "doStep: the state became non-finite", "diverged"),
    (2.5, "doStep: the FMU refused", "diverged"),  # error beyond 2 x max|r| first
])
def test_fmu_failures_are_fmu_errors_unless_the_law_diverged(gamma, message, status) -> None:
    # gamma 2.5: max|e| 1, 1.5, 2.25: trial 3 fails after its error passed 2 x max|r|
    plant = FailingPlant(1.0, trial=3, step=60, message=message)
    lr = run_experiment(config(gamma, factor=2.0), quiet=True, plant=plant).laws[0]
    assert lr.verdict.status == status and lr.verdict.iterations == 3, lr.verdict
    assert message in lr.verdict.reason
    assert lr.metrics[-1].failure == message


def test_a_nonfinite_output_is_divergence_naming_time_and_signal() -> None:
    class Overflowing(FailingPlant):
        def step(self, u, dt) -> None:
            super().step(u, dt)
            if self.trial == 2 and self.k == 10:
                self.y = np.inf

    lr = run_experiment(config(0.5), quiet=True,
                        plant=Overflowing(1.0, trial=0, step=0, message="")).laws[0]
    assert lr.verdict.status == "diverged" and lr.verdict.iterations == 2
    assert lr.verdict.reason == "trial 2: t = 0.1 s: output y is inf"


def test_warnings_initial_error_and_implausible_input() -> None:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = run_experiment(config(0.5, expression="1 + 0*t", iterations=3), quiet=True,
                                plant=ScalarDelayPlant(1.0))
    init = [w for w in caught if issubclass(w.category, InitialConditionWarning)]
    assert len(init) == 1 and "y (e=1, de=0)" in str(init[0].message)
    assert any("does not start on the reference" in w for w in result.warnings)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run_experiment(config(0.5, expression="sin(2*pi*t)", iterations=3), quiet=True,
                       plant=ScalarDelayPlant(1.0))
    assert not [w for w in caught if issubclass(w.category, InitialConditionWarning)]



def test_implausible_input_warns_past_ten_times_the_first_peak() -> None:
    from ilc_cosim.master.experiment import _warn_implausible_input
    from ilc_cosim.master.metrics import TrialMetrics

    def m(k: int, peak: float, other: float = 1.0) -> TrialMetrics:
        return TrialMetrics(k, {}, {}, {"u": peak, "v": other}, {}, {}, 0.0)

    law = LearningLaw("p", FixedGains(1.0, 0.0))
    for peaks, expected in (([1.0, 10.0, 5.0], None), ([1.0, 10.5, 12.0], (12.0, 3)),
                            ([1.0, 30.0, 12.0], (30.0, 2)), ([0.0, 50.0], None),
                            ([1.0, np.inf], None), ([2.0], None)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            _warn_implausible_input(law, [m(k + 1, p) for k, p in enumerate(peaks)])
        got = [str(w.message) for w in caught
               if issubclass(w.category, ImplausibleInputWarning)]
        if expected is None:
            assert got == [], peaks
        else:
            value, k = expected
            ratio = value / peaks[0]
            assert got == [f"law 'p': the peak |u| grew to {value:.3g} in trial {k}, "
                           f"{ratio:.0f} x the first trial's {peaks[0]:.3g}: far above what "
                           "the plant needed and beyond any real actuator of it; declare "
                           "plant.input_limits or use a converging law (ilc-cosim design)"]
    # the worst input is named: v grows 40x, u 12x
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _warn_implausible_input(law, [m(1, 1.0, 1.0), m(2, 12.0, 40.0)])
    assert "the peak |v| grew to 40 in trial 2" in str(caught[0].message)


def test_configured_input_limits_clip_and_count() -> None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lr = run_experiment(config(0.5, iterations=4, input_limits=(0.5,)), quiet=True,
                            plant=ScalarDelayPlant(1.0), keep_trials=True).laws[0]
    u = np.array([tr.u for tr in lr.trials])
    assert u.max() == 0.5 and u.min() == -0.5
    assert [m.saturated for m in lr.metrics] == [
        int(np.sum(np.any(np.abs(tr.u) >= 0.5, axis=1))) for tr in lr.trials]
    assert lr.metrics[-1].saturated > 0


def test_combined_limits_take_the_tighter_bound() -> None:
    assert combined_limits(None, None, 2) is None
    lo, hi = combined_limits((np.array([-1.0, -5.0]), np.array([3.0, 5.0])), (2.0,), 2)
    np.testing.assert_array_equal(lo, [-1.0, -2.0])
    np.testing.assert_array_equal(hi, [2.0, 2.0])
    lo, hi = combined_limits(None, (2.0, 4.0), 2)
    np.testing.assert_array_equal(lo, [-2.0, -4.0])
    np.testing.assert_array_equal(hi, [2.0, 4.0])
    lo, hi = combined_limits(([-1.0], [np.inf]), None, 2)
    np.testing.assert_array_equal(lo, [-1.0, -1.0])
    np.testing.assert_array_equal(hi, [np.inf, np.inf])


def test_a_resumed_law_whose_stored_trials_met_the_tolerance_runs_no_more() -> None:
    """Interrupted after the trial that met the tolerance (before the law was ended): the
    resume judges the stored trials first and ends the law there, instead of running on
    (a mutant that skipped that judgement survived every resume test)."""
    from ilc_cosim.master.sink import LawProgress

    full = run_experiment(config(0.5, iterations=12), quiet=True,
                          plant=ScalarDelayPlant(1.0)).laws[0].metrics
    curve = [m.max_tracked_error for m in full]
    tol = 0.5 * (curve[4] + curve[5])  # met first by trial 6 (the error halves per trial)
    assert curve[4] > tol > curve[5]
    stored = LawProgress(metrics=tuple(full[:6]), next_input=np.zeros((101, 1)))
    res = run_experiment(config(0.5, iterations=12, tolerance=tol), quiet=True,
                         plant=ScalarDelayPlant(1.0), resume={"p": stored})
    (law,) = res.laws
    assert law.verdict.status == "converged" and len(law.metrics) == 6
    assert law.metrics == tuple(full[:6])

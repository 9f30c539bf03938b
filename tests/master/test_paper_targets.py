"""The two shipped paper experiments do what the README says they do.

* ``paper-literal`` (the paper as written): both laws reach their smallest error near
  iterations 28-29, then diverge (stopped by iteration 50), with a stored torque of about
  28 kN m by iteration 30, flagged as implausible.
* ``paper`` (the default): learns and stays learned -- peak |tau| <= 300 N m in every trial
  of a 500-trial run, the error settles (trial 500 within 5 % of trial 250) for every law,
  and the best law's error is <= 1e-3 rad on every joint at iteration 30 and settled.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from ilc_cosim.config import builtin_experiment
from ilc_cosim.exceptions import ImplausibleInputWarning
from ilc_cosim.master.experiment import run_experiment

JOINTS = ("q1", "q2", "q3")


def _run_law(cfg, name: str, iterations: int):
    law = next(law for law in cfg.laws if law.name == name)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = run_experiment(dataclasses.replace(cfg, laws=(law,), iterations=iterations),
                                quiet=True)
    return result.laws[0], [w.category for w in caught]


@pytest.mark.parametrize("name", ["pd", "self_learning"])
def test_paper_literal_behaves_as_documented(name: str) -> None:
    lr, caught = _run_law(builtin_experiment("paper-literal"), name, 60)
    errors = [m.max_tracked_error for m in lr.metrics]
    best = int(np.argmin(errors)) + 1
    assert 27 <= best <= 30  # measured: 28 (pd, 1.98e-2 rad), 29 (self_learning, 2.19e-2)
    assert 1.5e-2 < min(errors) < 3e-2
    assert lr.verdict.status == "diverged" and lr.verdict.iterations <= 50  # measured 50
    peak_30 = max(lr.metrics[29].peak_input.values())
    assert 2e4 < peak_30 < 4e4  # measured 28.3 kN m (pd), 28.1 kN m (self_learning)
    assert ImplausibleInputWarning in caught


@pytest.fixture(scope="module")
def default_paper():
    return builtin_experiment("paper")


def test_paper_default_at_30_iterations(default_paper) -> None:
    cfg = default_paper
    result = run_experiment(cfg, quiet=True)
    limits = np.asarray(cfg.plant.input_limits)
    for lr in result.laws:
        assert lr.verdict.status == "iteration_limit"
        for m in lr.metrics:
            assert max(m.peak_input.values()) <= 300.0
            assert np.all(np.array(list(m.peak_input.values())) <= limits + 1e-9)
    ilc = result.law("ilc").metrics[29]
    # measured 1.1e-5, 1.3e-5, 1.3e-5 rad; the target is 1e-3 on every joint
    assert all(ilc.max_abs_error[j] <= 1e-3 for j in JOINTS)


@pytest.mark.parametrize("name", ["pd", "self_learning", "ilc"])
def test_paper_default_learns_and_stays_learned_over_500_trials(default_paper, name) -> None:
    lr, _ = _run_law(default_paper, name, 500)
    assert len(lr.metrics) == 500
    assert max(max(m.peak_input.values()) for m in lr.metrics) <= 300.0
    e250, e500 = lr.metrics[249], lr.metrics[499]
    for j in JOINTS:  # settled: measured identical to 4 digits from trial ~100 on
        assert abs(e500.max_abs_error[j] - e250.max_abs_error[j]) <= \
            0.05 * e250.max_abs_error[j]
    # settled errors, measured: ilc 1.1e-5 .. 1.3e-5 rad; the paper's structure with its
    # designed filter (pd, self_learning) 4.3e-5 .. 1.1e-4 rad
    assert all(e500.max_abs_error[j] <= 1e-3 for j in JOINTS)


def test_analysis_verdicts_match_the_long_runs() -> None:
    """`ilc-cosim analyze` on the two experiments: every law of `paper` converges (the
    500-trial runs above settle), both laws of `paper-literal` diverge at about the rate
    the literal run shows (the analysis' 1.28 per trial against the observed input
    changes' late ratio)."""
    from ilc_cosim.analysis import analyze_experiment

    for report in analyze_experiment(builtin_experiment("paper"), horizon=60):
        assert report.verdict == "converges" and report.growth_rate < 1.0, report.law
    literal = builtin_experiment("paper-literal")
    reports = analyze_experiment(literal, horizon=60)
    lr, _ = _run_law(literal, "pd", 30)
    changes = np.array([m.input_change for m in lr.metrics[:-1]])
    observed = np.median(changes[-8:] / changes[-9:-1])
    for report in reports:
        assert report.verdict == "diverges"
        # the linearisation is about the reference while the literal run starts off it:
        # measured 1.283 predicted against 1.275 observed over trials 20-29; 5 % margin
        assert report.growth_rate == pytest.approx(observed, rel=0.05)

"""Transient growth and predicted-vs-observed learning rates.

* A case with rho(T) < 1 but ||T|| >> 1 (P-type previous-trial ILC with lead on a double
  integrator measured in position): the analysis says "converges after transient growth",
  its peak estimate is checked against exact dense matrix powers, and the master's own run
  shows the growth, then the decay.
* The predicted sequence of input changes (the first observed change propagated by the
  learning map) against the master's ``input_change`` metric, over 200+ trials, on a linear
  plant and on the 3R arm, for converging and diverging configurations (one Q-filtered).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from analysis_helpers import LinearPlant, double_integrator, linear_config, lti_trajectory

from ilc_cosim.analysis.conditions import (
    LinearisedExperiment,
    learning_map_for,
    linearise_experiment,
)
from ilc_cosim.analysis.design import filtered_rate, unfiltered_radius
from ilc_cosim.analysis.growth import transient_growth
from ilc_cosim.analysis.prediction import (
    change_ratios,
    first_input_change,
    predicted_input_changes,
)
from ilc_cosim.analysis.verdict import word_verdict
from ilc_cosim.config import paper_experiment
from ilc_cosim.learning import FixedGains, LearningLaw, QFilter
from ilc_cosim.master.experiment import run_experiment


def _observed(result) -> np.ndarray:
    return np.array([m.input_change for m in result.laws[0].metrics[:-1]])


def test_transient_growth_with_rho_below_one_and_the_run_that_shows_it() -> None:
    dt, n = 0.01, 20
    a, b, c = double_integrator(1.0, dt)
    h1 = b[0, 0]  # first Markov parameter of the position output, dt^2 / 2
    gamma = 0.5 / h1  # diagonal blocks 1 - gamma h1 = 0.5: rho(T) = 0.5
    law = LearningLaw("p", FixedGains(gamma, 0.0), mode="previous", lead=1)
    lin = lti_trajectory(a, b, c[:1], n, dt)
    le = LinearisedExperiment(lin, None, 1, False, np.arange(n + 1) * dt, "double integrator")
    tmap = learning_map_for(le, law)
    assert tmap.spectral_radius() == pytest.approx(0.5, abs=1e-12)
    dense = tmap.dense(active=True)
    norm = np.linalg.norm(dense, 2)
    exact = [np.linalg.norm(np.linalg.matrix_power(dense, k), 2) for k in range(1, 81)]
    growth = transient_growth(tmap, 80, block=8)
    # a lower bound of ||T^k|| by construction; tight within 2x where it peaks (measured 1.0x)
    assert np.all(growth.amplification <= np.array(exact) * (1 + 1e-9))
    assert growth.peak >= 0.5 * max(exact)
    assert norm > 10 and max(exact) > 1e3  # far from normal: ||T|| >> 1 although rho = 0.5
    kind, text = word_verdict(norm, growth.rate, growth.peak, growth.peak_trial, 80)
    assert kind == "converges" and "transient growth" in text
    # the master shows it: the input change grows by orders of magnitude, then decays
    cfg = linear_config(law, duration=n * dt, step=dt, iterations=80, velocities=False,
                        divergence_factor=1e300)
    obs = _observed(run_experiment(cfg, quiet=True, plant=LinearPlant(a, b, c[:1],
                                                                      outputs=("q",))))
    rel = obs / obs[0]
    assert rel.max() > 1e3 and rel[-1] < 1.0
    assert rel.max() <= max(exact) * (1 + 1e-9)  # no start can beat the true peak


@pytest.mark.parametrize(("gamma", "lead", "cutoff", "expect"),
                         [(0.5, 1, 8.0, "converges"), (1.0, 2, None, "diverges")])
def test_predicted_rate_matches_the_master_on_a_linear_plant(gamma: float, lead: int,
                                                              cutoff: float | None,
                                                              expect: str) -> None:
    """Parallel ILC on a sampled double integrator: with a Q-filter it converges (rho
    0.79); two samples of lead and no filter make high frequencies grow (rho 1.025)."""
    dt = 0.01
    a, b, c = double_integrator(2.0, dt)
    fb = FixedGains(30.0, 12.0)
    law = LearningLaw("par", FixedGains(gamma * 30.0, gamma * 12.0), mode="parallel",
                      lead=lead, feedback=fb,
                      q_filter=QFilter(cutoff, 2) if cutoff else None)
    trials = 220
    cfg = linear_config(law, duration=1.0, step=dt, iterations=trials,
                        expression="1 - cos(3*t)", divergence_factor=1e300)
    result = run_experiment(cfg, quiet=True, plant=LinearPlant(a, b, c), keep_trials=True)
    obs = _observed(result)
    lin = lti_trajectory(a, b, c, int(round(1.0 / dt)), dt)
    le = LinearisedExperiment(lin, None, 1, True, np.arange(lin.n_steps + 1) * dt, "lti")
    trial = result.laws[0]
    assert len(trial.metrics) == trials
    first = trial.trials[1].u_ff - trial.trials[0].u_ff
    pred = predicted_input_changes(le, law, first, trials - 1)
    # a linear plant: prediction and co-simulation are the same linear map, evaluated in a
    # different order; they differ by rounding of the stored input (~1e-16 of ||f||,
    # measured 5e-13 absolute on changes that start at 2e2), hence atol 1e-12 x obs[0]
    np.testing.assert_allclose(pred, obs, rtol=1e-7, atol=1e-12 * obs[0])
    above_noise = obs > 1e-9 * obs[0]  # ratios of rounding noise say nothing
    ratio = change_ratios(obs)[above_noise[1:]]
    assert (np.median(ratio[-20:]) < 1.0) == (expect == "converges")
    g = transient_growth(learning_map_for(le, law), 200)
    assert (g.rate < 1.0) == (expect == "converges")
    rho = np.max(np.abs(np.linalg.eigvals(learning_map_for(le, law).dense(active=True))))
    # the block iteration's settled rate is the spectral radius (dense, exact); measured
    # agreement 1e-3 after 200 trials
    assert g.rate == pytest.approx(rho, rel=0.02)


def _arm(duration: float, law_index: int, cutoff: float | None = None):
    cfg = paper_experiment()
    law = cfg.laws[law_index]
    if cutoff is not None:
        law = dataclasses.replace(law, q_filter=QFilter(cutoff, 2, "dct"))
    trial = dataclasses.replace(cfg.trial, duration=duration)
    return dataclasses.replace(cfg, laws=(law,), trial=trial,
                               stop=dataclasses.replace(cfg.stop, divergence_factor=1e12))


@pytest.fixture(scope="module")
def arm_lin():
    return linearise_experiment(_arm(1.0, 0))


def _cutoff_for_rate(le, law, target: float) -> float:
    omega, radius = unfiltered_radius(le, law)
    lo, hi = np.log(0.1), np.log(400.0)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if filtered_rate(QFilter(float(np.exp(mid))), omega, radius, le.lin.dt) <= target:
            lo = mid
        else:
            hi = mid
    return float(np.exp(lo))


@pytest.mark.parametrize(("law_index", "target"), [(2, None), (0, 1.02)],
                         ids=["converging-parallel-ilc", "diverging-current-pd"])
def test_predicted_rate_matches_the_arm_within_10_percent(arm_lin, law_index: int,
                                                          target: float | None) -> None:
    """On the arm (1 s trial, aligned start, default experiment): the parallel ILC law with
    its designed Q-filter (converging), and the paper's current-mode PD law with a Q-filter
    above its designed cut-off, where the symbol rate is 1.02 (diverging). Over 220 trials
    the predicted ratio of successive input changes is within 10 % of the co-simulated."""
    le = arm_lin
    base = _arm(1.0, law_index)
    cutoff = None if target is None else _cutoff_for_rate(le, base.laws[0], target)
    cfg = _arm(1.0, law_index, cutoff)
    law = cfg.laws[0]
    trials = 220
    result = run_experiment(dataclasses.replace(cfg, iterations=trials), quiet=True)
    obs = _observed(result)
    first = first_input_change(cfg, law)
    np.testing.assert_allclose(np.linalg.norm(first), obs[0], rtol=1e-12)
    pred = predicted_input_changes(le, law, first, len(obs))
    r_obs, r_pred = change_ratios(obs), change_ratios(pred)
    # every change is above rounding noise (~1e-16 of ||f||, ||f|| ~ obs[0] here): the
    # smallest, 2.3e-9 after 220 trials of the converging law, is 1e4 times above it
    assert len(r_obs) >= 200 and np.all(obs > 1e-13 * obs[0])
    # linearisation about the reference: the 10 % bound is the issue's; measured worst
    # ratio error 5.2 % (trial 1, large errors), median 3e-3 (converging), 1e-5 (diverging)
    np.testing.assert_allclose(r_pred, r_obs, rtol=0.10)
    late = np.median(r_obs[-20:])
    assert (late < 1.0) == (target is None)

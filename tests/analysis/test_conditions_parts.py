"""Parts of the convergence analysis (analysis/conditions.py) against hand computations:
the incremental gains along a recorded trial, the figures of a map (Q-filter: no
triangular rho), the along-trial report of a self-learning law, and the paper laws'
frequency figures."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from analysis_helpers import double_integrator, lti_trajectory

from ilc_cosim.analysis.conditions import (
    LinearisedExperiment,
    analyze_law,
    law_gain_arrays,
    learning_map_for,
    linearise_experiment,
    map_figures,
)
from ilc_cosim.config import paper_literal_experiment
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning import FixedGains, LearningLaw, QFilter, SelfLearningGains

SL = SelfLearningGains(a_p=2.0, b_p=3.0, c_p=4.0, a_d=0.5, b_d=1.5, c_d=2.0, d_d=3.0)


def incremental(e: float, de: float) -> tuple[float, float]:
    """d(kp(e) e + kd(e) de)/de and /d(de) of SL, by hand (as in test_laws)."""
    kp = 2.0 + 3.0 * (1 - 1 / math.cosh(4.0 * e))
    dkp = 3.0 * 4.0 * math.tanh(4.0 * e) / math.cosh(4.0 * e)
    z = 2.0 * math.exp(3.0 * e)
    dkd = -1.5 * 3.0 * z / (1 + z) ** 2
    return kp + dkp * e + dkd * de, 0.5 + 1.5 / (1 + z)


@pytest.mark.parametrize("mode", ["current", "previous", "both"])
def test_gain_arrays_along_a_trial_are_the_incremental_gains(mode: str) -> None:
    law = LearningLaw("sl", SL, mode=mode, lead=0)
    e = np.array([[0.1, -0.3], [0.0, 0.2], [-0.5, 0.05]])
    de = np.array([[1.0, 0.5], [-2.0, 0.0], [0.25, -1.0]])
    kc, kl = law_gain_arrays(law, 2, 3, True, e, de)
    learn = kc if mode != "previous" else kl
    assert learn.shape == (3, 2, 4)
    for i in range(3):
        for j in range(2):
            dp, dd = incremental(e[i, j], de[i, j])
            row = np.zeros(4)
            row[j], row[2 + j] = dp, dd  # [K_p | K_d] acting on (e, de)
            np.testing.assert_allclose(learn[i, j], row, rtol=1e-13, atol=0)
    other = kl if mode == "current" else kc
    if mode == "both":
        np.testing.assert_array_equal(kc, kl)
    else:
        np.testing.assert_array_equal(other, 0.0)


def test_gain_arrays_refuse_a_d_term_without_velocities() -> None:
    law = LearningLaw("par", FixedGains(1.0, 0.0), mode="parallel",
                      feedback=FixedGains(1.0, 2.0))
    with pytest.raises(ConfigError, match="needs velocity outputs"):
        law_gain_arrays(law, 1, 5, False)
    p_only = LearningLaw("par", FixedGains(1.0, 0.0), mode="parallel",
                         feedback=FixedGains(3.0, 0.0))
    kc, kl = law_gain_arrays(p_only, 1, 5, False)
    np.testing.assert_array_equal(kc[:, 0, 0], 3.0)  # the feedback acts in the trial
    np.testing.assert_array_equal(kl[:, 0, 0], 1.0)  # the learning gain between trials


def _linear(n_steps: int = 30) -> LinearisedExperiment:
    a, b, c = double_integrator(2.0, 0.01)
    lin = lti_trajectory(a, b, c, n_steps, 0.01)
    return LinearisedExperiment(lin, None, 1, True, np.arange(n_steps + 1) * 0.01, "test")


def test_map_figures_with_and_without_a_q_filter() -> None:
    le = _linear()
    plain = map_figures(learning_map_for(le, LearningLaw("c", FixedGains(20.0, 6.0))))
    assert plain["rho"] == 1.0  # block triangular, identity blocks (current mode)
    dense = learning_map_for(le, LearningLaw("c", FixedGains(20.0, 6.0))).dense(active=True)
    assert plain["norm"] == pytest.approx(np.linalg.norm(dense, 2), rel=1e-3)
    assert plain["growth"].amplification[0] == pytest.approx(plain["norm"], rel=1e-3)
    assert plain["growth"].peak == np.max(plain["growth"].amplification)
    assert plain["growth"].peak_trial == int(np.argmax(plain["growth"].amplification)) + 1
    law_q = LearningLaw("q", FixedGains(20.0, 6.0), q_filter=QFilter(5.0, 2))
    filtered = map_figures(learning_map_for(le, law_q))
    assert math.isnan(filtered["rho"])  # not block triangular: no exact rho claimed
    dense_q = learning_map_for(le, law_q).dense(active=True)
    assert filtered["norm"] == pytest.approx(np.linalg.norm(dense_q, 2), rel=1e-3)


def test_along_trial_report_of_a_self_learning_law() -> None:
    cfg = paper_literal_experiment()
    cfg = dataclasses.replace(cfg, trial=dataclasses.replace(cfg.trial, duration=0.05))
    le = linearise_experiment(cfg, duration=0.05)
    pd, sl = cfg.laws
    n_samples = le.lin.n_steps + 1
    rng = np.random.default_rng(2)
    e = 0.2 * rng.standard_normal((n_samples, 3))
    de = rng.standard_normal((n_samples, 3))
    assert analyze_law(cfg, pd, linearised=le, along=(e, de)).along_trial is None
    rep = analyze_law(cfg, sl, linearised=le, along=(e, de))
    along = rep.along_trial
    assert along is not None
    tmap = learning_map_for(le, sl, e=e, de=de)
    figs = map_figures(tmap)  # the same default horizon as analyze_law's
    assert along["norm_bound"] == figs["norm"] and along["growth_rate"] == figs["growth"].rate
    # the incremental gain d(kp(e) e + kd(e) de)/de = kp(e) + kp'(e) e + kd'(e) de per
    # sample, by hand
    a_p, b_p, c_p, b_d, c_d, d_d = (np.array(getattr(sl.gains, k)) for k in
                                    ("a_p", "b_p", "c_p", "b_d", "c_d", "d_d"))
    z = c_d * np.exp(d_d * e)
    kp_inc = (a_p + b_p * (1 - 1 / np.cosh(c_p * e))
              + b_p * c_p * np.tanh(c_p * e) / np.cosh(c_p * e) * e
              - b_d * d_d * z / (1 + z) ** 2 * de)
    assert along["kp_incremental_range"] == pytest.approx(
        [kp_inc.min(), kp_inc.max()], rel=1e-12)
    width = b_p
    outside = (kp_inc < a_p - 0.1 * width) | (kp_inc > a_p + b_p + 0.1 * width)
    assert along["fraction_outside_gain_box"] == pytest.approx(list(outside.mean(axis=0)))
    assert max(along["fraction_outside_gain_box"]) > 0  # the case is not trivial


def test_frequency_figures_of_the_paper_laws() -> None:
    """README: the current-trial sensitivity peaks at 1.54 and is 1.35 at Nyquist."""
    cfg = paper_literal_experiment()
    cfg = dataclasses.replace(cfg, trial=dataclasses.replace(cfg.trial, duration=0.05))
    le = linearise_experiment(cfg, duration=0.05)
    rep = analyze_law(cfg, cfg.laws[0], linearised=le)
    assert rep.frequency is not None and "first sample" in rep.frequency["point"]
    assert f"{rep.frequency['peak']:.3g}" == "1.54"
    assert f"{rep.frequency['high_frequency_limit']:.3g}" == "1.35"
    assert rep.curves["sensitivity"].max() == pytest.approx(rep.frequency["peak"], rel=1e-2)
    # a Q-filter lowers the frozen-time symbol rate
    law_q = dataclasses.replace(cfg.laws[0], q_filter=QFilter(4.08, 2))
    rep_q = analyze_law(cfg, law_q, linearised=le)
    assert rep_q.asymptotic_rate < rep.asymptotic_rate - 0.2
    assert math.isnan(rep_q.spectral_radius) and rep.spectral_radius == 1.0

"""The claim study: its figures recomputed by hand, its protocols checked independently."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ilc_cosim.config import paper_literal_experiment
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.sweep.claim import _compare, _scaled, claim_study, law_figures


def test_law_figures_by_hand() -> None:
    errors = [0.5, 0.05, 0.009, 0.004, 0.0009, *([0.0005] * 30)]
    peaks = [10.0] * 35
    f = law_figures(errors, peaks, None)
    assert (f.to_1e2, f.to_1e3) == (3, 5)  # first trials with max|e| <= 1e-2, <= 1e-3
    assert f.early == (0.5, 0.05, 0.009, 0.004, 0.0009)
    assert f.at_30 == 0.0005 and f.best_100 == 0.0005 and f.usable == 35
    capped = law_figures(errors, [10.0, 10.0, 10.0, 99.0] + [10.0] * 31, cap=50.0)
    assert capped.usable == 3 and capped.to_1e3 is None and capped.at_30 is None
    assert capped.best_100 == 0.009


@pytest.mark.parametrize(("a", "b", "verdict"), [
    (10, 12, "does not hold"), (12, 10, "holds"), (None, None, "tie"), (None, 5, "holds"),
    (1.000e-3, 1.005e-3, "tie"), (1.0e-3, 2.0e-3, "does not hold")])
def test_verdict_rule(a, b, verdict) -> None:
    assert _compare("c", "p", "m", a, b)["verdict"] == verdict


@pytest.fixture(scope="module")
def short_study():
    cfg = paper_literal_experiment()
    cfg = dataclasses.replace(cfg, trial=dataclasses.replace(cfg.trial, duration=0.5))
    return cfg, claim_study(cfg, trials=30, p_scales=(0.5, 1.0))


def test_claim_study_table_and_protocol_a_recomputed(short_study) -> None:
    cfg, study = short_study
    assert len(study.rows) == 15
    assert {r["protocol"][:3] for r in study.rows} == {"(a)", "(b)", "(c)"}
    result = run_experiment(dataclasses.replace(cfg, iterations=30), quiet=True)
    for lr in result.laws:
        errors = [m.max_tracked_error for m in lr.metrics]
        # an independent recomputation of the protocol-(a) figure "error at trial 30"
        got = study.protocols["a"][lr.law.name]["at_30"]
        assert got == errors[29] if len(errors) >= 30 else got is None


def test_protocol_b_equalises_the_trial_1_peak(short_study) -> None:
    cfg, study = short_study
    b = study.protocols["b"]
    pd = _scaled(cfg.laws[0], b["pd_gain_scale"], b["pd_gain_scale"])
    one = run_experiment(dataclasses.replace(cfg, laws=(pd,), iterations=1), quiet=True)
    peak = max(one.laws[0].metrics[0].peak_input.values())
    # bisection over 30 halvings of log(scale) in [0.05, 20]: relative error < 1e-7
    assert peak == pytest.approx(b["target_peak"], rel=1e-6)
    assert np.isfinite(b["pd_gain_scale"]) and b["pd_gain_scale"] > 0

"""Analytic layer: a scalar discrete plant y(t+1) = g u(t) under previous-trial P-type ILC.

With lead 1, u_{k+1}(t) = u_k(t) + gamma e_k(t+1) gives e_{k+1}(t+1) = (1 - gamma g)
e_k(t+1) exactly, so every error norm contracts by |1 - gamma g| per iteration.
"""

from __future__ import annotations

import numpy as np
import pytest
from linear_plants import ScalarDelayPlant

from ilc_cosim.config import ExperimentConfig, PlantConfig, StopConfig, TrialConfig
from ilc_cosim.learning import FixedGains, LearningLaw
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.reference import Reference


def scalar_config(gamma: float, mode: str = "previous", lead: int = 1) -> ExperimentConfig:
    return ExperimentConfig(
        name="scalar",
        plant=PlantConfig(model="robot3r", inputs=("u",), outputs=("y",), velocities=(),
                          monitor=()),
        trial=TrialConfig(duration=1.0, step=0.01),
        reference=Reference(expressions={"y": "sin(2*pi*t)"}),
        laws=(LearningLaw("p", FixedGains(kp=gamma, kd=0.0), mode=mode, lead=lead),),
        iterations=12,
        stop=StopConfig(divergence_factor=1e12),
    )


@pytest.mark.parametrize(("g", "gamma"), [(2.0, 0.3), (0.5, 1.0), (1.5, 1.2), (1.0, 1.9)])
def test_p_type_contracts_by_one_minus_gamma_g(g: float, gamma: float) -> None:
    result = run_experiment(scalar_config(gamma), quiet=True, keep_trials=True,
                            plant=ScalarDelayPlant(g))
    lr = result.laws[0]
    errors = np.array([tr.e[1:, 0] for tr in lr.trials])  # e(t0) = 0 is unaffected
    ratios = errors[1:] / errors[:-1]
    expected = 1.0 - gamma * g
    np.testing.assert_allclose(ratios, expected, rtol=1e-9, atol=0)
    curve = [m.max_abs_error["y"] for m in lr.metrics]
    np.testing.assert_allclose(np.array(curve[1:]) / curve[:-1], abs(expected), rtol=1e-9)


def test_p_type_without_lead_does_not_learn_the_delayed_sample() -> None:
    """Without the lead, u(t) is corrected by e(t), which u(t) cannot affect: e(t+1)
    still depends on the same update, and the first sample's error is never corrected."""
    result = run_experiment(scalar_config(0.5, lead=0), quiet=True, keep_trials=True,
                            plant=ScalarDelayPlant(1.0))
    errors = np.array([tr.e[:, 0] for tr in result.laws[0].trials])
    # e(t_0) stays at r(0) = 0 and e(t_1) = r(t_1) - u(t_0): u(t_0) learns from e(t_0) = 0
    np.testing.assert_allclose(errors[:, 1], errors[0, 1], rtol=1e-12)


def test_divergent_gain_is_reported_as_divergence() -> None:
    cfg = scalar_config(2.5)  # |1 - 2.5 * 1| = 1.5 > 1
    cfg = ExperimentConfig(**{**cfg.__dict__, "stop": StopConfig(divergence_factor=10.0),
                              "iterations": 30})
    result = run_experiment(cfg, quiet=True, keep_trials=True,
                            plant=ScalarDelayPlant(1.0))
    verdict = result.laws[0].verdict
    assert verdict.status == "diverged"
    assert "exceeds 10 x" in verdict.reason
    # 1.5^k > 10 first at k = 6, i.e. trial 7
    assert verdict.iterations == 7
    assert not result.ok

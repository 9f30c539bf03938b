"""Predicted contraction against simulation: the master itself and a direct numpy loop."""

from __future__ import annotations

import numpy as np
import pytest
from analysis_helpers import (
    LinearPlant,
    double_integrator,
    linear_config,
    lti_trajectory,
    simulate_current_pd,
)

from ilc_cosim.analysis import IlcOperator, gain_matrices, largest_singular_value
from ilc_cosim.learning import FixedGains, LearningLaw
from ilc_cosim.master.experiment import run_experiment


def scalar_operator(g: float, gamma: float, n_steps: int, lead: int = 1) -> IlcOperator:
    # y(t_{k+1}) = g u(t_k): one state x = y, A = 0, B = g, C = 1
    lin = lti_trajectory([[0.0]], [[g]], [[1.0]], n_steps, 0.01)
    return IlcOperator(lin, gain_matrices([gamma], None, n_steps + 1), False, True, lead)


@pytest.mark.parametrize(("g", "gamma"), [(2.0, 0.3), (0.5, 1.0), (1.5, 1.2), (1.0, 1.9)])
def test_scalar_p_type_radius_and_contraction(g: float, gamma: float) -> None:
    n = 100
    op = scalar_operator(g, gamma, n)
    expected = abs(1.0 - gamma * g)
    assert op.spectral_radius() == pytest.approx(expected, abs=1e-14)
    predicted = largest_singular_value(op.operator(), tol=1e-8)
    assert predicted == pytest.approx(expected, rel=1e-10)
    # the master, on the scalar plant, previous mode with lead 1
    law = LearningLaw("p", FixedGains(kp=gamma, kd=0.0), mode="previous", lead=1)
    cfg = linear_config(law, duration=n * 0.01, step=0.01, iterations=10, velocities=False)
    plant = LinearPlant([[0.0]], [[g]], [[1.0]], outputs=("q",))
    trials = run_experiment(cfg, quiet=True, keep_trials=True, plant=plant).laws[0].trials
    e = np.array([np.linalg.norm(tr.e[1:, 0]) for tr in trials])
    np.testing.assert_allclose(e[1:] / e[:-1], predicted, rtol=1e-9)
    assert np.all(np.diff(e) < 0) == (predicted < 1)


def test_current_mode_lti_contraction_equals_simulation() -> None:
    """Start from the worst direction: one trial multiplies ||u|| by exactly ||T||_2."""
    dt, n, m, kp, kd = 0.01, 60, 2.0, 50.0, 15.0
    a, b, c = double_integrator(m, dt)
    op = IlcOperator(lti_trajectory(a, b, c, n, dt), gain_matrices([kp], [kd], n + 1),
                     current=True, previous=False)
    predicted = largest_singular_value(op.operator(), tol=1e-8)
    _, s, vt = np.linalg.svd(op.dense())
    assert predicted == pytest.approx(s[0], rel=1e-9)
    f_first = np.append(vt[0], 0.0)  # u_N is never applied
    u = simulate_current_pd(a, b, c, kp, kd, f_first, n_trials=4)
    ratios = np.linalg.norm(u[:, :n], axis=1) / np.linalg.norm(
        np.vstack([f_first[None, :n], u[:-1, :n]]), axis=1)
    assert ratios[0] == pytest.approx(predicted, rel=1e-9)
    assert np.all(ratios <= predicted * (1 + 1e-12))
    assert op.spectral_radius() == 1.0  # current-trial feedback alone: all eigenvalues 1


@pytest.mark.parametrize(("mode", "lead"), [("current", 0), ("previous", 1), ("both", 1)])
def test_operator_propagates_the_masters_input_updates(mode: str, lead: int) -> None:
    """u_{j+1} - u_j = T (u_j - u_{j-1}) for the actual master on a linear plant."""
    dt, m = 0.01, 2.0
    a, b, c = double_integrator(m, dt)
    law = LearningLaw("pd", FixedGains(kp=20.0, kd=6.0), mode=mode, lead=lead)
    cfg = linear_config(law, duration=1.0, step=dt, iterations=5, expression="1 - cos(3*t)")
    trials = run_experiment(cfg, quiet=True, keep_trials=True,
                            plant=LinearPlant(a, b, c)).laws[0].trials
    n = len(trials[0].u) - 1
    op = IlcOperator(lti_trajectory(a, b, c, n, dt), gain_matrices([20.0], [6.0], n + 1),
                     current=law.acts_in_trial, previous=law.learns_between_trials, lead=lead)
    du = np.diff(np.array([tr.u[:n, 0] for tr in trials]), axis=0)
    for j in range(1, len(du)):
        np.testing.assert_allclose(op.apply(du[j - 1][:, None])[:, 0], du[j],
                                   rtol=1e-9, atol=1e-9 * np.abs(du[j]).max())


def test_predicted_divergence_diverges_and_monotonic_decreases() -> None:
    dt, m = 0.01, 2.0
    a, b, c = double_integrator(m, dt)
    n = 100
    lin = lti_trajectory(a, b, c, n, dt)
    # previous-mode PD with lead 1: diagonal block 1 - (kp CqB + kd CvB) = 1 - 4.0075 here
    kp, kd = 100.0, 800.0
    op = IlcOperator(lin, gain_matrices([kp], [kd], n + 1), False, True, 1)
    assert op.spectral_radius() > 1.0
    law = LearningLaw("bad", FixedGains(kp=kp, kd=kd), mode="previous", lead=1)
    cfg = linear_config(law, duration=n * dt, step=dt, iterations=40, divergence_factor=100.0,
                        expression="1 - cos(2*pi*t)")
    verdict = run_experiment(cfg, quiet=True, plant=LinearPlant(a, b, c)).laws[0].verdict
    assert verdict.status == "diverged"
    # and a monotonic law: scalar P-type, ||T|| = 0.4 < 1
    op = scalar_operator(1.0, 0.6, 50)
    assert largest_singular_value(op.operator(), tol=1e-8) < 1.0
    law = LearningLaw("good", FixedGains(kp=0.6, kd=0.0), mode="previous", lead=1)
    cfg = linear_config(law, duration=0.5, step=0.01, iterations=15, velocities=False)
    plant = LinearPlant([[0.0]], [[1.0]], [[1.0]], outputs=("q",))
    curve = [m.max_abs_error["q"] for m in run_experiment(cfg, quiet=True, plant=plant)
             .laws[0].metrics]
    assert np.all(np.diff(curve) < 0)


def test_frozen_symbol_rate_closed_forms_and_long_trial_growth() -> None:
    from ilc_cosim.analysis import frozen_symbol_rate

    g, gamma = 1.5, 1.2
    rate, _ = frozen_symbol_rate(np.zeros((1, 1)), np.array([[g]]), np.eye(1),
                                 np.array([[gamma]]), 0.01, current=False, previous=True)
    assert rate == pytest.approx(abs(1 - gamma * g), rel=1e-12)
    # current-trial PD on a sampled double integrator: 1 / (1 - kd dt / (2 m)) at Nyquist
    dt, m, kp, kd = 1e-3, 0.5, 50.0, 100.0
    a, b, c = double_integrator(m, dt)
    rate, where = frozen_symbol_rate(a, b, c, np.array([[kp, kd]]), dt, current=True,
                                     previous=False)
    assert rate == pytest.approx(1 / (1 - kd * dt / (2 * m)), rel=1e-9)
    assert where == pytest.approx(np.pi / dt)
    # repeated trials on a long trial: ||du_{j+1}|| / ||du_j|| climbs towards the rate
    n = 2000
    op = IlcOperator(lti_trajectory(a, b, c, n, dt), gain_matrices([kp], [kd], n + 1),
                     current=True, previous=False)
    v = np.random.default_rng(0).standard_normal((n, 1))
    ratios = []
    for _ in range(60):
        w = op.apply(v)
        ratios.append(np.linalg.norm(w) / np.linalg.norm(v))
        v = w / np.linalg.norm(w)
    assert ratios[-1] == pytest.approx(rate, rel=5e-3)
    assert np.all(np.diff(ratios[5:]) > 0)

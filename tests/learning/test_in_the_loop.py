"""The Q-filter, the forgetting factor and the lead *inside* the loop: the between-trial
update against a hand-written formula, and whole runs of ``run_experiment`` against a
3-sample trial computed by hand (plain numpy: the DCT-II written as a matrix, the
Butterworth magnitude in closed form), so that none of the law's own code is the
reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from linear_plants import ScalarDelayPlant

from ilc_cosim.config import ExperimentConfig, PlantConfig, StopConfig, TrialConfig
from ilc_cosim.learning import FixedGains, LearningLaw, QFilter
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.reference import Reference

STEP = 0.25  # s: t = 0, 0.25, 0.5 are exact, and so is r = 4 t = 0, 1, 2
G = 0.5      # plant: y(t_{k+1}) = G u(t_k)


def dct_matrix(m: int) -> np.ndarray:
    """The orthonormal DCT-II, ``C[k, n] = s_k cos(pi k (2n + 1) / (2m))``."""
    k, n = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
    s = np.where(k == 0, math.sqrt(1.0 / m), math.sqrt(2.0 / m))
    return s * np.cos(np.pi * k * (2 * n + 1) / (2 * m))


def q_matrix(cutoff: float, order: int, m: int, dt: float) -> np.ndarray:
    """``C^T diag(|H|^2) C`` with the digital Butterworth magnitude in closed form,
    ``|H(e^{jw})|^2 = 1 / (1 + (tan(w/2) / tan(pi fc dt))^(2 order))`` (bilinear design),
    at the DCT frequencies ``w_k = pi k / m``."""
    w = np.pi * np.arange(m) / m
    gains = 1.0 / (1.0 + (np.tan(w / 2) / np.tan(np.pi * cutoff * dt)) ** (2 * order))
    c = dct_matrix(m)
    return c.T @ np.diag(gains) @ c


def test_q_filter_is_applied_in_the_between_trial_update() -> None:
    """The planted bug 'the Q-filter never applied in LearningLaw.update': the update of
    a filtered law is Q times the unfiltered update, and differs from it."""
    dt, m = 0.01, 40
    rng = np.random.default_rng(5)
    u, e, de = (rng.standard_normal((m, 2)) for _ in range(3))
    gains = FixedGains(kp=[2.0, 3.0], kd=[0.5, 0.25])
    for mode in ("current", "previous", "both"):
        plain = LearningLaw("l", gains, mode=mode, lead=1, forgetting=0.2)
        filtered = LearningLaw("l", gains, mode=mode, lead=1, forgetting=0.2,
                               q_filter=QFilter(5.0, 2))
        raw = plain.update(u, e, de, dt)
        got = filtered.update(u, e, de, dt)
        # by hand: (1 - phi) u + [learns between trials] (kp e + kd de) one sample ahead
        inc = np.array([2.0, 3.0]) * e + np.array([0.5, 0.25]) * de
        ahead = np.vstack([inc[1:], inc[-1:]])
        expected_raw = 0.8 * u + (ahead if mode != "current" else 0.0)
        # elementwise products and one sum: the same arithmetic, hence exact
        np.testing.assert_array_equal(raw, expected_raw)
        q = q_matrix(5.0, 2, m, dt)
        # two evaluation orders of the same linear map (scipy's DCT vs a dense matrix):
        # rounding, measured 7.8e-16 relative to max|u|; 8e-15 is 10x that
        np.testing.assert_allclose(got, q @ expected_raw, rtol=0,
                                   atol=8e-15 * np.abs(expected_raw).max())
        assert np.abs(got - raw).max() > 0.1 * np.abs(raw).max()  # the filter does act


def hand_run(mode: str, gamma: float, phi: float, lead: int, q: np.ndarray | None,
             iterations: int) -> tuple[np.ndarray, np.ndarray]:
    """The master's sampled-data loop on y(t_{k+1}) = G u(t_k), r = (0, 1, 2), by hand.

    Returns the stored inputs ``f_j`` and the errors ``e_j`` of every trial,
    each ``(iterations, 3)``."""
    r = np.array([0.0, 1.0, 2.0])
    f = np.zeros(3)
    fs, es = [], []
    for _ in range(iterations):
        y, u, e = 0.0, np.zeros(3), np.zeros(3)
        for k in range(3):
            e[k] = r[k] - y
            u[k] = f[k] + (gamma * e[k] if mode in ("current", "both") else 0.0)
            y = G * u[k]  # held over [t_k, t_k+1); u(t_2) is recorded, not applied
        fs.append(f.copy())
        es.append(e.copy())
        nxt = (1.0 - phi) * u
        if mode in ("previous", "both"):
            ahead = np.concatenate([e[lead:], np.repeat(e[-1:], lead)])
            nxt = nxt + gamma * ahead
        f = q @ nxt if q is not None else nxt
    return np.array(fs), np.array(es)


def three_sample_config(law: LearningLaw, iterations: int) -> ExperimentConfig:
    return ExperimentConfig(
        name="three",
        plant=PlantConfig(model="robot3r", inputs=("u",), outputs=("y",), velocities=(),
                          monitor=()),
        trial=TrialConfig(duration=2 * STEP, step=STEP),
        reference=Reference(expressions={"y": "4*t"}),
        laws=(law,),
        iterations=iterations,
        stop=StopConfig(divergence_factor=1e12),
    )


CASES = [  # (mode, gamma, forgetting, lead, Q-filter cut-off or None)
    ("previous", 0.8, 0.1, 1, 0.6),
    ("previous", 0.8, 0.0, 1, None),
    ("current", 0.7, 0.2, 0, 0.9),
    ("both", 0.6, 0.05, 1, 0.6),
    ("both", 0.6, 0.3, 2, None),
]


@pytest.mark.parametrize(("mode", "gamma", "phi", "lead", "cutoff"), CASES)
def test_run_experiment_matches_a_three_sample_run_by_hand(mode, gamma, phi, lead, cutoff
                                                            ) -> None:
    qf = QFilter(cutoff, 1, "dct") if cutoff is not None else None
    law = LearningLaw("l", FixedGains(gamma, 0.0), mode=mode, lead=lead, forgetting=phi,
                      q_filter=qf)
    n_it = 4
    result = run_experiment(three_sample_config(law, n_it), quiet=True, keep_trials=True,
                            plant=ScalarDelayPlant(G))
    trials = result.laws[0].trials
    assert len(trials) == n_it
    q = q_matrix(cutoff, 1, 3, STEP) if cutoff is not None else None
    f_hand, e_hand = hand_run(mode, gamma, phi, lead, q, n_it)
    f_run = np.array([tr.u_ff[:, 0] for tr in trials])
    e_run = np.array([tr.e[:, 0] for tr in trials])
    if q is None:
        # the same few multiplications and additions in the same order: exact
        np.testing.assert_array_equal(f_run, f_hand)
        np.testing.assert_array_equal(e_run, e_hand)
    else:
        # the filter by scipy's DCT against a dense matrix and the closed-form magnitude:
        # rounding only, measured <= 2.7e-15 absolute on values up to 3; 2.5e-14 (9x)
        np.testing.assert_allclose(f_run, f_hand, rtol=0, atol=2.5e-14)
        np.testing.assert_allclose(e_run, e_hand, rtol=0, atol=2.5e-14)
    # the recorded input change is ||f_{j+1} - f_j||, also by hand
    changes = [m.input_change for m in result.laws[0].metrics[:-1]]
    np.testing.assert_allclose(changes, np.linalg.norm(np.diff(f_hand, axis=0), axis=1),
                               rtol=2e-14, atol=0)  # rounding: measured 2.0e-15


@pytest.mark.parametrize("option", ["q_filter", "forgetting", "lead"])
def test_each_option_changes_the_run(option: str) -> None:
    """A run with the Q-filter (forgetting, lead) differs from one without: the option is
    not silently dropped anywhere between the law and the master."""
    base = dict(mode="previous", lead=1, forgetting=0.0, q_filter=None)
    changed = {"q_filter": QFilter(0.6, 1, "dct"), "forgetting": 0.1, "lead": 0}
    other = {**base, option: changed[option]}
    runs = []
    for kw in (base, other):
        law = LearningLaw("l", FixedGains(0.8, 0.0), **kw)
        res = run_experiment(three_sample_config(law, 3), quiet=True, keep_trials=True,
                             plant=ScalarDelayPlant(G))
        runs.append(np.array([tr.u_ff[:, 0] for tr in res.laws[0].trials]))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])  # trial 1 starts from zero
    assert np.abs(runs[0][1:] - runs[1][1:]).max() > 1e-3

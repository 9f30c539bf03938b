"""Model-based learners (gradient, norm-optimal, Newton): the O(N) sweeps and the Riccati
solve against dense closed forms, the learner run by the master on linear plants (exact
lifted models), Newton's quadratic convergence on the nonlinear arm, and a third-party
FMU learned with its identified lifted plant."""

from __future__ import annotations

import numpy as np
import pytest
from linear_plants import LinearPlant, ScalarDelayPlant

from ilc_cosim.config import parse_experiment
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.master.model_learning import (
    DenseModel,
    DenseSolver,
    RiccatiSolver,
    StateSpaceModel,
    estimate_norm,
)

RNG = np.random.default_rng(7)


def random_ltv(n: int = 25, nx: int = 4, nu: int = 2, ny: int = 3, seed: int = 3):
    rng = np.random.default_rng(seed)
    a = np.eye(nx) + 0.15 * rng.standard_normal((n, nx, nx))
    return a, rng.standard_normal((n, nx, nu)), rng.standard_normal((n, ny, nx))


def dense_noilc(g, eps, u, w, r, s, n):
    wt, rt, st = (np.tile(np.broadcast_to(v, (k,)), n) for v, k in
                  ((w, g.shape[0] // n), (r, g.shape[1] // n), (s, g.shape[1] // n)))
    lhs = g.T @ (wt[:, None] * g) + np.diag(rt + st)
    return np.linalg.solve(lhs, g.T @ (wt * eps.ravel()) - st * u.ravel())


@pytest.mark.parametrize("native", [True, False], ids=["C", "numpy"])
def test_sweeps_equal_the_dense_lifted_plant(native) -> None:
    a, b, c = random_ltv()
    model = StateSpaceModel(a, b, c, native=native)
    g = model.dense()
    # independent construction of the Markov parameters G[k, s] = C_k A_k..A_{s+1} B_s
    k, s = 7, 3
    ref = c[k] @ a[k] @ a[k - 1] @ a[k - 2] @ a[k - 3] @ b[s]
    # products in another order: measured 2.8e-15 relative, 3e-14 is 10x
    assert np.allclose(g[3 * k:3 * k + 3, 2 * s:2 * s + 2], ref, rtol=3e-14, atol=0)
    assert np.all(g[:3 * 3, 2 * 3:] == 0.0)  # causal: no output before its input
    du, w = RNG.standard_normal((25, 2)), RNG.standard_normal((25, 3))
    # one sweep of 25 small products against one dense product (values up to ~20):
    # measured 1.7e-14 (apply) and 3.2e-14 (adjoint); 3e-13 is ~10x
    assert np.allclose(model.apply(du).ravel(), g @ du.ravel(), rtol=0, atol=3e-13)
    assert np.allclose(model.adjoint(w).ravel(), g.T @ w.ravel(), rtol=0, atol=3e-13)


@pytest.mark.parametrize("native", [True, False], ids=["C", "numpy"])
def test_riccati_solve_equals_the_dense_norm_optimal_form(native) -> None:
    a, b, c = random_ltv()
    model = StateSpaceModel(a, b, c, native=native)
    w, r, s = np.array([1.0, 2.0, 0.5]), np.array([0.1, 0.3]), np.array([0.05, 0.0])
    solver = RiccatiSolver(model, w, r + s, s)
    eps, u = RNG.standard_normal((25, 3)), RNG.standard_normal((25, 2))
    du = solver.solve(eps, u).ravel()
    ref = dense_noilc(model.dense(), eps, u, w, r, s, 25)
    # both backward-stable direct solves of a system with condition ~1e5: measured 1.6e-13
    # (Riccati) and 2.1e-13 (dense) relative; 2e-12 is ~10x
    assert np.max(np.abs(du - ref)) <= 2e-12 * np.max(np.abs(ref))
    dense = DenseSolver(DenseModel(model.dense(), 25), w, r + s, s).solve(eps, u).ravel()
    assert np.max(np.abs(dense - ref)) <= 2e-12 * np.max(np.abs(ref))


def test_riccati_without_input_weight_is_the_inverse_model() -> None:
    """R = 0 on a square plant: the solve inverts G (Newton's step), e_next = 0."""
    a, b, c = random_ltv(n=20, nx=3, nu=2, ny=2)
    b = b + 2.0 * c.transpose(0, 2, 1)[:, :, :2]  # C_{k} A_k B_k well away from singular
    model = StateSpaceModel(a, b, c)
    eps = RNG.standard_normal((20, 2))
    du = RiccatiSolver(model, np.ones(2), np.zeros(2)).solve(eps)
    # tolerance: cond(G) ~1e3 here, so ~1e-13 of |eps| ~ 1
    assert np.max(np.abs(model.apply(du) - eps)) < 1e-9


def test_power_iteration_estimates_the_weighted_norm() -> None:
    a, b, c = random_ltv()
    model = StateSpaceModel(a, b, c)
    w = np.array([1.0, 4.0, 0.25])
    sigma, _ = estimate_norm(model, w, iterations=500, tol=1e-12)
    exact = np.linalg.norm(np.sqrt(np.tile(w, 25))[:, None] * model.dense(), 2)
    # power iteration converges from below at the rate (sigma_2/sigma_1)^2 per iteration
    assert exact * (1 - 1e-6) <= sigma <= exact * (1 + 1e-12)


# -- the learner run by the master ----------------------------------------------------

def linear_experiment(law: dict, iterations: int = 2, duration: float = 0.4,
                      outputs: tuple = ("q",), velocities: tuple = ()) -> dict:
    return {
        "name": "linear", "iterations": iterations,
        "plant": {"inputs": ["u"], "outputs": list(outputs), "velocities": list(velocities),
                  "monitor": []},
        "trial": {"duration": duration, "step": 0.01},
        "reference": {"signals": {"q": "sin(2*pi*t)*t"}},
        "laws": [law],
    }


def mass_spring(dt: float = 0.01):
    """Exact ZOH discretisation of q'' = -4 q - 0.5 q' + u."""
    from scipy.linalg import expm

    ac = np.array([[0.0, 1.0], [-4.0, -0.5]])
    m = expm(np.block([[ac, np.array([[0.0], [1.0]])], [np.zeros((1, 3))]]) * dt)
    return m[:2, :2], m[:2, 2:], np.eye(2)


def lifted(a, b, c, n):
    return StateSpaceModel(np.repeat(a[None], n, 0), np.repeat(b[None], n, 0),
                           np.repeat(c[None], n, 0)).dense()


def test_norm_optimal_update_equals_the_closed_form_on_an_lti_plant() -> None:
    a, b, c = mass_spring()
    law = {"name": "no", "type": "norm_optimal", "model": "identified",
           "weights": 2.0, "input_weights": 1e-4}
    cfg = parse_experiment(linear_experiment(law))
    res = run_experiment(cfg, quiet=True, plant=LinearPlant(a, b, c), keep_trials=True)
    t1, t2 = res.laws[0].trials
    n = t1.e.shape[0] - 1
    g = lifted(a, b, c[:1], n)  # independent: the exact lifted plant from (A, B, C)
    expected = t1.u[:-1].ravel() + np.linalg.solve(
        2.0 * g.T @ g + 1e-4 * np.eye(n), 2.0 * g.T @ t1.e[1:].ravel())
    # identification of a linear plant by central differences is exact to rounding
    # (~1e-13 relative), the dense solve has condition ~1e6: 1e-10 leaves a margin
    assert np.max(np.abs(t2.u_ff[:-1].ravel() - expected)) <= 1e-10 * np.max(np.abs(expected))
    assert np.array_equal(t2.u_ff[-1], t2.u_ff[-2])  # u(t_N) acts on nothing: held


def test_gradient_law_contracts_by_exactly_the_operator_norm() -> None:
    """y_{k+1} = g u_k: G = g I, so e_{k+1} = (1 - beta w g^2) e_k for every error, and
    ||I - beta G G^T W|| = |1 - beta w g^2| = 0.7 here."""
    g, w = 2.5, 0.5
    beta = 0.3 / (w * g * g)
    law = {"name": "gr", "type": "gradient", "model": "identified", "weights": w,
           "step": beta}
    cfg = parse_experiment(linear_experiment(law, iterations=5))
    res = run_experiment(cfg, quiet=True, plant=ScalarDelayPlant(g), keep_trials=True)
    norms = np.array([np.linalg.norm(t.e) for t in res.laws[0].trials])
    from ilc_cosim.analysis.model_based import mismatch_condition

    gl = g * np.eye(40)
    cond = mismatch_condition(gl, gl, "gradient", n_samples=40, w=w, step=beta)
    assert cond.error_contraction == pytest.approx(0.7, abs=1e-12)
    # identification exact to rounding: the ratio is 0.7 to ~1e-14
    assert np.allclose(norms[1:] / norms[:-1], cond.error_contraction, rtol=1e-10, atol=0)


def test_gradient_default_step_is_one_over_the_squared_norm() -> None:
    """beta = 1 / ||W^(1/2) G||^2 = 1 / (w g^2): one trial removes the error of G = g I."""
    law = {"name": "gr", "type": "gradient", "model": "identified", "weights": 3.0}
    res = run_experiment(parse_experiment(linear_experiment(law, iterations=2)), quiet=True,
                         plant=ScalarDelayPlant(0.8), keep_trials=True)
    e1, e2 = (np.max(np.abs(t.e)) for t in res.laws[0].trials)
    assert e2 < 1e-10 * e1  # power iteration on g I converges in one step


def test_projected_gradient_respects_the_input_limits() -> None:
    law = {"name": "gr", "type": "gradient", "model": "identified", "input_limit": 0.2,
           "step": 0.5}
    res = run_experiment(parse_experiment(linear_experiment(law, iterations=4)), quiet=True,
                         plant=ScalarDelayPlant(1.0), keep_trials=True)
    trials = res.laws[0].trials
    assert np.max(np.abs(trials[-1].u_ff)) == pytest.approx(0.2)  # clipped, not exceeded
    norms = [np.linalg.norm(t.e) for t in trials]
    assert np.all(np.diff(norms) < 0)  # projection onto a convex set keeps it monotonic


def test_newton_converges_quadratically_on_the_nonlinear_arm() -> None:
    """Newton re-linearises the 3R arm (CasADi plant, nominal model) along every trial."""
    import tomllib

    from ilc_cosim.config import builtin_toml_text

    d = tomllib.loads(builtin_toml_text("paper"))
    d["plant"]["backend"] = "casadi"
    d["trial"] = {"duration": 1.0, "step": 0.002}
    d["iterations"] = 5
    d["laws"] = [{"name": "newton", "type": "newton", "input_weights": 1e-20,
                  "feedback": {"kp": [400.0, 200.0, 40.0], "kd": [300.0, 150.0, 30.0]}}]
    res = run_experiment(parse_experiment(d), quiet=True, compiled=False, keep_trials=True)
    e = np.array([m.max_tracked_error for m in res.laws[0].metrics])
    # measured: 2.1e-1, 5.2e-3, 4.6e-6, 1.8e-12 (then the rounding floor ~1e-12)
    quad = e[1:4] / e[:3] ** 2
    assert np.all(quad < 0.5), quad  # e_{k+1} <= C e_k^2 with C ~0.17 measured
    lin = e[1:4] / e[:3]
    # the linear rate itself collapses (measured by 27x and 2200x per trial)
    assert np.all(lin[1:] < 0.1 * lin[:-1]), lin
    assert e[3] < 1e-10


def test_third_party_fmu_learned_with_its_identified_model(thirdparty_fmus) -> None:
    law = {"name": "no", "type": "norm_optimal", "model": "identified", "input_weights": 1e-6}
    data = {
        "name": "ms", "iterations": 20,
        "plant": {"fmu": str(thirdparty_fmus["ok"]), "inputs": ["F"], "outputs": ["pos"],
                  "velocities": ["vel"], "monitor": [], "isolated": False,
                  "parameters": {"m": 1.0, "c": 0.5, "k": 4.0, "pos0": 0.0}},
        "trial": {"duration": 2.0, "step": 0.01},
        "reference": {"signals": {"pos": "0.1*(1 - cos(pi*t))"}},
        "laws": [law],
    }
    lr = run_experiment(parse_experiment(data), quiet=True, keep_trials=True).laws[0]
    peak = np.array([m.max_tracked_error for m in lr.metrics])
    l2 = np.array([np.linalg.norm(t.e) for t in lr.trials])
    assert np.all(np.diff(l2) < 0), l2
    assert np.all(np.diff(peak) < 0), peak
    assert peak[-1] < peak[0] / 100, peak  # measured: 3000x


def test_closed_loop_identification_matches_the_lifted_feedback_formula() -> None:
    """Pulses through whole trials of a parallel law identify the closed loop; closing the
    exact open-loop lifted plant with u_k = f_k - Kfb z_k gives the same matrix."""
    from ilc_cosim.master.model_learning.sources import (
        dense_learning_plant,
        feedback_matrix,
        identify_by_trials,
    )
    from ilc_cosim.master.trial import TrialRunner

    a, b, c = mass_spring()
    law = {"name": "no", "type": "norm_optimal", "model": "identified",
           "feedback": {"kp": 5.0, "kd": 2.0}}
    cfg = parse_experiment(linear_experiment(law, velocities=("qd",)))
    n = 30
    zero = np.zeros((n + 1, 1))
    runner = TrialRunner(LinearPlant(a, b, c), cfg.laws[0], zero, zero, 0.01,
                         has_velocity=True)
    g_cl, info = identify_by_trials(lambda u: runner.run(u, 0), n, 1, [0, 1])
    expected = dense_learning_plant(lifted(a, b, c, n), n, 2, 2,
                                    feedback_matrix(cfg.laws[0], 1))
    # central differences of a linear plant: exact up to rounding / eps (~1e-13)
    assert np.allclose(g_cl, expected, rtol=0, atol=1e-10 * np.max(np.abs(expected)))
    assert info["causality_violation"] == 0.0 and info["trials"] == 2 * n
    assert not np.allclose(expected, lifted(a, b, c, n), atol=1e-3)  # the loop matters

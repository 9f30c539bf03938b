"""The mismatch condition of the model-based laws: closed forms for a gain mismatch, and
the prediction checked on both sides of its boundary by iterating the learners' own
solvers against the "true" lifted plant."""

from __future__ import annotations

import numpy as np
import pytest

from ilc_cosim.analysis.model_based import analyze_model_based_law, mismatch_condition
from ilc_cosim.config import builtin_experiment
from ilc_cosim.master.model_learning import RiccatiSolver, StateSpaceModel

N, NX, NU, NY = 30, 4, 2, 2


def model(seed: int = 5, scale: float = 0.1, direct: float = 0.0) -> StateSpaceModel:
    """A random stable LTV model; ``direct > 0`` aligns Cn_k with B_k^T so the diagonal
    blocks Cn_k B_k dominate (a well-conditioned G)."""
    rng = np.random.default_rng(seed)
    a = 0.9 * np.eye(NX) + scale * rng.standard_normal((N, NX, NX))
    b = rng.standard_normal((N, NX, NU))
    c = rng.standard_normal((N, NY, NX)) + direct * b.transpose(0, 2, 1)[:, :NY]
    if direct:
        a = 0.5 * a
    return StateSpaceModel(a, b, c)


def iterate(kind: str, m: StateSpaceModel, g_true: np.ndarray, e0: np.ndarray, trials: int,
            r: float = 1e-2, beta: float | None = None) -> np.ndarray:
    """||e_k|| of the linear iteration: the law's update on model m, the plant g_true."""
    solver = RiccatiSolver(m, np.ones(NY), np.full(NU, r)) if kind != "gradient" else None
    e, out = e0.copy(), [np.linalg.norm(e0)]
    for _ in range(trials):
        du = beta * m.adjoint(e) if solver is None else solver.solve(e)
        e = e - (g_true @ du.ravel()).reshape(N, NY)
        out.append(np.linalg.norm(e))
    return np.array(out)


def test_gain_mismatch_closed_forms() -> None:
    """G_true = a G: positivity = a, and ||I - a beta G G^T|| = max |1 - a beta sigma^2|."""
    m = model()
    g = m.dense()
    sigma = np.linalg.svd(g, compute_uv=False)
    for a in (0.5, 1.0, -0.3):
        cond = mismatch_condition(g, a * g, "gradient", n_samples=N)
        beta = 1.0 / sigma[0] ** 2
        # SVD-basis figures against closed forms: rounding of a 60 x 60 SVD, ~1e-13
        assert cond.positivity == pytest.approx(a, abs=1e-9)
        assert cond.step == pytest.approx(beta, rel=1e-12)
        assert cond.error_contraction == pytest.approx(
            np.max(np.abs(1 - a * beta * sigma ** 2)), abs=1e-9)
        no = mismatch_condition(g, a * g, "norm_optimal", n_samples=N, r=1e-2)
        assert no.error_contraction == pytest.approx(
            np.max(np.abs(1 - a * sigma ** 2 / (sigma ** 2 + 1e-2))), abs=1e-9)


@pytest.mark.parametrize("kind", ["gradient", "norm_optimal"])
def test_condition_predicts_both_sides_of_the_gain_boundary(kind) -> None:
    """Boundary: a* = 2 (gradient, beta = 1/sigma_1^2) and a* = 2 (sigma_1^2 + r)/sigma_1^2
    (norm-optimal); the iteration converges monotonically 1 % below it and diverges 1 %
    above it."""
    m = model()
    g = m.dense()
    s1 = np.linalg.norm(g, 2)
    beta = 1.0 / s1 ** 2
    boundary = 2.0 if kind == "gradient" else 2.0 * (s1 ** 2 + 1e-2) / s1 ** 2
    e0 = np.random.default_rng(0).standard_normal((N, NY))
    for a, stable in ((0.99 * boundary, True), (1.01 * boundary, False)):
        cond = mismatch_condition(g, a * g, kind, n_samples=N, r=1e-2)
        assert cond.monotonic is stable, (a, cond)
        norms = iterate(kind, m, a * g, e0, 400, beta=beta)
        if stable:
            assert np.all(np.diff(norms) < 0)
        else:  # the top direction grows by |1 - a sigma_1^2 ...| ~ 1.01 per trial
            assert norms[-1] > 10 * norms[0]


def test_condition_predicts_a_structural_mismatch() -> None:
    """G_true from perturbed dynamics: a mild perturbation keeps ||I - G_true L|| < 1 and
    every error decreases; a strong one exceeds 1 and its worst error grows in one trial
    by exactly that factor."""
    m = model(direct=3.0)
    g = m.dense()
    e_rng = np.random.default_rng(1)
    # measured: ||I - G_true L|| = 0.57 (positivity 0.78) and 1.20 (positivity -0.12)
    for seed, scale, stable in ((11, 0.02, True), (11, 0.1, False)):
        rng = np.random.default_rng(seed)
        pert = StateSpaceModel(m.A + scale * rng.standard_normal(m.A.shape) * 0.1,
                               m.B * (1 + scale * rng.standard_normal(m.B.shape)), m.Cn)
        g_true = pert.dense()
        cond = mismatch_condition(g, g_true, "norm_optimal", n_samples=N, r=1e-2)
        assert cond.monotonic is stable, cond
        lmat = np.linalg.solve(g.T @ g + 1e-2 * np.eye(N * NU), g.T)
        e_map = np.eye(N * NY) - g_true @ lmat
        worst_error = np.linalg.svd(e_map)[2][0]  # top right singular vector
        worst = iterate("norm_optimal", m, g_true, worst_error.reshape(N, NY), 1)
        # the solver's first step against the dense SVD: ~1e-12
        assert worst[1] / worst[0] == pytest.approx(cond.error_contraction, rel=1e-8)
        if stable:
            for _ in range(3):
                norms = iterate("norm_optimal", m, g_true, e_rng.standard_normal((N, NY)), 30)
                assert np.all(np.diff(norms) < 0)
        else:
            assert worst[1] > worst[0]


def test_arm_nominal_model_is_monotonic_and_a_payload_breaks_positivity() -> None:
    """On the arm (closed loop, first 100 steps) the nominal model gives positivity 1; a
    2 kg payload the model lacks makes G^T G_true + G_true^T G indefinite (measured
    -2.0): no step size guarantees a monotonic decrease from every error."""
    cfg = builtin_experiment("paper-model-based")
    law = next(x for x in cfg.laws if x.name == "norm_optimal")
    nominal = analyze_model_based_law(cfg, law, max_samples=100)
    assert nominal.mismatch["positivity"] == pytest.approx(1.0, abs=1e-6)
    assert nominal.monotonic
    payload = analyze_model_based_law(cfg, law, plant_parameters={"m_pl": 2.0},
                                      max_samples=100)
    assert payload.mismatch["positivity"] < 0 and not payload.monotonic
    assert "m_pl" in " ".join(payload.assumptions)


def test_predicted_errors_follow_the_experiment() -> None:
    """The linearised iteration on the whole trial: its first error is the measured one
    to first order, it decreases monotonically on the nominal arm and not with a payload
    far beyond the feedback's reach (8 kg: measured divergence in the sweep)."""
    import dataclasses

    from ilc_cosim.analysis.model_based import predicted_errors
    from ilc_cosim.master.experiment import run_experiment

    cfg = builtin_experiment("paper-model-based")
    law = next(x for x in cfg.laws if x.name == "norm_optimal")
    short = dataclasses.replace(
        cfg, plant=dataclasses.replace(cfg.plant, backend="casadi"),
        trial=dataclasses.replace(cfg.trial, duration=1.0, step=0.002), laws=(law,),
        iterations=3)
    nominal = predicted_errors(short, law, 3, compiled=False)
    measured = [np.linalg.norm(t.e) for t in
                run_experiment(short, quiet=True, compiled=False, keep_trials=True).laws[0].trials]
    # first trial: ~0.2 rad off the reference, so the linearisation is good to ~10 %
    assert nominal[0] == pytest.approx(measured[0], rel=0.1)
    assert np.all(np.diff(nominal) < 0) and np.all(np.diff(measured) < 0)
    # the whole paper trial (the sweep's measured boundary lies between 2 and 4 kg)
    light = predicted_errors(cfg, law, 6, plant_parameters={"m_pl": 1.0}, compiled=False)
    heavy = predicted_errors(cfg, law, 6, plant_parameters={"m_pl": 8.0}, compiled=False)
    assert np.all(np.diff(light) < 0)
    assert not np.all(np.diff(heavy) < 0)

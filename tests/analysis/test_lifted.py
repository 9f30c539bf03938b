"""Matrix-free lifted operators against their dense matrices (small 3R trial)."""

from __future__ import annotations

import numpy as np
import pytest

from ilc_cosim.analysis import (
    IlcOperator,
    LinearisedTrajectory,
    gain_matrices,
    largest_singular_value,
    lifted_plant,
    linearise_experiment,
    power_iteration,
)
from ilc_cosim.config import paper_experiment

N = 30


@pytest.fixture(scope="module")
def small() -> LinearisedTrajectory:
    le = linearise_experiment(paper_experiment(), duration=0.5)
    lin = le.lin
    k0 = 200  # a slice away from t = 0: a genuinely time-varying stretch
    return LinearisedTrajectory(lin.A[k0:k0 + N], lin.B[k0:k0 + N], lin.C[k0:k0 + N + 1],
                                lin.x[k0:k0 + N + 1], lin.u[k0:k0 + N], lin.dt)


def test_lifted_plant_markov_parameters(small: LinearisedTrajectory) -> None:
    g = lifted_plant(small)
    dense = g.dense()
    # block (k, s) = C_{k+1} A_k ... A_{s+1} B_s, zero above the diagonal
    k, s = 7, 3
    phi = np.eye(small.A.shape[1])
    for i in range(s + 1, k + 1):
        phi = small.A[i] @ phi
    expect = small.C[k + 1] @ phi @ small.B[s]
    np.testing.assert_allclose(dense[6 * k:6 * k + 6, 3 * s:3 * s + 3], expect, rtol=1e-12)
    assert np.all(dense[:6, 3:] == 0.0)
    rng = np.random.default_rng(1)
    u, y = rng.standard_normal((N, 3)), rng.standard_normal((N, 6))
    np.testing.assert_allclose(g.apply(u).ravel(), dense @ u.ravel(), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(g.apply_adjoint(y).ravel(), dense.T @ y.ravel(), rtol=1e-12,
                               atol=1e-14)


@pytest.mark.parametrize(("current", "previous", "lead"),
                         [(True, False, 0), (False, True, 1), (True, True, 1), (False, True, 0)])
def test_operator_products_and_norms_match_dense(small, current, previous, lead) -> None:
    k = gain_matrices([500.0, 200.0, 50.0], [250.0, 80.0, 15.0], N + 1)
    op = IlcOperator(small, k, current, previous, lead)
    t = op.dense()
    rng = np.random.default_rng(2)
    v = rng.standard_normal((N, 3))
    np.testing.assert_allclose(op.apply(v).ravel(), t @ v.ravel(), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(op.apply_adjoint(v).ravel(), t.T @ v.ravel(), rtol=1e-10,
                               atol=1e-12)
    exact = np.linalg.svd(t, compute_uv=False)[0]
    assert largest_singular_value(op.operator(), tol=1e-8) == pytest.approx(exact, rel=1e-6)
    assert power_iteration(op.operator(), tol=1e-12, maxiter=20000) == pytest.approx(
        exact, rel=1e-6)
    # block lower triangular: the spectrum is the diagonal blocks' spectrum
    nu = 3
    for i in range(N):
        np.testing.assert_allclose(t[i * nu:(i + 1) * nu, i * nu:(i + 1) * nu],
                                   op.diagonal_blocks()[i], atol=1e-9)
        assert np.all(np.abs(t[i * nu:(i + 1) * nu, (i + 1) * nu:]) < 1e-12)

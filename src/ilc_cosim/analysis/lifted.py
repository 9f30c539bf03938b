"""Lifted (trial-domain) descriptions of a sampled LTV plant, dense and matrix-free.

The lifted plant ``G`` maps the inputs held over the steps ``k = 0 .. N-1`` to the
outputs at the samples ``k = 1 .. N`` (the output at ``t_0`` depends on no input)::

    G[k, s] = C_{k+1} A_k ... A_{s+1} B_s   (s <= k, block lower triangular)

Every operator here is a causal LTV system ``x_{k+1} = A_k x_k + B_k u_k``,
``y_k = C_k x_k + D_k u_k`` with ``x_0 = 0`` (:class:`LTVSystem`): its product is one
forward sweep and its adjoint one backward sweep, so a 10 s / 1 ms trial never needs
the 30000 x 30000 matrix. Signals are ``(N, n_signals)`` arrays, flattened row-major
(sample by sample) when handed to ``scipy.sparse.linalg``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from ilc_cosim.analysis.linearise import LinearisedTrajectory
from ilc_cosim.exceptions import ConfigError

__all__ = [
    "LTVSystem",
    "lifted_plant",
    "lifted_dense",
    "largest_singular_value",
    "power_iteration",
]


@dataclass(frozen=True)
class LTVSystem:
    """A causal LTV operator on signals of ``N`` samples, zero initial state.

    Attributes
    ----------
    A : ndarray, shape (N, nx, nx)
    B : ndarray, shape (N, nx, nu)
    C : ndarray, shape (N, ny, nx)
    D : ndarray, shape (N, ny, nu)
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def __post_init__(self) -> None:
        n, nx, _ = self.A.shape
        if (
            self.B.shape[:2] != (n, nx) or self.C.shape[0] != n or self.C.shape[2] != nx
            or self.D.shape != (n, self.C.shape[1], self.B.shape[2])
        ):
            raise ConfigError(
                f"LTVSystem: inconsistent shapes A{self.A.shape} B{self.B.shape} "
                f"C{self.C.shape} D{self.D.shape}"
            )
        # stacked [C; A] and [D; B]: one sweep step is two small products
        object.__setattr__(self, "_ca", np.ascontiguousarray(np.concatenate([self.C, self.A], 1)))
        object.__setattr__(self, "_db", np.ascontiguousarray(np.concatenate([self.D, self.B], 1)))
        object.__setattr__(self, "_act", np.ascontiguousarray(
            np.concatenate([self.B, self.A], 2).transpose(0, 2, 1)))
        object.__setattr__(self, "_dct", np.ascontiguousarray(
            np.concatenate([self.D, self.C], 2).transpose(0, 2, 1)))

    @property
    def n_samples(self) -> int:
        """Number of samples ``N`` of the input and output signals."""
        return self.A.shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        """Shape of the lifted matrix ``(N ny, N nu)``."""
        n = self.n_samples
        return n * self.C.shape[1], n * self.B.shape[2]

    def apply(self, u: np.ndarray) -> np.ndarray:
        """Forward sweep: ``y = G u`` for ``u`` of shape (N, nu); returns (N, ny)."""
        ca_, db, ny = self._ca, self._db, self.C.shape[1]
        u = np.asarray(u, float).reshape(self.n_samples, self.B.shape[2])
        y = np.empty((self.n_samples, ny))
        x = np.zeros(self.A.shape[1])
        for k in range(self.n_samples):
            out = ca_[k] @ x + db[k] @ u[k]
            y[k] = out[:ny]
            x = out[ny:]
        return y

    def apply_adjoint(self, y: np.ndarray) -> np.ndarray:
        """Backward sweep: ``u = G^T y`` for ``y`` of shape (N, ny); returns (N, nu)."""
        act, dct, nu = self._act, self._dct, self.B.shape[2]
        y = np.asarray(y, float).reshape(self.n_samples, self.C.shape[1])
        u = np.empty((self.n_samples, nu))
        lam = np.zeros(self.A.shape[1])
        for k in range(self.n_samples - 1, -1, -1):
            out = act[k] @ lam + dct[k] @ y[k]
            u[k] = out[:nu]
            lam = out[nu:]
        return u

    def dense(self) -> np.ndarray:
        """The lifted block lower-triangular matrix (Markov parameters); small ``N`` only."""
        n, ny, nu = self.n_samples, self.C.shape[1], self.B.shape[2]
        g = np.zeros((n * ny, n * nu))
        for s in range(n):
            g[s * ny:(s + 1) * ny, s * nu:(s + 1) * nu] = self.D[s]
            col = self.B[s]
            for k in range(s + 1, n):
                g[k * ny:(k + 1) * ny, s * nu:(s + 1) * nu] = self.C[k] @ col
                col = self.A[k] @ col
        return g

    def operator(self) -> spla.LinearOperator:
        """``scipy.sparse.linalg.LinearOperator`` with the forward and adjoint sweeps."""
        return spla.LinearOperator(
            self.shape, dtype=float,
            matvec=lambda v: self.apply(v).ravel(),
            rmatvec=lambda v: self.apply_adjoint(v).ravel(),
        )


def lifted_plant(lin: LinearisedTrajectory) -> LTVSystem:
    """The lifted plant ``G``: inputs at steps ``0 .. N-1`` to outputs at samples ``1 .. N``.

    Re-indexed so that output row ``k`` is ``y_{k+1} = C_{k+1}(A_k x_k + B_k u_k)``.
    """
    c_next = lin.C[1:]
    return LTVSystem(
        A=lin.A, B=lin.B, C=np.einsum("kij,kjl->kil", c_next, lin.A),
        D=np.einsum("kij,kjl->kil", c_next, lin.B),
    )


def lifted_dense(lin: LinearisedTrajectory) -> np.ndarray:
    """Dense lifted plant of :func:`lifted_plant` (small trials only)."""
    return lifted_plant(lin).dense()


def power_iteration(
    op: spla.LinearOperator, *, tol: float = 1e-10, maxiter: int = 5000, seed: int = 0
) -> float:
    """Largest singular value of ``op`` by power iteration on ``op^T op``.

    Stops when the relative change of the estimate is below ``tol``. Slow when the top
    singular values cluster; :func:`largest_singular_value` is the default.
    """
    rng = np.random.default_rng(seed)
    v = rng.standard_normal(op.shape[1])
    v /= np.linalg.norm(v)
    sigma = 0.0
    for _ in range(maxiter):
        w = op.matvec(v)
        new = float(np.linalg.norm(w))
        v = op.rmatvec(w)
        nv = np.linalg.norm(v)
        if nv == 0.0:
            return 0.0
        v /= nv
        if abs(new - sigma) <= tol * max(new, np.finfo(float).tiny):
            return new
        sigma = new
    return sigma


def largest_singular_value(
    op: spla.LinearOperator | np.ndarray, *, tol: float = 1e-6, maxiter: int | None = None,
    ncv: int = 40,
) -> float:
    """Largest singular value (the 2-norm) of a matrix or matrix-free operator.

    Dense arrays use LAPACK (``numpy.linalg.norm(., 2)``); operators use ARPACK
    (``scipy.sparse.linalg.svds`` with ``k = 1``) on the forward and adjoint sweeps.
    ``svds`` squares ``tol`` (it solves for the eigenvalues of ``op^T op``), so ``tol`` is
    clipped to ``>= 1e-8``; the top singular values of ILC operators cluster tightly, hence
    the generous Krylov space ``ncv``. Falls back to :func:`power_iteration` if ARPACK fails.
    """
    if isinstance(op, np.ndarray):
        return float(np.linalg.norm(op, 2))
    size = min(op.shape)
    tol = max(float(tol), 1e-8)
    if size <= 2:
        return power_iteration(op, tol=tol, maxiter=maxiter or 5000)
    v0 = np.random.default_rng(0).standard_normal(size)
    try:
        s = spla.svds(op, k=1, tol=tol, maxiter=maxiter, ncv=min(ncv, size - 1),
                      return_singular_vectors=False, v0=v0)
    except (spla.ArpackError, spla.ArpackNoConvergence):
        # e.g. T = c I: every singular value equal, ARPACK finds no shifts
        return power_iteration(op, tol=tol, maxiter=maxiter or 5000)
    return float(s[0])

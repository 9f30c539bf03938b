"""The lifted models of the model-based laws and their O(N) solves.

:class:`StateSpaceModel` is the LTV model ``x_0 = 0``, ``x_{k+1} = A_k x_k + B_k u_k``,
``y_k = Cn_k x_{k+1}`` (``k = 0 .. N-1``): the lifted plant ``G`` from the input changes
held over the steps ``0 .. N-1`` to the learning signal at the samples ``1 .. N``
(the same ``G`` as :func:`ilc_cosim.analysis.lifted.lifted_plant`). It offers

* ``apply`` / ``adjoint``: ``G du`` and ``G^T w``, one forward / backward sweep;
* :class:`RiccatiSolver`: the norm-optimal change
  ``du = argmin ||eps - G du||_W^2 + ||du||_R^2 + ||u + du||_S^2
  = (G^T W G + R + S)^{-1} (G^T W eps - S u)`` by the time-varying Riccati recursion
  of this LQ problem: the gains once per model, O(N nx^3); each solve one backward and
  one forward sweep, O(N nx^2). Exact (a direct method): it equals the dense solve to
  rounding, whatever the conditioning of ``G^T W G + R``.

:class:`DenseModel` is the same interface on a dense lifted matrix (an identified plant).
The sweeps run in C (``master/templates/model_learning.c``) when a compiler is available,
else in numpy (same arithmetic, ~50x slower).
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass, field
from importlib import resources

import numpy as np
import scipy.linalg as sla

from ilc_cosim.exceptions import BuildError, ConfigError

__all__ = ["StateSpaceModel", "DenseModel", "RiccatiSolver", "DenseSolver",
           "estimate_norm", "kernels"]

_P = ctypes.c_void_p
_L = ctypes.c_long


@functools.cache
def kernels() -> ctypes.CDLL | None:
    """The compiled sweeps, or None without a C compiler."""
    from ilc_cosim.master.compiled import compile_c

    source = resources.files("ilc_cosim.master").joinpath(
        "templates", "model_learning.c").read_text()
    try:
        lib = ctypes.CDLL(str(compile_c("model_learning", {"model_learning.c": source},
                                        "model_learning.c")))
    except (BuildError, OSError):
        return None
    for name, n_ptr in (("mb_forward", 5), ("mb_adjoint", 5), ("mb_riccati", 7),
                        ("mb_solve", 9)):
        fn = getattr(lib, name)
        fn.argtypes = [_L] * 4 + [_P] * n_ptr
        fn.restype = ctypes.c_int
    return lib


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


def _c(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=float)


@dataclass(frozen=True)
class StateSpaceModel:
    """LTV model of the learning problem (see the module docstring).

    Attributes
    ----------
    A : ndarray, shape (N, nx, nx)
    B : ndarray, shape (N, nx, nu)
    Cn : ndarray, shape (N, ny, nx)
        Row ``k`` maps ``x_{k+1}`` to the learning signal at sample ``k + 1``.
    native : bool
        Use the C sweeps when available.
    """

    A: np.ndarray
    B: np.ndarray
    Cn: np.ndarray
    native: bool = True
    _lib: object = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        a, b, c = _c(self.A), _c(self.B), _c(self.Cn)
        n, nx, _ = a.shape
        if a.shape != (n, nx, nx) or b.shape[:2] != (n, nx) or c.shape[0] != n \
                or c.shape[2] != nx:
            raise ConfigError(f"StateSpaceModel: inconsistent shapes A{a.shape} B{b.shape} "
                              f"Cn{c.shape}")
        object.__setattr__(self, "A", a)
        object.__setattr__(self, "B", b)
        object.__setattr__(self, "Cn", c)
        object.__setattr__(self, "_lib", kernels() if self.native else None)

    @property
    def dims(self) -> tuple[int, int, int, int]:
        """``(N, nx, nu, ny)``."""
        return self.A.shape[0], self.A.shape[1], self.B.shape[2], self.Cn.shape[1]

    def apply(self, du: np.ndarray) -> np.ndarray:
        """``G du`` for ``du`` of shape (N, nu); returns (N, ny)."""
        n, nx, nu, ny = self.dims
        du = _c(np.reshape(du, (n, nu)))
        y = np.empty((n, ny))
        if self._lib is not None:
            self._lib.mb_forward(n, nx, nu, ny, _ptr(self.A), _ptr(self.B), _ptr(self.Cn),
                                 _ptr(du), _ptr(y))
            return y
        x = np.zeros(nx)
        for k in range(n):
            x = self.A[k] @ x + self.B[k] @ du[k]
            y[k] = self.Cn[k] @ x
        return y

    def adjoint(self, w: np.ndarray) -> np.ndarray:
        """``G^T w`` for ``w`` of shape (N, ny); returns (N, nu)."""
        n, nx, nu, ny = self.dims
        w = _c(np.reshape(w, (n, ny)))
        out = np.empty((n, nu))
        if self._lib is not None:
            self._lib.mb_adjoint(n, nx, nu, ny, _ptr(self.A), _ptr(self.B), _ptr(self.Cn),
                                 _ptr(w), _ptr(out))
            return out
        mu = np.zeros(nx)
        for k in range(n - 1, -1, -1):
            mu = (self.A[k + 1].T @ mu if k < n - 1 else mu) + self.Cn[k].T @ w[k]
            out[k] = self.B[k].T @ mu
        return out

    def dense(self) -> np.ndarray:
        """The lifted matrix ``G`` (N ny, N nu), block lower triangular; small N only."""
        n, _, nu, ny = self.dims
        g = np.zeros((n * ny, n * nu))
        for s in range(n):
            col = self.B[s]
            for k in range(s, n):
                if k > s:
                    col = self.A[k] @ col
                g[k * ny:(k + 1) * ny, s * nu:(s + 1) * nu] = self.Cn[k] @ col
        return g


@dataclass(frozen=True)
class DenseModel:
    """A lifted model given as the dense matrix ``G`` (N ny, N nu) (identified plants)."""

    G: np.ndarray
    n_samples: int

    @property
    def dims(self) -> tuple[int, int, int, int]:
        """``(N, 0, nu, ny)`` (no state)."""
        n = self.n_samples
        return n, 0, self.G.shape[1] // n, self.G.shape[0] // n

    def apply(self, du: np.ndarray) -> np.ndarray:
        """``G du`` (N, nu) -> (N, ny)."""
        n, _, _, ny = self.dims
        return (self.G @ np.ravel(du)).reshape(n, ny)

    def adjoint(self, w: np.ndarray) -> np.ndarray:
        """``G^T w`` (N, ny) -> (N, nu)."""
        n, _, nu, _ = self.dims
        return (self.G.T @ np.ravel(w)).reshape(n, nu)

    def dense(self) -> np.ndarray:
        """``G`` itself."""
        return self.G


def _tile(values: np.ndarray, n: int) -> np.ndarray:
    return np.tile(np.asarray(values, float), n)


class RiccatiSolver:
    """Norm-optimal changes on a :class:`StateSpaceModel` (gains computed once).

    Parameters
    ----------
    model : StateSpaceModel
    w : ndarray, shape (ny,)
        Diagonal of ``W`` (> 0).
    r : ndarray, shape (nu,)
        Diagonal of ``R + S`` (>= 0; ``G^T W G + R`` must be positive definite).
    s : ndarray, shape (nu,) or None
        Diagonal of ``S`` (its linear term ``S u``), if any.

    Raises
    ------
    ConfigError
        If a Riccati step is not positive definite (``R = 0`` and a direction the
        learning signal does not see at the next sample).
    """

    def __init__(self, model: StateSpaceModel, w: np.ndarray, r: np.ndarray,
                 s: np.ndarray | None = None) -> None:
        self.model = model
        n, nx, nu, ny = model.dims
        self.w = _c(np.broadcast_to(w, (ny,)))
        self.r = _c(np.broadcast_to(r, (nu,)))
        self.s = None if s is None else _c(np.broadcast_to(s, (nu,)))
        self.K = np.empty((n, nu, nx))
        self.Hi = np.empty((n, nu, nu))
        lib = model._lib
        if lib is not None:
            status = lib.mb_riccati(n, nx, nu, ny, _ptr(model.A), _ptr(model.B),
                                    _ptr(model.Cn), _ptr(self.w), _ptr(self.r),
                                    _ptr(self.K), _ptr(self.Hi))
            if status == 1:
                raise MemoryError("mb_riccati: out of memory")
            if status:
                self._not_spd(status - 2)
        else:
            self._gains_numpy()

    def _not_spd(self, k: int) -> None:
        raise ConfigError(f"norm-optimal Riccati step {k}: R + B^T P B is not positive "
                          "definite; expected input_weights > 0 (or a learning signal "
                          "that every input moves)")

    def _gains_numpy(self) -> None:
        m = self.model
        n = m.dims[0]
        cw = m.Cn * self.w[None, :, None]
        p = m.Cn[-1].T @ cw[-1]
        for k in range(n - 1, -1, -1):
            a, b = m.A[k], m.B[k]
            pa, pb = p @ a, p @ b
            h = np.diag(self.r) + b.T @ pb
            try:
                hi = np.linalg.inv(sla.cholesky(0.5 * (h + h.T), lower=True))
            except np.linalg.LinAlgError:
                self._not_spd(k)
            hi = hi.T @ hi
            g = b.T @ pa
            self.Hi[k], self.K[k] = hi, hi @ g
            if k:
                p = m.Cn[k - 1].T @ cw[k - 1] + a.T @ pa - g.T @ self.K[k]
                p = 0.5 * (p + p.T)

    def solve(self, eps: np.ndarray, u_base: np.ndarray | None = None) -> np.ndarray:
        """``du = (G^T W G + R + S)^{-1} (G^T W eps - S u_base)``, shape (N, nu)."""
        m = self.model
        n, nx, nu, ny = m.dims
        eps = _c(np.reshape(eps, (n, ny)))
        su = np.zeros((n, nu)) if self.s is None or u_base is None else _c(
            np.reshape(u_base, (n, nu)) * self.s)
        du = np.empty((n, nu))
        if m._lib is not None:
            m._lib.mb_solve(n, nx, nu, ny, _ptr(m.A), _ptr(m.B), _ptr(m.Cn), _ptr(self.w),
                            _ptr(self.K), _ptr(self.Hi), _ptr(eps), _ptr(su), _ptr(du))
            return du
        ff = np.empty((n, nu))
        p = -m.Cn[-1].T @ (self.w * eps[-1])
        for k in range(n - 1, -1, -1):
            h = m.B[k].T @ p + su[k]
            ff[k] = self.Hi[k] @ h
            if k:
                p = -m.Cn[k - 1].T @ (self.w * eps[k - 1]) + m.A[k].T @ p - self.K[k].T @ h
        x = np.zeros(nx)
        for k in range(n):
            du[k] = -self.K[k] @ x - ff[k]
            x = m.A[k] @ x + m.B[k] @ du[k]
        return du


class DenseSolver:
    """Norm-optimal changes on a :class:`DenseModel` (Cholesky factor computed once)."""

    def __init__(self, model: DenseModel, w: np.ndarray, r: np.ndarray,
                 s: np.ndarray | None = None) -> None:
        n, _, nu, ny = model.dims
        self.model = model
        self.w = _tile(np.broadcast_to(w, (ny,)), n)
        self.s = None if s is None else _tile(np.broadcast_to(s, (nu,)), n)
        g = model.G
        m = g.T @ (self.w[:, None] * g) + np.diag(_tile(np.broadcast_to(r, (nu,)), n))
        try:
            self._factor = sla.cho_factor(m)
        except np.linalg.LinAlgError:
            raise ConfigError("norm-optimal: G^T W G + R is not positive definite; "
                              "expected input_weights > 0") from None

    def solve(self, eps: np.ndarray, u_base: np.ndarray | None = None) -> np.ndarray:
        """``du = (G^T W G + R + S)^{-1} (G^T W eps - S u_base)``, shape (N, nu)."""
        n, _, nu, _ = self.model.dims
        rhs = self.model.G.T @ (self.w * np.ravel(eps))
        if self.s is not None and u_base is not None:
            rhs = rhs - self.s * np.ravel(u_base)
        return sla.cho_solve(self._factor, rhs).reshape(n, nu)


def estimate_norm(model: StateSpaceModel | DenseModel, w: np.ndarray, *, iterations: int = 60,
                  tol: float = 1e-4, seed: int = 0, start: np.ndarray | None = None
                  ) -> tuple[float, np.ndarray]:
    """``||W^(1/2) G||_2`` by power iteration on ``G^T W G`` (a lower estimate that
    converges from below), and the last iterate (to warm-start the next estimate)."""
    n, _, nu, ny = model.dims
    w = np.broadcast_to(np.asarray(w, float), (ny,))
    v = np.random.default_rng(seed).standard_normal((n, nu)) if start is None else start
    v = v / np.linalg.norm(v)
    sigma = 0.0
    for _ in range(iterations):
        gv = model.apply(v)
        new = float(np.sqrt(np.sum(w * gv * gv)))
        v = model.adjoint(w * gv)
        nv = np.linalg.norm(v)
        if nv == 0.0:
            return 0.0, v
        v = v / nv
        if abs(new - sigma) <= tol * new:
            return new, v
        sigma = new
    return sigma, v

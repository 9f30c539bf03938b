"""The whole learning law as one linear map on the stored input: ``f_{j+1} = T f_j + c``.

Every law the master runs (:class:`~ilc_cosim.learning.LearningLaw`, all modes) is, on the
plant linearised along a trajectory (``x_{k+1} = A_k x_k + B_k u_k``, learning signal
``z_k = [e_k; de_k] = z_d - C_k x_k`` at the samples ``k = 0 .. N``), the affine iteration
of the stored input ``f`` (all ``N + 1`` samples)::

    u_j      = f_j + Kc z_j                                    (applied in trial j)
    f_{j+1}  = Q( (1 - phi) s_j + S_lead Kl z_j ),   s_j = u_j (stored applied input)
                                                        or f_j (mode parallel)

with ``Kc`` the in-trial incremental gains (``current``/``both``: the law's; ``parallel``:
the fixed feedback; ``previous``: none), ``Kl`` the learning gains (``previous``, ``both``,
``parallel``), ``S_lead`` the shift ``(S w)_k = w_{min(k + lead, N)}`` (the master repeats
the last sample), ``phi`` the forgetting factor and ``Q`` the Q-filter as the linear
operator it is (:class:`~ilc_cosim.analysis.qfilter_operator.QFilterOperator`). The input
at ``t_N`` is never applied but is stored and filtered, so it is part of ``f``.

Then ``Delta f_{j+1} = T Delta f_j`` with

    T = Q ( (1 - phi) Sigma - S_lead Kl Ghat P ),   P = (I + Kc Ghat)^{-1},
    Sigma = P (stored applied input) or I (parallel),

``Ghat`` the lifted plant on all samples (``z_0`` depends on no input; ``u_N`` acts on
nothing). ``P`` and ``Ghat P`` come out of one closed-loop forward sweep, so applying
``T`` costs one sweep and the filter; ``T^T`` one backward sweep. Signals may carry a
trailing batch axis (``(N + 1, nu, m)``): a sweep over ``m`` columns costs little more
than over one, which the block iterations of :mod:`ilc_cosim.analysis.growth` use.
"""

from __future__ import annotations

import ctypes
import functools
from dataclasses import dataclass, field
from importlib import resources

import numpy as np
import scipy.sparse.linalg as spla

from ilc_cosim.analysis.linearise import LinearisedTrajectory
from ilc_cosim.analysis.qfilter_operator import QFilterOperator
from ilc_cosim.exceptions import BuildError, ConfigError

__all__ = ["LearningMap"]

_P = ctypes.c_void_p
_L = ctypes.c_long


@functools.cache
def _kernels() -> ctypes.CDLL | None:
    """The compiled sweeps (``templates/learning_sweep.c``), or None without a compiler."""
    from ilc_cosim.master.compiled import compile_c

    source = resources.files("ilc_cosim.analysis").joinpath(
        "templates", "learning_sweep.c").read_text()
    try:
        lib = ctypes.CDLL(str(compile_c("learning_sweep", {"learning_sweep.c": source},
                                        "learning_sweep.c")))
    except (BuildError, OSError):
        return None
    lib.lm_forward.argtypes = [_L, _L, _L, _L, _P, _P, _P, _P, _P]
    lib.lm_adjoint.argtypes = [_L, _L, _L, _L, _P, _P, _P, _P, _P, _P]
    lib.lm_forward.restype = lib.lm_adjoint.restype = ctypes.c_int
    return lib


@dataclass(frozen=True)
class LearningMap:
    """The trial-to-trial map ``T`` of the stored input (see the module docstring).

    Parameters
    ----------
    lin : LinearisedTrajectory
        ``C`` holds the rows of ``z`` (positions, then rates for a D-term).
    kc, kl : ndarray, shape (N + 1, nu, nz)
        In-trial and learning incremental gains per sample (zeros where absent).
    lead : int
        Samples of lead of the learning term (>= 0).
    store_applied : bool
        The next stored input starts from the applied input (``True``) or from the stored
        feed-forward (mode ``parallel``).
    forgetting : float
        ``phi`` in ``[0, 1)``.
    q : QFilterOperator or None
        The Q-filter on ``N + 1`` samples.
    """

    lin: LinearisedTrajectory
    kc: np.ndarray
    kl: np.ndarray
    lead: int = 0
    store_applied: bool = True
    forgetting: float = 0.0
    q: QFilterOperator | None = None
    _m: np.ndarray = field(init=False, repr=False)
    _ab: np.ndarray = field(init=False, repr=False)
    _a: np.ndarray = field(init=False, repr=False)
    _b: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        lin = self.lin
        n, nx, nu = lin.B.shape
        nz = lin.C.shape[1]
        for name in ("kc", "kl"):
            if getattr(self, name).shape != (n + 1, nu, nz):
                raise ConfigError(f"LearningMap: {name} expected shape {(n + 1, nu, nz)}, "
                                  f"got {getattr(self, name).shape}")
        if self.q is not None and self.q.n_samples != n + 1:
            raise ConfigError(f"LearningMap: the Q-filter acts on {self.q.n_samples} samples, "
                              f"expected {n + 1}")
        if not 0 <= int(self.lead):
            raise ConfigError(f"LearningMap: lead expected >= 0, got {self.lead}")
        # per sample: [Kc C; Kl C] (2 nu, nx) and, per step, [A B] (nx, nx + nu)
        m = np.concatenate([np.einsum("kij,kjl->kil", self.kc, lin.C),
                            np.einsum("kij,kjl->kil", self.kl, lin.C)], axis=1)
        object.__setattr__(self, "_m", np.ascontiguousarray(m))
        object.__setattr__(self, "_ab", np.ascontiguousarray(np.concatenate([lin.A, lin.B], 2)))
        object.__setattr__(self, "_a", np.ascontiguousarray(lin.A, dtype=float))
        object.__setattr__(self, "_b", np.ascontiguousarray(lin.B, dtype=float))

    @property
    def n_samples(self) -> int:
        """Samples ``N + 1`` of the stored input."""
        return self.lin.n_steps + 1

    @property
    def nu(self) -> int:
        """Inputs per sample."""
        return self.lin.B.shape[2]

    @property
    def active_samples(self) -> int:
        """Samples the figures of ``T`` are computed on: ``N + 1`` with a Q-filter; ``N``
        without, because the stored input at ``t_N`` is then a decoupled neutral mode (it
        is never applied and nothing else depends on it: ``T e_N = (1 - phi) e_N``), which
        would pin ``rho`` and every ``||T^k||`` at ``>= 1 - phi`` without saying anything
        about learning."""
        return self.n_samples if self.q is not None else self.n_samples - 1

    @property
    def size(self) -> int:
        """Dimension ``active_samples * nu`` of the map the figures use."""
        return self.active_samples * self.nu

    def apply_active(self, f: np.ndarray) -> np.ndarray:
        """``T`` restricted to the active samples (``f``: ``(active_samples, nu[, m])``)."""
        return self._restricted(f, self.apply)

    def apply_adjoint_active(self, y: np.ndarray) -> np.ndarray:
        """``T^T`` restricted to the active samples."""
        return self._restricted(y, self.apply_adjoint)

    def _restricted(self, f: np.ndarray, fun) -> np.ndarray:
        f = np.asarray(f, float)
        if self.active_samples == self.n_samples:
            return fun(f)
        full = np.zeros((self.n_samples,) + f.shape[1:])
        full[:-1] = f
        return fun(full)[:-1]

    # -- the closed-loop sweep ---------------------------------------------------------
    def _sweep(self, f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Applied input ``v = P f`` and learning term ``l = Kl z = -Kl Ghat P f``."""
        n, nu = self.lin.n_steps, self.nu
        nx = self.lin.A.shape[1]
        cols = f.shape[2]
        v = np.empty_like(f)
        lterm = np.empty_like(f)
        lib = _kernels()
        if lib is not None:
            f = np.ascontiguousarray(f)
            if lib.lm_forward(n, nx, nu, cols, self._m.ctypes.data, self._ab.ctypes.data,
                              f.ctypes.data, v.ctypes.data, lterm.ctypes.data):
                raise MemoryError("LearningMap: out of memory in the forward sweep")
            return v, lterm
        x = np.zeros((nx, cols))
        m, ab = self._m, self._ab
        xv = np.empty((nx + nu, cols))
        for k in range(n + 1):
            mk = m[k] @ x
            np.subtract(f[k], mk[:nu], out=v[k])
            np.negative(mk[nu:], out=lterm[k])
            if k < n:
                xv[:nx] = x
                xv[nx:] = v[k]
                x = ab[k] @ xv
        return v, lterm

    def _sweep_adjoint(self, vt: np.ndarray, lt: np.ndarray) -> np.ndarray:  # noqa: C901
        """``P^T vt - P^T Ghat^T Kl^T lt`` (the transpose of :meth:`_sweep`)."""
        n, nu = self.lin.n_steps, self.nu
        m, a, b = self._m, self.lin.A, self.lin.B
        ft = np.empty_like(vt)
        lib = _kernels()
        if lib is not None:
            vt, lt = np.ascontiguousarray(vt), np.ascontiguousarray(lt)
            a, b = self._a, self._b
            if lib.lm_adjoint(n, a.shape[1], nu, vt.shape[2], m.ctypes.data, a.ctypes.data,
                              b.ctypes.data, vt.ctypes.data, lt.ctypes.data, ft.ctypes.data):
                raise MemoryError("LearningMap: out of memory in the adjoint sweep")
            return ft
        ft[n] = vt[n]
        lam = -(m[n][:nu].T @ vt[n]) - m[n][nu:].T @ lt[n]
        for k in range(n - 1, -1, -1):
            g = vt[k] + b[k].T @ lam
            ft[k] = g
            lam = a[k].T @ lam - m[k][:nu].T @ g - m[k][nu:].T @ lt[k]
        return ft

    def _shift(self, w: np.ndarray) -> np.ndarray:
        lead = min(int(self.lead), self.n_samples - 1)
        if lead == 0:
            return w
        return np.concatenate([w[lead:], np.repeat(w[-1:], lead, axis=0)])

    def _shift_adjoint(self, w: np.ndarray) -> np.ndarray:
        lead = min(int(self.lead), self.n_samples - 1)
        if lead == 0:
            return w
        out = np.zeros_like(w)
        out[lead:] = w[:-lead]
        out[-1] += w[-lead:].sum(axis=0)
        return out

    # -- T and T^T ---------------------------------------------------------------------
    def _as_batch(self, f: np.ndarray) -> tuple[np.ndarray, bool]:
        f = np.asarray(f, float)
        single = f.ndim < 3
        f = f.reshape(self.n_samples, self.nu, -1)
        return f, single

    def apply(self, f: np.ndarray) -> np.ndarray:
        """``T f`` for ``f`` of shape ``(N + 1, nu)`` or ``(N + 1, nu, m)``."""
        fb, single = self._as_batch(f)
        v, lterm = self._sweep(fb)
        keep = 1.0 - self.forgetting
        w = keep * (v if self.store_applied else fb) + self._shift(lterm)
        if self.q is not None:
            w = self.q.apply(w)
        return w[:, :, 0] if single else w

    def apply_adjoint(self, y: np.ndarray) -> np.ndarray:
        """``T^T y`` (one backward sweep)."""
        yb, single = self._as_batch(y)
        wt = self.q.apply_adjoint(yb) if self.q is not None else yb
        keep = 1.0 - self.forgetting
        lt = self._shift_adjoint(wt)
        if self.store_applied:
            ft = self._sweep_adjoint(keep * wt, lt)
        else:
            ft = keep * wt + self._sweep_adjoint(np.zeros_like(wt), lt)
        return ft[:, :, 0] if single else ft

    def operator(self) -> spla.LinearOperator:
        """``T`` on the active samples as a ``LinearOperator`` (flattened vectors)."""
        shape = (self.active_samples, self.nu)
        return spla.LinearOperator(
            (self.size, self.size), dtype=float,
            matvec=lambda x: self.apply_active(np.reshape(x, shape)).ravel(),
            rmatvec=lambda x: self.apply_adjoint_active(np.reshape(x, shape)).ravel(),
        )

    def dense(self, *, active: bool = False) -> np.ndarray:
        """``T`` as a dense matrix on all ``N + 1`` samples, or on the active ones (short
        trials only)."""
        rows = self.active_samples if active else self.n_samples
        size = rows * self.nu
        eye = np.eye(size).reshape(rows, self.nu, size)
        fun = self.apply_active if active else self.apply
        return fun(eye).reshape(size, size)

    def block_triangular(self) -> bool:
        """Whether ``T`` is block lower triangular (no Q-filter, lead <= 1), so that its
        eigenvalues are those of its diagonal blocks."""
        return self.q is None and int(self.lead) <= 1

    def diagonal_blocks(self) -> np.ndarray:
        """Diagonal blocks ``T_kk`` (shape (N + 1, nu, nu)); exact only when
        :meth:`block_triangular`."""
        n, nu = self.lin.n_steps, self.nu
        keep = 1.0 - self.forgetting
        eye = np.broadcast_to(np.eye(nu), (n + 1, nu, nu))
        blocks = keep * eye.copy()  # P has identity diagonal blocks (u_k acts on z_{k+1})
        if int(self.lead) == 1:
            # S Kl Ghat P: (Kl z)_{k+1} picks -Kl_{k+1} C_{k+1} B_k u_k
            klcb = np.einsum("kij,kjl->kil", self._m[1:, nu:], self.lin.B)
            blocks[:n] -= klcb
        return blocks

    def spectral_radius(self) -> float:
        """``rho(T)`` on the active samples from the diagonal blocks; requires
        :meth:`block_triangular`."""
        if not self.block_triangular():
            raise ConfigError("LearningMap.spectral_radius: T is not block triangular "
                              "(a Q-filter or a lead > 1); use an iterative estimate")
        blocks = self.diagonal_blocks()[: self.active_samples]
        return float(np.max(np.abs(np.linalg.eigvals(blocks))))

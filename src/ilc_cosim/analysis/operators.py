"""Trial-to-trial error-propagation operators of PD-type ILC on a linearised plant.

Derivation (sampled-data convention of :mod:`ilc_cosim.master.trial`). Linearise the sampled
plant ``x_{k+1} = A_k x_k + B_k u_k``; the learning signal is ``z_k = [e_k; de_k] =
rd_k - C_k x_k`` (``C`` = position rows then velocity rows; positions only for a P-type law
without velocity outputs) and the law's incremental gain is ``K_k = [Kp_k, Kd_k]``.
Trial ``j`` applies ``u_j = f_j + [current] K z_j``; the next stored input is
``f_{j+1} = u_j + [previous] (K z_j)(k + lead)``. ``G`` (:func:`lifted_plant`) maps the
inputs at steps ``0 .. N-1`` to ``z`` at samples ``1 .. N``, and ``z_j = z_d - G u_j``.

* ``z_0`` depends on no input: it is a **fixed point** of the iteration (the same every
  trial) and is excluded; the operators act on ``z_1 .. z_N``. A non-zero ``z_0`` adds the
  constant forcing ``-G K_0 z_0`` every trial in the current mode (and with lead 0), the
  initial-condition drift that ``InitialConditionWarning`` describes.
* The input computed at ``t_N`` is never applied, so ``z_N`` feeds no input.

With ``Kc`` (``u_k = K_k z_k``, current) and ``Kl`` (``u_k = K_{k+lead} z_{k+lead}``)
the applied input obeys ``(I + Kc G) u_{j+1} = (I - Kl G) u_j + (Kc + Kl) z_d``, so

    u_{j+1} - u_j = T (u_j - u_{j-1}),   T = (I + Kc G)^{-1} (I - Kl G)
    z_{j+1} - z_j = -G (u_{j+1} - u_j),   e.g. z_{j+1} = (I + G Kc)^{-1} (I - G Kl) z_j

``T`` acts on the learnable inputs ``u_0 .. u_{N-1}``: it is the error-propagation
operator restricted to what learning can change (the error operator ``(I + G Kc)^{-1}
(I - G Kl)`` on ``z`` has the same eigenvalues on ``range(G)`` and an eigenvalue 1 on
error components no input reaches, e.g. ``de`` inconsistent with ``e``). For a SISO LTI
plant ``T`` and the position-error operator ``G T G^{-1}`` are equal (lower-triangular
Toeplitz matrices commute), so ``||T||_2 <= sup |S(e^{jw})|``.

``T`` is block lower triangular: its diagonal blocks are ``I`` (current mode, lead 0)
and ``I - K_{k+1} C_{k+1} B_k`` (previous/both with lead 1), and its eigenvalues are
exactly those of the blocks. Both factors are causal LTV systems: the closed loop
``(I + Kc G)^{-1}`` has ``x_{k+1} = (A_k - B_k K_k C_k) x_k + B_k r_k``,
``u_k = r_k - K_k C_k x_k``; each product is one forward sweep, each adjoint one backward
sweep.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse.linalg as spla

from ilc_cosim.analysis.lifted import LTVSystem, lifted_plant
from ilc_cosim.analysis.linearise import LinearisedTrajectory
from ilc_cosim.exceptions import ConfigError

__all__ = ["IlcOperator", "gain_matrices"]


def gain_matrices(kp: np.ndarray, kd: np.ndarray | None, n_samples: int) -> np.ndarray:
    """Per-sample gain matrices ``K_k = [diag(kp_k), diag(kd_k)]``, shape (n_samples, n, nz).

    ``kp``, ``kd`` are per-signal gains, shape (n,) (constant) or (n_samples, n). With
    ``kd=None`` the gain acts on positions only (``nz = n``).
    """
    kp = np.broadcast_to(np.asarray(kp, float), (n_samples, np.shape(kp)[-1]))
    n = kp.shape[1]
    blocks = [kp]
    if kd is not None:
        blocks.append(np.broadcast_to(np.asarray(kd, float), (n_samples, n)))
    eye = np.eye(n)
    return np.concatenate([b[:, :, None] * eye[None] for b in blocks], axis=2)


@dataclass(frozen=True)
class IlcOperator:
    """The trial-to-trial operator ``T`` of one law on one linearised trial.

    Parameters
    ----------
    lin : LinearisedTrajectory
        ``C`` holds the rows of ``z`` (positions, then velocities if the law has a D-term).
    K : ndarray, shape (N + 1, n, nz)
        Incremental gains at the samples ``0 .. N`` (:func:`gain_matrices`).
    current, previous : bool
        Whether the PD term acts in the trial and between trials.
    lead : int
        Lead of the between-trial term (0 or 1).
    """

    lin: LinearisedTrajectory
    K: np.ndarray
    current: bool
    previous: bool
    lead: int = 1

    def __post_init__(self) -> None:
        n = self.lin.n_steps
        nz, nu = self.lin.C.shape[1], self.lin.B.shape[2]
        if self.K.shape != (n + 1, nu, nz):
            raise ConfigError(
                f"IlcOperator: expected gains of shape {(n + 1, nu, nz)}, got {self.K.shape}"
            )
        if self.lead not in (0, 1):
            raise ConfigError(f"IlcOperator: lead expected 0 or 1, got {self.lead!r}")
        factors = []
        if self.previous:
            factors.append(self._learning_factor())
        if self.current:
            factors.append(self._closed_loop())
        object.__setattr__(self, "_factors", tuple(factors))

    @property
    def n_steps(self) -> int:
        """Steps ``N`` of the learnable input ``u_0 .. u_{N-1}``."""
        return self.lin.n_steps

    @property
    def nu(self) -> int:
        """Inputs per sample."""
        return self.lin.B.shape[2]

    def _closed_loop(self) -> LTVSystem:
        """``(I + Kc G)^{-1}``: one trial's closed loop from stored to applied input."""
        lin, n = self.lin, self.n_steps
        kc = np.einsum("kij,kjl->kil", self.K[:n], lin.C[:n])
        return LTVSystem(
            A=lin.A - np.einsum("kij,kjl->kil", lin.B, kc), B=lin.B, C=-kc,
            D=np.ascontiguousarray(np.broadcast_to(np.eye(self.nu), (n, self.nu, self.nu))),
        )

    def _learning_factor(self) -> LTVSystem:
        """``I - Kl G``: the between-trial update of the stored input."""
        lin, n = self.lin, self.n_steps
        eye = np.broadcast_to(np.eye(self.nu), (n, self.nu, self.nu))
        if self.lead == 1:
            kc = np.einsum("kij,kjl->kil", self.K[1:], lin.C[1:])
            c = np.einsum("kij,kjl->kil", kc, lin.A)
            d = eye - np.einsum("kij,kjl->kil", kc, lin.B)
        else:
            c = np.einsum("kij,kjl->kil", self.K[:n], lin.C[:n])
            d = eye
        return LTVSystem(A=lin.A, B=lin.B, C=-c, D=np.ascontiguousarray(d))

    # -- the operator ----------------------------------------------------------------
    def apply(self, u: np.ndarray) -> np.ndarray:
        """``T u`` for ``u`` of shape (N, nu) (steps 0 .. N-1)."""
        w = np.asarray(u, float).reshape(self.n_steps, self.nu)
        for f in self._factors:
            w = f.apply(w)
        return w

    def apply_adjoint(self, u: np.ndarray) -> np.ndarray:
        """``T^T u`` (backward sweeps)."""
        w = np.asarray(u, float).reshape(self.n_steps, self.nu)
        for f in reversed(self._factors):
            w = f.apply_adjoint(w)
        return w

    def operator(self) -> spla.LinearOperator:
        """``T`` as a ``scipy.sparse.linalg.LinearOperator`` (flattened sample by sample)."""
        size = self.n_steps * self.nu
        return spla.LinearOperator(
            (size, size), dtype=float,
            matvec=lambda v: self.apply(v).ravel(),
            rmatvec=lambda v: self.apply_adjoint(v).ravel(),
        )

    def dense(self) -> np.ndarray:
        """``T`` as a dense matrix, built from the Markov parameters (small trials only)."""
        t = np.eye(self.n_steps * self.nu)
        for f in self._factors:
            t = f.dense() @ t
        return t

    def error_map(self) -> LTVSystem:
        """The lifted plant ``G`` (inputs at steps 0 .. N-1 to ``z`` at samples 1 .. N)."""
        return lifted_plant(self.lin)

    def diagonal_blocks(self) -> np.ndarray:
        """Diagonal blocks of ``T`` (shape (N, nu, nu)); their eigenvalues are ``T``'s."""
        blocks = np.broadcast_to(np.eye(self.nu), (self.n_steps, self.nu, self.nu)).copy()
        for f in self._factors:
            blocks = np.einsum("kij,kjl->kil", f.D, blocks)
        return blocks

    def block_radii(self) -> np.ndarray:
        """Spectral radius of each diagonal block of ``T`` over time, shape (N,)."""
        return np.max(np.abs(np.linalg.eigvals(self.diagonal_blocks())), axis=1)

    def spectral_radius(self) -> float:
        """``rho(T)``: the largest block radius (exact for a block-triangular ``T``)."""
        return float(np.max(self.block_radii()))

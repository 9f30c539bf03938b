"""Dense trial-to-trial operators from a lifted plant ``G`` (identified, not modelled).

The dense counterpart of :class:`~ilc_cosim.analysis.operators.IlcOperator` (same
derivation, same sampled-data convention) for a ``G`` known only as a matrix, e.g. from
:func:`~ilc_cosim.analysis.fmu_linearise.identify_lifted_plant`.
"""

from __future__ import annotations

import numpy as np

from ilc_cosim.exceptions import ConfigError

__all__ = ["dense_trial_operator", "finite_difference_rates"]


def _shift(g: np.ndarray, nz: int) -> np.ndarray:
    """Row block ``k`` becomes row block ``k-1`` of ``g`` (block 0: zero): ``z`` at ``t_k``."""
    out = np.zeros_like(g)
    out[nz:] = g[:-nz]
    return out


def _block_gain(k: np.ndarray, g: np.ndarray) -> np.ndarray:
    """``blockdiag(K_0 .. K_{N-1}) @ g`` for ``k`` of shape (N, nu, nz)."""
    n, nu, nz = k.shape
    return np.einsum("kij,kjc->kic", k, g.reshape(n, nz, -1)).reshape(n * nu, -1)


def _lead_gain(k: np.ndarray, g: np.ndarray, lead: int) -> np.ndarray:
    """``u_k`` <- ``K_s z_s`` with ``s = min(k + lead, N)`` (``z_s``: row block ``s - 1``
    of ``g``), for any ``lead >= 1``."""
    n, nu, nz = k.shape[0] - 1, k.shape[1], k.shape[2]
    s = np.minimum(np.arange(n) + lead, n)
    rows = g.reshape(n, nz, -1)[s - 1]
    return np.einsum("kij,kjc->kic", k[s], rows).reshape(n * nu, -1)


def finite_difference_rates(g_pos: np.ndarray, n: int, dt: float) -> np.ndarray:
    """``G`` of ``z = [e; de]`` when ``de`` is the master's backward difference.

    ``de_k = (e_k - e_{k-1}) / dt`` (``e_0`` depends on no input), so the rate rows are
    ``(G_k - G_{k-1}) / dt``; the result interleaves positions and rates per sample.
    """
    steps = g_pos.shape[0] // n
    rate = (g_pos - _shift(g_pos, n)) / dt
    return np.concatenate([g_pos.reshape(steps, n, -1), rate.reshape(steps, n, -1)],
                          axis=1).reshape(2 * steps * n, -1)


def dense_trial_operator(
    g: np.ndarray, K: np.ndarray, *, current: bool, previous: bool, lead: int = 1
) -> np.ndarray:
    """Dense ``T = (I + Kc G)^{-1} (I - Kl G)`` from a lifted plant (operators.py).

    Parameters
    ----------
    g : ndarray, shape (N nz, N nu)
        Lifted map from ``u_0 .. u_{N-1}`` to ``z`` at samples ``1 .. N``.
    K : ndarray, shape (N + 1, nu, nz)
        Incremental gains at the samples ``0 .. N`` (:func:`gain_matrices`).
    current, previous : bool
    lead : int
        Samples of lead (>= 0) of the previous-trial error: ``u_k`` learns from ``z`` at
        sample ``min(k + lead, N)`` (the master repeats the last sample at the tail).
    """
    n, nu, nz = K.shape[0] - 1, K.shape[1], K.shape[2]
    if g.shape != (n * nz, n * nu):
        raise ConfigError(f"dense_trial_operator: expected G of shape {(n * nz, n * nu)}, "
                          f"got {g.shape}")
    if isinstance(lead, bool) or not isinstance(lead, int) or lead < 0:
        raise ConfigError(f"dense_trial_operator: lead expected an integer >= 0, got {lead!r}")
    eye = np.eye(n * nu)
    # z at t_k (k = 0..N-1) as a function of u: the shifted G (z_0 is a fixed point)
    kg_now = _block_gain(K[:n], _shift(g, nz))
    t = eye.copy()
    if previous:
        t = t - (_block_gain(K[1:], g) if lead == 1 else kg_now if lead == 0
                 else _lead_gain(K, g, lead))
    if current:
        t = np.linalg.solve(eye + kg_now, t)
    return t

"""Fast identification of an FMU's lifted plant: batched impulse responses, and the error
estimate every identification is checked with.

**Batched impulse responses.** About a constant operating input ``u0``, a plant that is
linear and time-invariant (LTI) there has a block-Toeplitz lifted plant
``G[k, s] = H_{k-s}`` (Markov parameters). One pair of simulations per input channel
``j`` with a pulse ``+-eps_j`` on ``u_0`` gives ``H_0 .. H_{N-1}`` of that channel by
central difference; every shifted pulse response follows by linear superposition
(``G[k, s] = H_{k-s}``). Cost: ``2 nu + 1`` trials of ``N`` steps, against ``~ nu N^2``
steps for get/set-state sweeps and ``~ 2 nu N^2`` for one trial per pulse.

**Error estimate.** Whatever the method, one extra random input ``du`` (uniform in
``+-eps``, every sample and channel) is applied as ``u0 +- du``; the measured central
difference ``dy = (y(u0 + du) - y(u0 - du)) / 2`` is compared with ``G du``:
``relative_error = ||dy - G du|| / ||dy||`` (2-norms over the whole trial). It measures
what the linear lifted plant misses at the pulse scale: time variance (a moving nominal
trajectory of a nonlinear plant) for the batched method, and nonlinearity and rounding for
all methods.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from ilc_cosim.exceptions import IdentificationWarning

__all__ = ["batched_lifted_plant", "identification_error", "warn_if_near_zero"]


def simulate(plant: Any, u: np.ndarray, dt: float, rows: np.ndarray) -> np.ndarray:
    """Outputs ``rows`` at samples ``1 .. N`` of a trial from reset with input ``u``."""
    plant.reset()
    buf = np.zeros(len(plant.output_names))
    out = np.empty((u.shape[0], rows.size))
    for k in range(u.shape[0]):
        plant.step(u[k], dt)
        plant.read(buf)
        out[k] = buf[rows]
    return out


def batched_lifted_plant(plant: Any, u: np.ndarray, dt: float, rows: np.ndarray,
                         h: np.ndarray) -> tuple[np.ndarray, int]:
    """``G`` from one central-difference pulse pair per channel (LTI about ``u``).

    Returns
    -------
    G : ndarray, shape (N ny, N nu)
    trials : int
        Trials simulated.
    """
    n, nu = u.shape
    ny = rows.size
    g = np.zeros((n * ny, n * nu))
    for j in range(nu):
        pair = []
        for sign in (1.0, -1.0):
            up = u.copy()
            up[0, j] += sign * h[j]
            pair.append(simulate(plant, up, dt, rows))
        markov = ((pair[0] - pair[1]) / (2.0 * h[j])).ravel()  # H_0 .. H_{N-1}, column j
        for s in range(n):
            g[s * ny:, s * nu + j] = markov[:(n - s) * ny]
    return g, 2 * nu


def identification_error(plant: Any, g: np.ndarray, u: np.ndarray, dt: float,
                         rows: np.ndarray, h: np.ndarray, seed: int = 0) -> float:
    """Relative error of ``G`` against one random input (see the module notes)."""
    rng = np.random.default_rng(seed)
    du = rng.uniform(-1.0, 1.0, size=u.shape) * h
    dy = 0.5 * (simulate(plant, u + du, dt, rows) - simulate(plant, u - du, dt, rows))
    pred = (g @ du.ravel()).reshape(dy.shape)
    norm = float(np.linalg.norm(dy))
    if norm == 0.0:
        return 0.0 if not np.any(pred) else float("inf")
    return float(np.linalg.norm(dy - pred) / norm)


def warn_if_near_zero(g: np.ndarray, nu: int, ny: int, h: np.ndarray,
                      input_names: tuple[str, ...], output_scale: float,
                      source: str) -> list[str]:
    """Warn (:class:`IdentificationWarning`) about inputs with (near) no effect.

    An input channel counts as without effect when its largest output response to the
    pulse, ``eps max|G|``, is at most ``1e-9 (1 + max|y|)``: below what the FMU's
    arithmetic resolves. Returns the names warned about.
    """
    n = g.shape[1] // nu if nu else 0
    blocks = g.reshape(g.shape[0], n, nu) if nu else g
    dead = []
    for j in range(nu):
        peak = float(np.max(np.abs(blocks[:, :, j]), initial=0.0)) * float(h[j])
        if peak <= 1e-9 * (1.0 + output_scale):
            dead.append(input_names[j] if j < len(input_names) else str(j))
    if dead:
        warnings.warn(
            f"{source}: the identified plant is (near) zero for input(s) {', '.join(dead)}: "
            "a pulse on them changes no mapped output (check the input mapping, its scale "
            "and whether the FMU uses the input)",
            IdentificationWarning, stacklevel=3,
        )
    return dead

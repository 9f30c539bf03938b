"""Identification of the lifted plant of any plant (an FMU without a symbolic model) by
central differences: ``method="state"`` (get/set FMU state: continuations from the saved
state at every sample) or ``method="pulse"`` (whole trials from reset with a pulse).

It lives in the plants stage because the model-based learning laws (run by the master)
identify their model before the first trial; :mod:`ilc_cosim.analysis.fmu_linearise`
re-exports it.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from ilc_cosim.exceptions import ConfigError, FmuError

__all__ = ["supports_state", "identify_lifted_plant", "as_input_array"]

_METHODS = ("auto", "state", "pulse")


def supports_state(plant: Any) -> bool:
    """Whether ``plant`` can snapshot and restore its state (``get_state``/``set_state``)."""
    if not (hasattr(plant, "get_state") and hasattr(plant, "set_state")):
        return False
    require = getattr(plant, "_require", None)
    if require is None:
        return True
    try:
        require("canGetAndSetFMUstate", "canGetAndSetFMUState", "getting the FMU state")
    except FmuError:
        return False
    return True


def _rows(plant: Any, outputs: Sequence[str | int] | None) -> np.ndarray:
    names = list(plant.output_names)
    if outputs is None:
        return np.arange(len(names))
    rows = []
    for o in outputs:
        if isinstance(o, str):
            if o not in names:
                raise ConfigError(f"identify_lifted_plant: expected one of the plant outputs "
                                  f"{tuple(names)}, got {o!r}")
            rows.append(names.index(o))
        else:
            rows.append(int(o))
    return np.asarray(rows, int)


def as_input_array(plant: Any, u_nominal: np.ndarray) -> np.ndarray:
    """``u_nominal`` as an ``(N, nu)`` float array for ``plant``; ConfigError otherwise."""
    u = np.atleast_2d(np.asarray(u_nominal, float))
    nu = len(plant.input_names)
    if u.ndim != 2 or u.shape[1] != nu or u.shape[0] < 1:
        raise ConfigError(f"expected u_nominal of shape (N, {nu}), got {np.shape(u_nominal)}")
    return u


def _default_eps(u: np.ndarray, eps: float | Sequence[float] | None) -> np.ndarray:
    if eps is None:
        # the perturbed trajectory must stay in the linear range (relative 1e-3 of the
        # input scale) while its output change stays far above the rounding of y
        return 1e-3 * np.maximum(1.0, np.max(np.abs(u), axis=0))
    out = np.broadcast_to(np.asarray(eps, float), (u.shape[1],)).copy()
    if np.any(out <= 0):
        raise ConfigError(f"identify_lifted_plant: expected eps > 0, got {eps!r}")
    return out


def _run(plant: Any, u: np.ndarray, dt: float, rows: np.ndarray, start: int = 0,
         first: np.ndarray | None = None) -> np.ndarray:
    """Outputs at the samples ``start+1 .. N`` after stepping ``u[start:]`` from now
    (``first`` replacing ``u[start]``)."""
    buf = np.zeros(len(plant.output_names))
    out = np.empty((u.shape[0] - start, rows.size))
    for i, k in enumerate(range(start, u.shape[0])):
        plant.step(first if first is not None and k == start else u[k], dt)
        plant.read(buf)
        out[i] = buf[rows]
    return out


def identify_lifted_plant(
    plant: Any,
    u_nominal: np.ndarray,
    dt: float,
    *,
    method: str = "auto",
    eps: float | Sequence[float] | None = None,
    outputs: Sequence[str | int] | None = None,
) -> tuple[np.ndarray, dict[str, Any]]:
    """The lifted plant ``G`` of an FMU (or any plant) about a nominal input, by central
    differences.

    Parameters
    ----------
    plant : FmuPlant or Plant
        Opened plant; it is reset first (and left after some trial).
    u_nominal : ndarray, shape (N, nu)
        Input held over step ``k`` (input units, e.g. N m).
    dt : float
        Communication step, s.
    method : {"auto", "state", "pulse"}
        ``"auto"``: ``"state"`` when the plant can get/set its state, else ``"pulse"``.
    eps : float, array of shape (nu,) or None
        Pulse amplitude per input (default ``1e-3 max(1, max|u_j|)``).
    outputs : sequence of str or int or None
        Outputs (names or indices into ``plant.output_names``) forming the rows of ``G``
        (default: all), e.g. positions then velocities.

    Returns
    -------
    G : ndarray, shape (N ny, N nu)
        Block lower triangular; ``G[k ny + i, s nu + j] = d y_i(t_{k+1}) / d u_j(t_s)``.
    info : dict
        ``method``, ``eps``, ``steps`` (FMU doSteps), ``trials`` (resets), ``seconds``,
        and for ``"pulse"`` ``causality_violation`` (largest output change before the
        pulse: non-zero means the FMU is not deterministic from reset).
    """
    if method not in _METHODS:
        raise ConfigError(f"identify_lifted_plant: method expected one of {_METHODS}, "
                          f"got {method!r}")
    u = as_input_array(plant, u_nominal)
    rows = _rows(plant, outputs)
    n, nu, ny = u.shape[0], u.shape[1], rows.size
    h = _default_eps(u, eps)
    has_state = supports_state(plant)
    if method == "auto":
        method = "state" if has_state else "pulse"
    elif method == "state" and not has_state:
        raise FmuError(f"{getattr(plant, 'path', 'plant')}: method 'state' needs get/set FMU "
                       "state, which the plant does not support (use method='pulse')")
    t0 = time.perf_counter()
    g = np.zeros((n * ny, n * nu))
    steps, trials, violation = 0, 0, 0.0
    plant.reset()
    trials += 1
    states = []
    if method == "state":
        buf = np.zeros(len(plant.output_names))
        try:
            for k in range(n):
                states.append(plant.get_state())
                plant.step(u[k], dt)
                plant.read(buf)
            steps += n
            for k in range(n):
                for j in range(nu):
                    pair = []
                    for sign in (1.0, -1.0):
                        plant.set_state(states[k])
                        uk = u[k].copy()
                        uk[j] += sign * h[j]
                        pair.append(_run(plant, u, dt, rows, start=k, first=uk))
                        steps += n - k
                    col = (pair[0] - pair[1]) / (2.0 * h[j])
                    g[k * ny:, k * nu + j] = col.ravel()
        finally:
            free = getattr(plant, "free_state", None)
            for state in states if free is not None else ():
                free(state)
    else:
        for k in range(n):
            for j in range(nu):
                pair = []
                for sign in (1.0, -1.0):
                    up = u.copy()
                    up[k, j] += sign * h[j]
                    plant.reset()
                    pair.append(_run(plant, up, dt, rows))
                    trials += 1
                    steps += n
                col = (pair[0] - pair[1]) / (2.0 * h[j])
                violation = max(violation, float(np.max(np.abs(col[:k]), initial=0.0)))
                g[k * ny:, k * nu + j] = col[k:].ravel()
    info = {"method": method, "eps": h.tolist(), "steps": steps, "trials": trials,
            "seconds": time.perf_counter() - t0, "n_steps": n, "rows": rows.tolist()}
    if method == "pulse":
        info["causality_violation"] = violation
    return g, info

"""Identification of the lifted plant of any plant (third-party FMUs included) from its
input-output behaviour: batched impulse responses (exact for a plant LTI about the
nominal input), get/set-state central differences, or one trial per input pulse, each
checked against one extra random input.

It lives with the plants (not the analysis) because the master's model-based learners
identify the plant they learn on, and the master comes before the analysis.
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from ilc_cosim.exceptions import ConfigError, FmuError, IdentificationWarning
from ilc_cosim.plants.identify_batched import (
    batched_lifted_plant,
    identification_error,
    warn_if_near_zero,
)

__all__ = ["supports_state", "identify_lifted_plant", "as_input_array"]


_METHODS = ("auto", "batched", "state", "pulse")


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


def _inputs(plant: Any, u_nominal: np.ndarray) -> np.ndarray:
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


def _state_sweeps(plant: Any, u: np.ndarray, dt: float, rows: np.ndarray,
                  h: np.ndarray) -> tuple[np.ndarray, int]:
    """``G`` by get/set-state sweeps: central differences of continuations from the saved
    state at every sample (LTV-exact; ``~ nu N^2`` steps). Returns ``(G, steps)``."""
    n, nu = u.shape
    ny = rows.size
    g = np.zeros((n * ny, n * nu))
    plant.reset()
    states = []
    buf = np.zeros(len(plant.output_names))
    steps = n
    try:
        for k in range(n):
            states.append(plant.get_state())
            plant.step(u[k], dt)
            plant.read(buf)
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
    return g, steps


def _pulse_trials(plant: Any, u: np.ndarray, dt: float, rows: np.ndarray,
                  h: np.ndarray) -> tuple[np.ndarray, int, float]:
    """``G`` from one pair of whole trials per pulse (``~ 2 nu N^2`` steps; the slow
    reference). Returns ``(G, trials, causality violation)``."""
    n, nu = u.shape
    ny = rows.size
    g = np.zeros((n * ny, n * nu))
    trials, violation = 0, 0.0
    for k in range(n):
        for j in range(nu):
            pair = []
            for sign in (1.0, -1.0):
                up = u.copy()
                up[k, j] += sign * h[j]
                plant.reset()
                pair.append(_run(plant, up, dt, rows))
                trials += 1
            col = (pair[0] - pair[1]) / (2.0 * h[j])
            violation = max(violation, float(np.max(np.abs(col[:k]), initial=0.0)))
            g[k * ny:, k * nu + j] = col[k:].ravel()
    return g, trials, violation


#: ``method="auto"``: the batched (LTI) result is kept when its error estimate is at most
#: this; otherwise get/set-state sweeps are used where the FMU allows them.
AUTO_TOLERANCE = 1e-3


def identify_lifted_plant(
    plant: Any,
    u_nominal: np.ndarray,
    dt: float,
    *,
    method: str = "auto",
    eps: float | Sequence[float] | None = None,
    outputs: Sequence[str | int] | None = None,
    check: bool = True,
    seed: int = 0,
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
    method : {"auto", "batched", "state", "pulse"}
        ``"batched"``: one pulse pair per input channel, shifted pulses by superposition
        (exact for a plant LTI about the nominal input, :mod:`~ilc_cosim.plants.identify_batched`);
        ``"state"``: get/set-state sweeps (LTV-exact, ``~ nu N^2`` steps); ``"pulse"``: a
        trial pair per pulse (``~ 2 nu N^2`` steps, no requirement on the FMU);
        ``"auto"``: ``"batched"``, replaced by ``"state"`` when its error estimate exceeds
        :data:`AUTO_TOLERANCE` and the plant can get/set its state.
    eps : float, array of shape (nu,) or None
        Pulse amplitude per input (default ``1e-3 max(1, max|u_j|)``).
    outputs : sequence of str or int or None
        Outputs (names or indices into ``plant.output_names``) forming the rows of ``G``
        (default: all), e.g. positions then velocities.
    check : bool
        Estimate the error of ``G`` against one extra random input (2 more trials);
        always done for ``"auto"``.
    seed : int
        Seed of that random input.

    Returns
    -------
    G : ndarray, shape (N ny, N nu)
        Block lower triangular; ``G[k ny + i, s nu + j] = d y_i(t_{k+1}) / d u_j(t_s)``.
    info : dict
        ``method`` (the one used), ``eps``, ``steps`` (FMU steps), ``trials`` (resets),
        ``seconds``, ``relative_error`` (the check, or None), ``no_effect`` (inputs
        warned about), and for ``"pulse"`` ``causality_violation`` (largest output
        change before the pulse: non-zero means the FMU is not deterministic from reset).

    Warns
    -----
    IdentificationWarning
        When the plant is (near) zero for an input, or ``"auto"`` keeps a batched result
        whose error estimate exceeds :data:`AUTO_TOLERANCE` (no get/set state).
    """
    if method not in _METHODS:
        raise ConfigError(f"identify_lifted_plant: method expected one of {_METHODS}, "
                          f"got {method!r}")
    u = _inputs(plant, u_nominal)
    rows = _rows(plant, outputs)
    n, nu = u.shape
    h = _default_eps(u, eps)
    has_state = supports_state(plant)
    source = str(getattr(plant, "path", "plant"))
    if method == "state" and not has_state:
        raise FmuError(f"{source}: method 'state' needs get/set FMU state, which the plant "
                       "does not support (use method='batched' or 'pulse')")
    t0 = time.perf_counter()
    info: dict[str, Any] = {"eps": h.tolist(), "n_steps": n, "rows": rows.tolist(),
                            "relative_error": None}
    used = "batched" if method == "auto" else method
    if used == "batched":
        g, trials = batched_lifted_plant(plant, u, dt, rows, h)
        steps = trials * n
    elif used == "state":
        g, steps = _state_sweeps(plant, u, dt, rows, h)
        trials = 1
    else:
        g, trials, violation = _pulse_trials(plant, u, dt, rows, h)
        steps = trials * n
        info["causality_violation"] = violation
    if check or method == "auto":
        err = identification_error(plant, g, u, dt, rows, h, seed)
        trials, steps = trials + 2, steps + 2 * n
        if method == "auto" and err > AUTO_TOLERANCE and has_state:
            info["batched_error"] = err
            used = "state"
            g, more = _state_sweeps(plant, u, dt, rows, h)
            err = identification_error(plant, g, u, dt, rows, h, seed)
            trials, steps = trials + 3, steps + more + 2 * n
        elif method == "auto" and err > AUTO_TOLERANCE:
            warnings.warn(
                f"{source}: the batched (LTI) identification misses {err:.2g} of the response "
                f"to a random input (> {AUTO_TOLERANCE:g}): the plant is not linear "
                "time-invariant about the operating point, and it cannot get/set its state; "
                "use [analysis] method = 'pulse' for the exact (slow) LTV identification",
                IdentificationWarning, stacklevel=2)
        info["relative_error"] = err
    names = tuple(getattr(plant, "input_names", ()))
    last = np.zeros(len(plant.output_names))
    plant.read(last)  # outputs at the end of the last trial: the scale of y
    scale = float(np.max(np.abs(last[rows]), initial=0.0))
    info["no_effect"] = warn_if_near_zero(g, nu, rows.size, h, names, scale, source)
    info.update(method=used, steps=steps, trials=trials, seconds=time.perf_counter() - t0)
    return g, info


# -- directional derivatives -----------------------------------------------------------


#: the input-array check under the name the model-based learners use
as_input_array = _inputs

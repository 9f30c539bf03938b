"""Exact LTV linearisation of a :class:`PlantModel` along a trajectory.

:func:`linearise_along` gives the Jacobians ``A_k = dx_{k+1}/dx_k`` and ``B_k = dx_{k+1}/du_k``
of the discrete RK4 step map with zero-order-hold input (exactly the map the master
steps), and ``C_k = dy/dx`` of the selected outputs, all by algorithmic differentiation,
evaluated over the whole trajectory with ``casadi.Function.map``.
:func:`reference_states` gives the states and inverse-dynamics inputs of a reference.

These live in the model stage because the model-based learning laws (run by the master)
re-linearise along each trial; :mod:`ilc_cosim.analysis.linearise` re-exports them.

Signal convention: arrays are ``(n_samples, n_signals)``; matrices over time are
``(n_samples, rows, cols)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ilc_cosim.exceptions import ConfigError, ModelError
from ilc_cosim.model.discretise import step_function, step_jacobian_function
from ilc_cosim.model.plant_model import PlantModel

__all__ = [
    "LinearisedTrajectory",
    "output_rows",
    "simulate_inputs",
    "reference_states",
    "linearise_along",
]


@dataclass(frozen=True)
class LinearisedTrajectory:
    """LTV linearisation ``dx_{k+1} = A_k dx_k + B_k du_k``, ``dy_k = C_k dx_k``.

    Attributes
    ----------
    A : ndarray, shape (N, nx, nx)
        Step Jacobians for the steps ``k = 0 .. N-1``.
    B : ndarray, shape (N, nx, nu)
        Input Jacobians of the same steps (input held over ``[t_k, t_k + dt)``).
    C : ndarray, shape (N + 1, ny, nx)
        Output Jacobians at the samples ``k = 0 .. N``.
    x : ndarray, shape (N + 1, nx)
        The states linearised about.
    u : ndarray, shape (N, nu)
        The inputs linearised about.
    dt : float
        Communication step, s.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    x: np.ndarray
    u: np.ndarray
    dt: float

    @property
    def n_steps(self) -> int:
        """Number of steps ``N`` (the trial has ``N + 1`` samples)."""
        return self.A.shape[0]


def output_rows(model: PlantModel, names: Sequence[str]) -> list[int]:
    """Indices of the outputs ``names`` in ``model.y``.

    Raises
    ------
    ConfigError
        If a name is not an output of the model.
    """
    rows = []
    for name in names:
        if name not in model.output_names:
            raise ConfigError(
                f"model {model.name!r} has no output {name!r} "
                f"(expected one of: {', '.join(model.output_names)})"
            )
        rows.append(model.output_names.index(name))
    return rows


def simulate_inputs(
    model: PlantModel, x0: np.ndarray, u: np.ndarray, p: np.ndarray, dt: float,
    n_substeps: int = 1,
) -> np.ndarray:
    """States ``x_0 .. x_N`` of the model driven by the held inputs ``u`` (shape (N, nu))."""
    u = np.atleast_2d(np.asarray(u, dtype=float))
    step = step_function(model, n_substeps).mapaccum(u.shape[0])
    xs = np.asarray(step(np.asarray(x0, float), u.T, np.asarray(p, float), dt)).T
    return np.vstack([np.asarray(x0, float)[None, :], xs])


def reference_states(
    model: PlantModel,
    positions: Sequence[str],
    velocities: Sequence[str],
    r: np.ndarray,
    rd: np.ndarray,
    p: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """States and inputs that realise the reference ``(r, rd)``.

    The states are read off the reference when ``positions + velocities`` name every
    state of the model (a mechanical model whose outputs are its generalised coordinates
    and rates). The input held over step k solves ``f(x_mid, u_k) = (x_{k+1} - x_k)/dt``
    in the least-squares sense (``x_mid`` the midpoint state): inverse dynamics, second
    order in ``dt``, for a model affine in ``u`` (the 3R arm).

    Returns
    -------
    x : ndarray, shape (N + 1, nx)
    u : ndarray, shape (N, nu)
        The inputs at the samples ``0 .. N-1``.

    Raises
    ------
    ConfigError
        If the named outputs are not the model's states.
    """
    names = list(positions) + list(velocities)
    if sorted(names) != sorted(model.state_names):
        raise ConfigError(
            f"reference_states: expected the tracked and velocity outputs to be the states "
            f"{model.state_names} of model {model.name!r}, got {tuple(names)}"
        )
    values = np.hstack([np.asarray(r, float), np.asarray(rd, float)])
    x = np.empty((values.shape[0], model.nx))
    for j, name in enumerate(names):
        x[:, model.state_names.index(name)] = values[:, j]
    # the held input u_k moves x_k to x_{k+1}: match the mean rate over the step at the
    # midpoint state (second-order accurate in dt)
    xdot = np.diff(x, axis=0) / dt
    xm = 0.5 * (x[:-1] + x[1:])
    n = xm.shape[0]
    f = model.ode_function().map(n)
    jac = ca.Function("fu", [model.x, model.u, model.p], [ca.jacobian(model.ode, model.u)])
    f0 = np.asarray(f(xm.T, np.zeros((model.nu, n)), p)).T
    bu = np.asarray(jac.map(n)(xm.T, np.zeros((model.nu, n)), p))
    bu = bu.reshape(model.nx, n, model.nu).transpose(1, 0, 2)
    u = np.stack([np.linalg.lstsq(bu[k], xdot[k] - f0[k], rcond=None)[0] for k in range(n)])
    return x, u


def linearise_along(
    model: PlantModel,
    x: np.ndarray,
    u: np.ndarray,
    p: np.ndarray,
    dt: float,
    outputs: Sequence[str],
    n_substeps: int = 1,
) -> LinearisedTrajectory:
    """Exact LTV linearisation of the sampled plant about ``(x, u)``.

    Parameters
    ----------
    model : PlantModel
    x : ndarray, shape (N + 1, nx)
        States at the samples (e.g. :func:`simulate_inputs` or :func:`reference_states`).
    u : ndarray, shape (N, nu)
        Inputs held over each step.
    p : ndarray, shape (np,)
        Parameter vector.
    dt : float
        Communication step, s.
    outputs : sequence of str
        Outputs whose Jacobians form ``C`` (e.g. tracked positions then velocities).
    n_substeps : int
        RK4 substeps per step, as in the plant configuration.

    Raises
    ------
    ModelError
        If a selected output depends directly on the input (``D != 0``): the analysis
        assumes the input held at ``t_k`` first acts on ``y_{k+1}``.
    """
    x = np.asarray(x, float)
    u = np.atleast_2d(np.asarray(u, float))
    n = u.shape[0]
    if x.shape != (n + 1, model.nx):
        raise ConfigError(
            f"linearise_along: expected x of shape {(n + 1, model.nx)}, got {x.shape}"
        )
    p = np.asarray(p, float)
    jac = step_jacobian_function(model, n_substeps).map(n)
    _, a, b = jac(x[:-1].T, u.T, p, dt)
    a = np.asarray(a).reshape(model.nx, n, model.nx).transpose(1, 0, 2)
    b = np.asarray(b).reshape(model.nx, n, model.nu).transpose(1, 0, 2)
    rows = output_rows(model, outputs)
    out = model.output_jacobian_function().map(n + 1)
    u_out = np.vstack([u, u[-1:]])
    c, d = out(x.T, u_out.T, p)
    c = np.asarray(c).reshape(model.ny, n + 1, model.nx).transpose(1, 0, 2)[:, rows]
    d = np.asarray(d).reshape(model.ny, n + 1, model.nu).transpose(1, 0, 2)[:, rows]
    if np.any(d != 0.0):
        raise ModelError(
            f"model {model.name!r}: outputs {tuple(outputs)} depend directly on the input; "
            "expected D = 0"
        )
    return LinearisedTrajectory(A=a, B=b, C=c, x=x, u=u, dt=float(dt))

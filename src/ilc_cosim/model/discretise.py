"""Fixed-step RK4 discretisation of a :class:`PlantModel`, written on SX.

CasADi's ``integrator`` plugins cannot be code-generated, so the step map is an
explicit classical Runge-Kutta scheme. One *communication step* of length ``dt``
is ``n_substeps`` RK4 substeps of length ``h = dt / n_substeps``. The same
substep function is what the FMU's C code calls ``n_substeps`` times, so the
Python and the FMU paths perform the same arithmetic.
"""

from __future__ import annotations

import casadi as ca

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.model.plant_model import PlantModel

__all__ = ["rk4_substep", "step_function", "step_jacobian_function", "step_jacobian_chain_function"]


def rk4_substep(model: PlantModel) -> ca.Function:
    """One RK4 substep ``(x, u, p, h) -> x_next`` with the input held constant.

    Parameters
    ----------
    model : PlantModel
        The continuous-time plant.

    Returns
    -------
    casadi.Function
        Function named ``rk4`` with inputs ``x, u, p, h`` (h in s) and output ``xf``.
    """
    f = model.ode_function()
    x, u, p = model.x, model.u, model.p
    h = ca.SX.sym("h")
    k1 = f(x, u, p)
    k2 = f(x + h / 2 * k1, u, p)
    k3 = f(x + h / 2 * k2, u, p)
    k4 = f(x + h * k3, u, p)
    xf = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("rk4", [x, u, p, h], [xf], ["x", "u", "p", "h"], ["xf"])


def _check_substeps(n_substeps: int) -> int:
    if isinstance(n_substeps, bool) or not isinstance(n_substeps, int) or n_substeps < 1:
        raise ConfigError(f"n_substeps: expected an integer >= 1, got {n_substeps!r}")
    return n_substeps


def _unrolled(model: PlantModel, n_substeps: int) -> tuple[ca.SX, ca.SX]:
    sub = rk4_substep(model)
    dt = ca.SX.sym("dt")
    h = dt / n_substeps
    xk = model.x
    for _ in range(n_substeps):
        xk = sub(xk, model.u, model.p, h)
    return xk, dt


def step_function(model: PlantModel, n_substeps: int = 1) -> ca.Function:
    """The communication-step map ``(x, u, p, dt) -> x(t + dt)`` (zero-order-hold input).

    Parameters
    ----------
    model : PlantModel
        The continuous-time plant.
    n_substeps : int
        Number of RK4 substeps per communication step (>= 1).

    Returns
    -------
    casadi.Function
        Function named ``step`` with inputs ``x, u, p, dt`` and output ``xf``.
    """
    xf, dt = _unrolled(model, _check_substeps(n_substeps))
    return ca.Function(
        "step", [model.x, model.u, model.p, dt], [xf], ["x", "u", "p", "dt"], ["xf"]
    )


def step_jacobian_function(model: PlantModel, n_substeps: int = 1) -> ca.Function:
    """Exact Jacobians of the step map: ``(x, u, p, dt) -> (xf, A, B)``.

    ``A = d x(t+dt) / d x(t)`` and ``B = d x(t+dt) / d u(t)``, obtained by algorithmic
    differentiation of the unrolled RK4 scheme (exact for the discrete map, not an
    approximation of the continuous flow).
    """
    xf, dt = _unrolled(model, _check_substeps(n_substeps))
    return ca.Function(
        "step_jac",
        [model.x, model.u, model.p, dt],
        [xf, ca.jacobian(xf, model.x), ca.jacobian(xf, model.u)],
        ["x", "u", "p", "dt"],
        ["xf", "A", "B"],
    )


def step_jacobian_chain_function(model: PlantModel, n_substeps: int = 1) -> ca.Function:
    """The Jacobians of :func:`step_jacobian_function` by the chain rule through the RK4
    stages: ``(x, u, p, dt) -> (xf, A, B)``.

    Forward-mode differentiation written out: every stage ``k_i = f(x_i, u)`` carries
    ``dk_i/d(x, u) = J(x_i, u) d(x_i, u)/d(x, u)`` with the continuous Jacobian ``J`` of
    the ODE. The same derivative of the same discrete map (equal to rounding), in about
    40 % of the operations of the symbolic Jacobian of the unrolled scheme (17.7k vs 43.9k
    instructions for the 3R arm), which matters when a learner re-linearises every trial.
    """
    n_substeps = _check_substeps(n_substeps)
    x, u, p = model.x, model.u, model.p
    nx, nu = model.nx, model.nu
    fz = ca.Function("fz", [x, u, p], [model.ode, ca.jacobian(model.ode, ca.vertcat(x, u))])
    dt = ca.SX.sym("dt")
    h = dt / n_substeps
    du = ca.SX.zeros(nu, nx + nu)
    du[:, nx:] = ca.SX.eye(nu)

    def stage(xs: ca.SX, dxs: ca.SX) -> tuple[ca.SX, ca.SX]:
        f, jac = fz(xs, u, p)
        return f, jac @ ca.vertcat(dxs, du)

    xk, dk = x, ca.SX.eye(nx + nu)[:nx, :]
    for _ in range(n_substeps):
        k1, d1 = stage(xk, dk)
        k2, d2 = stage(xk + h / 2 * k1, dk + h / 2 * d1)
        k3, d3 = stage(xk + h / 2 * k2, dk + h / 2 * d2)
        k4, d4 = stage(xk + h * k3, dk + h * d3)
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        dk = dk + h / 6 * (d1 + 2 * d2 + 2 * d3 + d4)
    return ca.Function("step_jac_chain", [x, u, p, dt], [xk, dk[:, :nx], dk[:, nx:]],
                       ["x", "u", "p", "dt"], ["xf", "A", "B"], {"cse": True})

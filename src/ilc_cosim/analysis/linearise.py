"""Exact linearisations of a :class:`PlantModel` for the convergence analysis.

Two views of the same plant:

* **LTV along a trajectory** (:func:`linearise_along`): the Jacobians ``A_k = dx_{k+1}/dx_k``
  and ``B_k = dx_{k+1}/du_k`` of the discrete RK4 step map with zero-order-hold input
  (exactly the map the master steps), and ``C_k = dy/dx`` of the selected outputs, all by
  algorithmic differentiation and evaluated over the whole trajectory with
  ``casadi.Function.map``.
* **LTI at an operating point** (:func:`lti_continuous`, :func:`lti_discrete`,
  :func:`lti_rk4`): python-control ``StateSpace`` objects from the ODE Jacobians, their
  exact ZOH discretisation, and the RK4 step Jacobians (which agree with the exact ZOH
  discretisation to ``O(dt^5)`` per step for ``A``; see the tests).

The LTV part is defined in :mod:`ilc_cosim.model.linearise` (re-exported here).

Signal convention: arrays are ``(n_samples, n_signals)``; matrices over time are
``(n_samples, rows, cols)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

from ilc_cosim.model.discretise import step_jacobian_function
from ilc_cosim.model.linearise import (
    LinearisedTrajectory,
    linearise_along,
    output_rows,
    reference_states,
    simulate_inputs,
)
from ilc_cosim.model.plant_model import PlantModel

__all__ = [
    "LinearisedTrajectory",
    "output_rows",
    "simulate_inputs",
    "reference_states",
    "linearise_along",
    "lti_continuous",
    "lti_discrete",
    "lti_rk4",
]


def _point_jacobians(
    model: PlantModel, x0: np.ndarray, u0: np.ndarray, p: np.ndarray, outputs: Sequence[str]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    f = ca.Function(
        "lin", [model.x, model.u, model.p],
        [ca.jacobian(model.ode, model.x), ca.jacobian(model.ode, model.u),
         ca.jacobian(model.y, model.x)],
    )
    a, b, c = (np.asarray(m) for m in f(x0, u0, p))
    return a, b, c[output_rows(model, outputs)]


def lti_continuous(
    model: PlantModel, x0: np.ndarray, u0: np.ndarray, p: np.ndarray, outputs: Sequence[str]
):
    """Continuous-time linearisation ``control.StateSpace(df/dx, df/du, dh/dx, 0)`` at a point."""
    import control

    a, b, c = _point_jacobians(model, x0, u0, p, outputs)
    return control.ss(a, b, c, np.zeros((c.shape[0], b.shape[1])))


def lti_discrete(
    model: PlantModel, x0: np.ndarray, u0: np.ndarray, p: np.ndarray, outputs: Sequence[str],
    dt: float,
):
    """Exact ZOH discretisation of :func:`lti_continuous` (``control.sample_system``)."""
    import control

    return control.sample_system(lti_continuous(model, x0, u0, p, outputs), dt, "zoh")


def lti_rk4(
    model: PlantModel, x0: np.ndarray, u0: np.ndarray, p: np.ndarray, outputs: Sequence[str],
    dt: float, n_substeps: int = 1,
):
    """Discrete ``control.StateSpace`` from the RK4 step Jacobians at a point (sample time dt)."""
    import control

    _, a, b = step_jacobian_function(model, n_substeps)(x0, u0, p, dt)
    _, _, c = _point_jacobians(model, x0, u0, p, outputs)
    a, b = np.asarray(a), np.asarray(b)
    return control.ss(a, b, c, np.zeros((c.shape[0], b.shape[1])), dt)

"""Small linear plants and a direct numpy simulation of the sampled-data ILC convention."""

from __future__ import annotations

import numpy as np
from linear_plants import LinearPlant  # noqa: F401  (re-exported for the analysis tests)

from ilc_cosim.analysis import LinearisedTrajectory
from ilc_cosim.config import ExperimentConfig, PlantConfig, StopConfig, TrialConfig
from ilc_cosim.learning import LearningLaw
from ilc_cosim.reference import Reference


def lti_trajectory(a, b, c, n_steps: int, dt: float) -> LinearisedTrajectory:
    """A constant LTV description of an LTI plant over ``n_steps`` steps."""
    a, b, c = (np.atleast_2d(np.asarray(m, float)) for m in (a, b, c))
    rep = lambda m, k: np.repeat(m[None], k, axis=0)  # noqa: E731
    return LinearisedTrajectory(
        A=rep(a, n_steps), B=rep(b, n_steps), C=rep(c, n_steps + 1),
        x=np.zeros((n_steps + 1, a.shape[0])), u=np.zeros((n_steps, b.shape[1])), dt=dt,
    )


def double_integrator(m: float, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact ZOH discretisation of m q'' = u with outputs (q, qd)."""
    a = np.array([[1.0, dt], [0.0, 1.0]])
    b = np.array([[dt**2 / (2 * m)], [dt / m]])
    return a, b, np.eye(2)


def simulate_current_pd(a, b, c, kp, kd, f_first, n_trials, r=None, rd=None):
    """Run the sampled-data loop of the master by hand (mode current, one joint).

    At t_k read y_k, e = r - q, de = rd - qd, u_k = f_k + kp e + kd de, hold u_k for one
    step (u_N recorded, not applied); the next stored input is the applied one.
    Returns the applied inputs, shape (n_trials, N + 1).
    """
    n1 = f_first.shape[0]
    r = np.zeros(n1) if r is None else r
    rd = np.zeros(n1) if rd is None else rd
    f = np.array(f_first, float)
    out = []
    for _ in range(n_trials):
        x = np.zeros(a.shape[0])
        u = np.empty(n1)
        for k in range(n1):
            q, qd = c @ x
            u[k] = f[k] + kp * (r[k] - q) + kd * (rd[k] - qd)
            if k < n1 - 1:
                x = a @ x + b[:, 0] * u[k]
        out.append(u.copy())
        f = u
    return np.array(out)


def linear_config(law: LearningLaw, duration: float, step: float, iterations: int,
                  expression: str = "sin(2*pi*t)", velocities: bool = True,
                  divergence_factor: float = 1e12) -> ExperimentConfig:
    """An experiment on a one-input linear plant passed as ``plant=`` to run_experiment."""
    return ExperimentConfig(
        name="linear",
        plant=PlantConfig(model="robot3r", inputs=("u",), outputs=("q",),
                          velocities=("qd",) if velocities else (), monitor=()),
        trial=TrialConfig(duration=duration, step=step),
        reference=Reference(expressions={"q": expression}),
        laws=(law,),
        iterations=iterations,
        stop=StopConfig(divergence_factor=divergence_factor),
    )

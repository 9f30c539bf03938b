"""Where a model-based law's lifted model comes from: the built-in CasADi model linearised
along the reference or along a trial (exact step Jacobians, compiled to C), or the lifted
plant identified on the plant itself (a third-party FMU).

With a fixed PD feedback in the trial (mode ``parallel``), ``u_k = f_k + Kfb z_k`` with
``z_k = z_ref,k - Cz_k x_k`` (positions and rates), the model of the learning problem is
the closed loop from the stored input ``f``: ``A_cl,k = A_k - B_k Kfb Cz_k``.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from ilc_cosim.config import PlantConfig
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning.law import LearningLaw
from ilc_cosim.master.compiled import RowEvaluator
from ilc_cosim.master.model_learning.lq import DenseModel, StateSpaceModel
from ilc_cosim.model import PlantModel, load_builtin_model, step_jacobian_chain_function
from ilc_cosim.model.linearise import output_rows, reference_states
from ilc_cosim.plants.identify import identify_lifted_plant
from ilc_cosim.plants.protocol import Plant

__all__ = ["LearnerContext", "ModelLineariser", "identified_model", "feedback_matrix",
           "dense_learning_plant", "identify_by_trials"]

#: largest identified lifted plant (N nu columns): the identification costs ~2 nu N^2
#: plant steps and the dense solve O((N nu)^3)
MAX_IDENTIFIED_COLUMNS = 4000


@dataclass(frozen=True)
class LearnerContext:
    """What the master knows when it builds a learner.

    Attributes
    ----------
    plant_config : PlantConfig
    plant : Plant
        The opened plant (identification runs on it before the first trial).
    r, rd : ndarray, shape (N + 1, n)
        Reference of the tracked signals and its rates.
    dt : float
        Communication step, s.
    limits : (lo, hi) or None
        The plant's input limits (arrays of n, may be infinite).
    compiled : bool
        Compile the step Jacobians to C (else the CasADi virtual machine).
    run_trial : callable or None
        ``u_ff -> TrialResult``: one trial of the law from a stored input (the master's
        trial runner, with the law's feedback, limits and isolation); identification
        runs its pulses through it. None: pulses on ``plant`` step by step.
    """

    plant_config: PlantConfig
    plant: Plant
    r: np.ndarray
    rd: np.ndarray
    dt: float
    limits: tuple | None = None
    compiled: bool = True
    run_trial: Callable[[np.ndarray], Any] | None = None


def feedback_matrix(law: LearningLaw, n: int) -> np.ndarray | None:
    """``Kfb = [diag(kp) diag(kd)]`` (n, 2n) of a ``parallel`` law, else None."""
    if law.feedback is None:
        return None
    kp = np.broadcast_to(np.asarray(law.feedback.kp, float), (n,))
    kd = np.broadcast_to(np.asarray(law.feedback.kd, float), (n,))
    return np.hstack([np.diag(kp), np.diag(kd)])


class ModelLineariser:
    """Exact linearisations of the law's model along any trajectory of ``N`` steps.

    The step Jacobians of ``N`` steps are one generated C function (compiled once and
    cached on disk; the CasADi virtual machine when there is no compiler). Output
    Jacobians that do not depend on the state (the arm's joint outputs) are computed once.
    """

    def __init__(self, law: LearningLaw, ctx: LearnerContext, *, compiled: bool = True) -> None:
        pc = ctx.plant_config
        where = f"law {law.name!r}"
        if pc.model is None:
            raise ConfigError(f"{where}: model {law.model_based.model!r} linearises the "
                              "built-in model (plant.model); for a third-party FMU use "
                              "model = 'identified'")
        if not pc.velocities:
            raise ConfigError(f"{where}: model {law.model_based.model!r} reads the states "
                              "off the tracked outputs and their rates: expected "
                              "plant.velocities")
        self.model: PlantModel = load_builtin_model(pc.model)
        names = list(pc.outputs) + list(pc.velocities)
        if sorted(names) != sorted(self.model.state_names):
            raise ConfigError(f"{where}: expected the tracked and velocity outputs to be the "
                              f"states {self.model.state_names} of model {pc.model!r}, got "
                              f"{tuple(names)}")
        params = {**pc.parameters, **law.model_based.model_parameters}
        try:
            self.p = self.model.parameter_vector(params)
        except ConfigError as exc:
            raise ConfigError(f"{where}: model_parameters: {exc}") from None
        self.rows = output_rows(self.model, names)
        self.state_index = [self.model.state_names.index(nm) for nm in names]
        self.n = len(pc.outputs)
        self.dt = ctx.dt
        self.n_steps = ctx.r.shape[0] - 1
        self.n_substeps = pc.n_substeps
        self._jac = self._step_jacobians(compiled and ctx.compiled)
        self._c = self._constant_output_jacobian()

    def _step_jacobians(self, compiled: bool) -> RowEvaluator | None:
        jac = step_jacobian_chain_function(self.model, self.n_substeps)
        n, nx, nu = self.n_steps, self.model.nx, self.model.nu
        mapped = jac.map(f"mb_jac_{self.model.name.lower()}_{n}", "serial", n, [2, 3], [])
        # CasADi's column-major blocks: x_k, u_k are rows of (N, nx), (N, nu) arrays; the
        # output column k nx + j of A is row (k, j) of a (N, nx, nx) array (A_k transposed)
        self._bufs = {"x": np.empty((n, nx)), "u": np.empty((n, nu)), "p": np.empty(self.p.size),
                      "dt": np.empty(1), "xf": np.empty((n, nx)), "a": np.empty((n, nx, nx)),
                      "b": np.empty((n, nu, nx))}
        b = self._bufs
        self._mapped = mapped
        if not compiled:
            return None
        flat = [b[k].reshape(-1) for k in ("x", "u", "p", "dt", "xf", "a", "b")]
        t0 = time.perf_counter()
        evaluator = RowEvaluator(mapped, flat[:4], flat[4:], compiled=True)
        if time.perf_counter() - t0 > 2.0:
            print(f"notice: compiled the step Jacobians of {self.model.name} for {n} steps "
                  f"({time.perf_counter() - t0:.0f} s, cached)", file=sys.stderr)
        return evaluator if evaluator.compiled else None

    def _constant_output_jacobian(self) -> np.ndarray | None:
        m = self.model
        c = ca.jacobian(m.y, m.x)[self.rows, :]
        if ca.depends_on(c, ca.vertcat(m.x, m.u, m.p)):
            return None
        return np.asarray(ca.evalf(c), float)

    def states_of(self, y: np.ndarray) -> np.ndarray:
        """Model states ``(N + 1, nx)`` read off the plant outputs ``y`` (tracked, rates)."""
        x = np.empty((y.shape[0], self.model.nx))
        x[:, self.state_index] = y[:, : 2 * self.n]
        return x

    def reference(self, r: np.ndarray, rd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States and inverse-dynamics inputs of the reference (for the model)."""
        pc_names = self.model.state_names
        out = [pc_names[i] for i in self.state_index]
        return reference_states(self.model, out[: self.n], out[self.n:], r, rd, self.p,
                                self.dt)

    def linearise(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, ...]:
        """``A (N, nx, nx)``, ``B (N, nx, nu)``, ``C (N + 1, 2n, nx)`` about ``(x, u)``."""
        n, nx = self.n_steps, self.model.nx
        bufs = self._bufs
        bufs["x"][:] = x[:-1]
        bufs["u"][:] = u[:n]
        bufs["p"][:] = self.p
        bufs["dt"][0] = self.dt
        if self._jac is not None:
            self._jac(0)
        else:  # the CasADi virtual machine: (nx, N) blocks, column-major
            _, a, b = self._mapped(bufs["x"].T, bufs["u"].T, self.p, self.dt)
            bufs["a"][:] = np.asarray(a).T.reshape(n, nx, nx)
            bufs["b"][:] = np.asarray(b).T.reshape(n, -1, nx)
        a = bufs["a"].transpose(0, 2, 1)
        b = bufs["b"].transpose(0, 2, 1)
        if self._c is not None:
            c = np.broadcast_to(self._c, (n + 1, *self._c.shape))
        else:
            out = self.model.output_jacobian_function().map(n + 1)
            cx, _ = out(np.asarray(x, float).T, np.vstack([u[:n], u[n - 1:n]]).T, self.p)
            c = np.asarray(cx).reshape(self.model.ny, n + 1, nx).transpose(1, 0, 2)[:, self.rows]
        return a, b, c

    def state_space(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, n_signal: int,
                    kfb: np.ndarray | None) -> StateSpaceModel:
        """The learning model (closed loop under ``kfb``), signal rows ``c[:, :n_signal]``."""
        if kfb is not None:
            kc = kfb @ (c[0] if self._c is not None else c[:-1])
            a = a - np.matmul(b, kc)
        return StateSpaceModel(a, b, c[1:, :n_signal])


def identified_model(law: LearningLaw, ctx: LearnerContext, n_signal: int,
                     kfb: np.ndarray | None) -> tuple[DenseModel, dict]:
    """The lifted plant identified on ``ctx.plant`` about the zero input (closed loop under
    ``kfb``): rows the learning signal at the samples ``1 .. N``."""
    pc = ctx.plant_config
    n = len(pc.outputs)
    n_steps = ctx.r.shape[0] - 1
    nu = len(pc.inputs)
    where = f"law {law.name!r}"
    if n_steps * nu > MAX_IDENTIFIED_COLUMNS:
        raise ConfigError(f"{where}: model 'identified' builds a dense lifted plant of "
                          f"{n_steps * nu} columns; expected at most {MAX_IDENTIFIED_COLUMNS} "
                          "(a shorter trial or a larger step)")
    need_rates = n_signal > n or kfb is not None
    if need_rates and not pc.velocities:
        raise ConfigError(f"{where}: rate weights and feedback need plant.velocities")
    rows = list(range(2 * n if need_rates else n))
    if ctx.run_trial is not None:  # whole trials of the law: the closed loop directly
        g, info = identify_by_trials(ctx.run_trial, n_steps, nu, rows)
        kfb = None
    else:
        g, info = identify_lifted_plant(ctx.plant, np.zeros((n_steps, nu)), ctx.dt,
                                        method=law.model_based.identification, outputs=rows)
    return DenseModel(dense_learning_plant(g, n_steps, len(rows), n_signal, kfb), n_steps), info


def identify_by_trials(run_trial: Callable[[np.ndarray], Any], n_steps: int, nu: int,
                       rows: list[int], eps: float = 1e-3) -> tuple[np.ndarray, dict]:
    """The lifted map from the stored input to the outputs ``rows`` at the samples
    ``1 .. N`` about the zero stored input, by central differences of whole trials with a
    pulse ``+-eps`` on one input at one step (``2 N nu`` trials; what the master applies,
    feedback and limits included). Rows before the pulse are set to zero (causality);
    ``info["causality_violation"]`` is the largest change seen there."""
    t0 = time.perf_counter()
    nz = len(rows)
    g = np.zeros((n_steps * nz, n_steps * nu))
    u = np.zeros((n_steps + 1, nu))
    violation = 0.0
    for k in range(n_steps):
        for j in range(nu):
            pair = []
            for sign in (1.0, -1.0):
                u[k, j] = sign * eps
                pair.append(run_trial(u).y[1:, rows])
            u[k, j] = 0.0
            col = ((pair[0] - pair[1]) / (2.0 * eps)).ravel()
            violation = max(violation, float(np.max(np.abs(col[:k * nz]), initial=0.0)))
            g[k * nz:, k * nu + j] = col[k * nz:]
    info = {"method": "trials", "steps": 2 * n_steps * nu * n_steps,
            "trials": 2 * n_steps * nu, "seconds": time.perf_counter() - t0,
            "causality_violation": violation}
    return g, info


def dense_learning_plant(g: np.ndarray, n_steps: int, nz: int, n_signal: int,
                         kfb: np.ndarray | None) -> np.ndarray:
    """The learning model from a dense lifted plant ``g`` (rows: ``nz`` outputs per sample,
    positions then rates): closed under ``kfb`` if given, rows cut to ``n_signal``."""
    nu = g.shape[1] // n_steps
    if kfb is not None:
        # u_k = f_k + Kfb z_k, z_k (k >= 1) is row block k-1 of G: u = (I + Kfb Z G)^-1 f
        gz = g.reshape(n_steps, nz, n_steps * nu)
        loop = np.zeros((n_steps, nu, n_steps * nu))
        loop[1:] = np.einsum("ij,kjl->kil", kfb, gz[:-1])
        m = np.eye(n_steps * nu) + loop.reshape(n_steps * nu, -1)
        g = np.linalg.solve(m.T, g.T).T
    gz = g.reshape(n_steps, nz, n_steps * nu)
    return np.ascontiguousarray(gz[:, :n_signal].reshape(n_steps * n_signal, -1))

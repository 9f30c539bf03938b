"""One learning trial against a plant, and its recorded signals.

Sampled-data convention: at each sample ``t_k`` the master reads the outputs, computes
``u(t_k)`` from the stored input and the error, and holds it over ``[t_k, t_k + dt)``.
The input computed at the last sample ``t_N`` is recorded but never applied, so every
array of a trial has ``N + 1`` rows.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from ilc_cosim.compiled import RowEvaluator
from ilc_cosim.exceptions import BuildError, FmuError
from ilc_cosim.learning.law import LearningLaw
from ilc_cosim.plant import Plant

__all__ = ["TrialResult", "TrialRunner"]


@dataclass(frozen=True)
class TrialResult:
    """Signals of one trial, each ``(n_samples, n_signals)``.

    Attributes
    ----------
    iteration : int
        1-based trial number.
    y : ndarray
        All plant outputs read (tracked, velocity, monitored), in the plant's order.
    u : ndarray
        Applied inputs.
    u_ff : ndarray
        Stored (feed-forward) input the trial started from.
    e, de : ndarray
        Error and error rate of the tracked signals (reference - output).
    kp, kd : ndarray
        Gains the law took at each sample (error-dependent for self-learning laws).
    failure : str or None
        Why the trial stopped early (FMU error), else ``None``; rows after the failure
        are NaN.
    """

    iteration: int
    y: np.ndarray
    u: np.ndarray
    u_ff: np.ndarray
    e: np.ndarray
    de: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    failure: str | None = None


class TrialRunner:
    """Runs trials of one law against one plant with preallocated buffers.

    Parameters
    ----------
    plant : Plant
        Its outputs are ordered: ``n`` tracked signals, then (if ``has_velocity``) their
        ``n`` rates, then any monitored outputs.
    law : LearningLaw
        The law; its per-step part is compiled once.
    r, rd : ndarray, shape (n_samples, n)
        Desired tracked signals and their rates.
    dt : float
        Communication step, s.
    has_velocity : bool
        Whether the plant outputs the rates of the tracked signals. If not, the error rate
        is the backward difference ``(e_k - e_{k-1}) / dt`` with ``de_0 = 0``.
    compiled : bool
        Compile the law's per-step part to C (falls back to CasADi if impossible). For a
        plant that offers ``native_interface()`` (an :class:`~ilc_cosim.fmu.FmuPlant`),
        the whole trial loop runs in C (:mod:`ilc_cosim.native_loop`), with a one-line
        notice and the Python loop as fallback when no C compiler is available.
    native : bool
        Allow the compiled C trial loop (default); ``False`` keeps the Python loop (the
        reference implementation) even for an FMU.
    """

    def __init__(
        self,
        plant: Plant,
        law: LearningLaw,
        r: np.ndarray,
        rd: np.ndarray,
        dt: float,
        *,
        has_velocity: bool,
        compiled: bool = True,
        native: bool = True,
    ) -> None:
        self.plant = plant
        self.law = law
        self.r = np.ascontiguousarray(r, dtype=float)
        self.rd = np.ascontiguousarray(rd, dtype=float)
        self.dt = float(dt)
        self.has_velocity = has_velocity
        n_samples, n = self.r.shape
        self.n = n
        ny = len(plant.output_names)
        self._buffers = {
            "y": np.empty((n_samples, ny)),
            "u": np.empty((n_samples, n)),
            "u_ff": np.empty((n_samples, n)),
            "e": np.empty((n_samples, n)),
            "de": np.empty((n_samples, n)),
            "kp": np.empty((n_samples, n)),
            "kd": np.empty((n_samples, n)),
        }
        b = self._buffers
        step_fn = law.step_function(n)
        self._native = None
        if compiled and native and hasattr(plant, "native_interface"):
            from ilc_cosim.native_loop import CompiledTrialLoop

            try:
                self._native = CompiledTrialLoop(step_fn)
            except BuildError as exc:
                print(f"notice: trial loop not compiled, using the Python loop: "
                      f"{str(exc).splitlines()[0]}", file=sys.stderr)
        self._law_step = RowEvaluator(
            step_fn, [b["u_ff"], b["e"], b["de"]], [b["u"], b["kp"], b["kd"]],
            compiled=compiled and self._native is None,
        )

    @property
    def native(self) -> bool:
        """Whether trials run in the compiled C loop."""
        return self._native is not None

    def run(self, u_ff: np.ndarray, iteration: int) -> TrialResult:
        """Reset the plant and run one trial from the stored input ``u_ff``."""
        b = self._buffers
        b["u_ff"][:] = u_ff
        for arr in b.values():
            if arr is not b["u_ff"]:
                arr.fill(np.nan)
        self.plant.reset()
        if self._native is not None:
            failure = self._run_native()
        else:
            failure = self._run_python()
        return TrialResult(
            iteration=iteration,
            failure=failure,
            **{name: arr.copy() for name, arr in b.items()},
        )

    def _run_native(self) -> str | None:
        plant = self.plant
        t, fail = self._native.run(
            plant.native_interface(), n=self.n, has_velocity=self.has_velocity, dt=self.dt,
            r=self.r, rd=self.rd, buffers=self._buffers,
        )
        try:
            plant.finish_native(t, fail)
        except FmuError as exc:
            return str(exc)
        return None

    def _row_views(self) -> tuple[list, ...]:
        """Per-sample views of the buffers, made once so the loop allocates no arrays."""
        if not hasattr(self, "_rows"):
            b, n = self._buffers, self.n
            y = b["y"]
            self._rows = (
                list(y), [row[:n] for row in y], [row[n:2 * n] for row in y],
                list(self.r), list(self.rd), list(b["e"]), list(b["de"]), list(b["u"]),
            )
        return self._rows

    def _run_python(self) -> str | None:
        y, y_pos, y_vel, r, rd, e, de, u = self._row_views()
        plant, law_step, dt = self.plant, self._law_step, self.dt
        last = len(y) - 1
        subtract, divide = np.subtract, np.divide
        has_velocity = self.has_velocity
        try:
            for k in range(last + 1):
                plant.read(y[k])
                subtract(r[k], y_pos[k], out=e[k])
                if has_velocity:
                    subtract(rd[k], y_vel[k], out=de[k])
                elif k == 0:
                    de[0].fill(0.0)
                else:
                    subtract(e[k], e[k - 1], out=de[k])
                    divide(de[k], dt, out=de[k])
                law_step(k)
                if k < last:
                    plant.step(u[k], dt)
        except FmuError as exc:  # an FMU failure ends the trial, not the run
            return str(exc)
        return None

    def next_input(self, trial: TrialResult) -> np.ndarray:
        """The stored input for the next trial (the law's between-trial update)."""
        if not hasattr(self, "_increment") and self.law.learns_between_trials:
            self._increment = self.law.increment_function(self.n, self.r.shape[0])
        return self.law.update(
            trial.u, trial.e, trial.de, self.dt, getattr(self, "_increment", None)
        )

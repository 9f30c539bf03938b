"""One learning trial against a plant, and its recorded signals.

Sampled-data convention: at each sample ``t_k`` the master reads the outputs, computes
``u(t_k)`` from the stored input and the error, and holds it over ``[t_k, t_k + dt)``.
The input computed at the last sample ``t_N`` is recorded but never applied, so every
array of a trial has ``N + 1`` rows.
"""

from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass

import numpy as np

from ilc_cosim.exceptions import BuildError, DivergenceError, FmuError, IlcWarning
from ilc_cosim.learning.law import LearningLaw
from ilc_cosim.master.compiled import ColumnMap, RowEvaluator
from ilc_cosim.plants.protocol import Plant

__all__ = ["TrialResult", "TrialRunner", "InputLimitWarning"]


class InputLimitWarning(IlcWarning):
    """The law asked for an input beyond the plant's declared limits; it was clipped."""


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
        plant that offers ``native_interface()`` (an :class:`~ilc_cosim.plants.FmuPlant`),
        the whole trial loop runs in C (:mod:`ilc_cosim.master.native_loop`), with a one-line
        notice and the Python loop as fallback when no C compiler is available.
    native : bool
        Allow the compiled C trial loop (default); ``False`` keeps the Python loop (the
        reference implementation) even for an FMU.
    buffers : dict of ndarray or None
        Preallocated signal buffers (``y, u, u_ff, e, de, kp, kd``), e.g. shared memory.
    input_limits : (lo, hi) or None
        Actuator limits per input (arrays of ``n``, may be infinite); default: the
        plant's own ``input_limits`` attribute, if any.

    Notes
    -----
    A plant that offers ``trial_session()`` (an
    :class:`~ilc_cosim.master.isolated.IsolatedFmuPlant`) runs each whole trial in its
    worker process, over buffers shared with this runner.

    **Input limits.** A plant may declare ``input_limits = (lo, hi)`` (an FMU: the
    ``min``/``max`` of its input variables; any plant: ``plant.input_limits`` of the
    experiment). The limits are compiled into the law's per-step function (so the C loop
    keeps running): an input beyond them is clipped before it is applied, the clipped
    input is what is recorded (and learned from), and an :class:`InputLimitWarning` names
    the law, the trial, the input and how often (once per law).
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
        buffers: dict[str, np.ndarray] | None = None,
        input_limits: tuple | None = None,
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
        if input_limits is None:
            input_limits = getattr(plant, "input_limits", None)
        self._limits = _finite_limits(input_limits, n)
        self._clip_warned = False
        self._iteration = 0
        self._remote = None
        if hasattr(plant, "trial_session"):
            self._remote = plant.trial_session(law, self.r, self.rd, self.dt,
                                               has_velocity=has_velocity, compiled=compiled,
                                               native=native, input_limits=self._limits)
            buffers = self._remote.buffers
        self._buffers = buffers if buffers is not None else {
            "y": np.empty((n_samples, ny)),
            "u": np.empty((n_samples, n)),
            "u_ff": np.empty((n_samples, n)),
            "e": np.empty((n_samples, n)),
            "de": np.empty((n_samples, n)),
            "kp": np.empty((n_samples, n)),
            "kd": np.empty((n_samples, n)),
        }
        self._native = None
        self._law_step = None
        self._rows: tuple[list, ...] | None = None
        self._increment = None
        self._compiled = compiled
        #: between-trial learner of a model-based law (set by the experiment), or None
        self.learner = None
        if self._remote is not None:
            return
        b = self._buffers
        step_fn = law.step_function(n, None if self._limits is None else self._limits[:2])
        if (compiled and native and hasattr(plant, "native_interface")
                and getattr(plant, "supports_native", True)):
            from ilc_cosim.master.native_loop import CompiledTrialLoop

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
        """Whether trials run in the compiled C loop (in the worker, for a remote plant)."""
        if self._remote is not None:
            return bool(self._remote.native)
        return self._native is not None

    def run(self, u_ff: np.ndarray, iteration: int) -> TrialResult:
        """Reset the plant and run one trial from the stored input ``u_ff``."""
        b = self._buffers
        b["u_ff"][:] = u_ff
        if self._remote is not None:
            self._fill_nan()
            failure = self._remote.run(iteration)
        else:
            failure = self.run_in_place(iteration)
        return TrialResult(
            iteration=iteration,
            failure=failure,
            **{name: arr.copy() for name, arr in b.items()},
        )

    def _fill_nan(self) -> None:
        b = self._buffers
        for arr in b.values():
            if arr is not b["u_ff"]:
                arr.fill(np.nan)

    def run_in_place(self, iteration: int = 0) -> str | None:
        """Reset the plant and run one trial from ``buffers["u_ff"]`` into the buffers.

        Returns
        -------
        str or None
            The FMU failure that ended the trial early, or None.
        """
        self._fill_nan()
        self.plant.reset()
        self._iteration = iteration
        if self._native is not None:
            return self._run_native()
        return self._run_python(iteration)

    def _run_native(self) -> str | None:
        plant = self.plant
        t, fail = self._native.run(
            plant.native_interface(), n=self.n, has_velocity=self.has_velocity, dt=self.dt,
            r=self.r, rd=self.rd, buffers=self._buffers,
        )
        self._check_clipped()
        try:
            plant.finish_native(t, fail)
        except FmuError as exc:
            return str(exc)
        return None

    def saturated_samples(self) -> int:
        """Samples of the last trial at which an input sat on a plant limit."""
        if self._limits is None:
            return 0
        lo, hi = self._limits[:2]
        u = self._buffers["u"]
        return int(np.count_nonzero(np.any((u <= lo) | (u >= hi), axis=1)))

    def _check_clipped(self) -> None:
        count = self.saturated_samples()
        if count:
            self._warn_clipped(self._iteration, count)

    def _row_views(self) -> tuple[list, ...]:
        """Per-sample views of the buffers, made once so the loop allocates no arrays."""
        if self._rows is None:
            b, n = self._buffers, self.n
            y = b["y"]
            self._rows = (
                list(y), [row[:n] for row in y], [row[n:2 * n] for row in y],
                list(self.r), list(self.rd), list(b["e"]), list(b["de"]), list(b["u"]),
            )
        return self._rows

    def _run_python(self, iteration: int) -> str | None:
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
        except DivergenceError:  # a non-finite input the plant refused: metrics flag it
            return None
        finally:
            self._check_clipped()
        return None

    def _warn_clipped(self, iteration: int, count: int) -> None:
        if self._clip_warned:
            return
        self._clip_warned = True
        lo, hi = self._limits
        u = self._buffers["u"]
        names = getattr(self.plant, "input_names", ())
        at = [f"{names[j] if j < len(names) else j} in [{lo[j]:g}, {hi[j]:g}]"
              for j in range(self.n) if np.any(u[:, j] <= lo[j]) or np.any(u[:, j] >= hi[j])]
        warnings.warn(
            f"law {self.law.name!r}, trial {iteration}: the input exceeded the plant's limits "
            f"at {count} samples and was clipped ({', '.join(at)}); the clipped input is "
            "applied, recorded and learned from (warned once per law)",
            InputLimitWarning, stacklevel=4,
        )


    def next_input(self, trial: TrialResult) -> np.ndarray:
        """The stored input for the next trial (the law's between-trial update, or the
        model-based law's learner)."""
        if self.learner is not None:
            return self.learner.next_input(trial)
        if self._increment is None and self.law.learns_between_trials:
            self._increment = ColumnMap(self.law.increment_function(self.n, self.r.shape[0]),
                                        compiled=self._compiled)
        return self.law.update(
            trial.u, trial.e, trial.de, self.dt, self._increment, u_ff=trial.u_ff
        )



def _finite_limits(limits: tuple | None, n: int) -> tuple | None:
    """``(lo, hi)`` arrays when a limit is finite, else None."""
    if limits is None:
        return None
    lo = np.asarray(limits[0], dtype=float).reshape(-1)
    hi = np.asarray(limits[1], dtype=float).reshape(-1)
    if lo.shape != (n,) or hi.shape != (n,) or not (np.isfinite(lo).any()
                                                     or np.isfinite(hi).any()):
        return None
    return lo, hi

"""Integration of a model-exchange FMU between communication points.

The input is held over ``[t_k, t_k + dt)`` (zero-order hold), so every communication
point is a discontinuity of the right-hand side: the integrator restarts there. Within
an interval the FMI model-exchange event loop runs as in ``fmpy.simulation.simulateME``:

* **state events**: a sign change of an event indicator (``prez < 0 <= z`` or
  ``prez > 0 >= z``, fmpy's rule). CVode locates the root itself; the fixed-step
  methods bisect the substep (re-integrating from its start) until the root is bracketed
  to ``1e-12 (1 + |t|)`` s;
* **time events**: ``nextEventTime`` from the last event update; the integration stops
  there exactly;
* **step events**: ``completedIntegratorStep`` asking for event mode (when the FMU
  declares it needs the call);
* **input events**: new inputs at ``t_k`` that change the sign of an event indicator.

An event is handled by ``enterEventMode``, ``newDiscreteStates`` (FMI 2) /
``updateDiscreteStates`` (FMI 3) until no further update is needed, and
``enterContinuousTimeMode``; a request to terminate fails the step.

Solvers: ``"cvode"`` (SUNDIALS CVode BDF through ``fmpy.sundials``, relative tolerance
``rtol``, for stiff plants), ``"rk4"`` and ``"euler"`` (``n_substeps`` fixed substeps per
communication step, for speed). The fixed-step hot path allocates nothing; the CVode
callbacks call the FMU's C functions directly.
"""

from __future__ import annotations

import ctypes
import math
from typing import Any

import numpy as np

from ilc_cosim.exceptions import FmuError

__all__ = ["SOLVERS", "ModelExchangeStepper"]

SOLVERS = ("cvode", "rk4", "euler")
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)
_BISECTIONS = 200


def _crossed(zp: np.ndarray, z: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    """Whether any indicator changed sign from ``zp`` to ``z`` (no allocation)."""
    np.less(zp, 0.0, out=a)
    np.greater_equal(z, 0.0, out=b)
    np.logical_and(a, b, out=a)
    if a.any():
        return True
    np.greater(zp, 0.0, out=a)
    np.less_equal(z, 0.0, out=b)
    np.logical_and(a, b, out=a)
    return bool(a.any())


class ModelExchangeStepper:
    """Advances an instantiated, initialised model-exchange FMU of a
    :class:`~ilc_cosim.plants.FmuPlant` over one communication step.

    Parameters
    ----------
    plant : FmuPlant
        The owner: provides ``_fmu``, ``_comp``, ``fmi_version``, ``t``, ``_fail``.
    solver : {"cvode", "rk4", "euler"}
    n_substeps : int
        Fixed substeps per communication step (``"rk4"``, ``"euler"``).
    rtol : float
        CVode relative tolerance (absolute tolerance: ``rtol`` times the state nominals).
    """

    def __init__(self, plant: Any, *, solver: str = "cvode", n_substeps: int = 10,
                 rtol: float = 1e-8) -> None:
        if solver not in SOLVERS:
            raise FmuError(f"{plant.path}: solver: expected one of {', '.join(SOLVERS)}, "
                           f"got {solver!r}")
        if isinstance(n_substeps, bool) or not isinstance(n_substeps, int) or n_substeps < 1:
            raise FmuError(f"{plant.path}: n_substeps: expected an integer >= 1, "
                           f"got {n_substeps!r}")
        if not (isinstance(rtol, (int, float)) and math.isfinite(rtol) and 0 < rtol < 1):
            raise FmuError(f"{plant.path}: rtol: expected a number in (0, 1), got {rtol!r}")
        self.plant = plant
        self.solver_name = solver
        self.n_substeps = n_substeps
        self.rtol = float(rtol)
        me = plant.model_description.modelExchange
        self.needs_completed = bool(getattr(me, "needsCompletedIntegratorStep", True))
        self._cvode: Any = None
        self.next_event = math.inf
        self.events = 0

    # -- binding -----------------------------------------------------------------------
    def attach(self) -> None:
        """Bind the C functions of the (re)instantiated FMU and size the buffers."""
        p = self.plant
        dll, v3 = p._fmu.dll, p.fmi_version == 3
        pre = "fmi3" if v3 else "fmi2"
        self._set_time = getattr(dll, f"{pre}SetTime")
        self._set_x = getattr(dll, f"{pre}SetContinuousStates")
        self._get_x = getattr(dll, f"{pre}GetContinuousStates")
        self._get_dx = getattr(dll, "fmi3GetContinuousStateDerivatives" if v3
                               else "fmi2GetDerivatives")
        self._get_z = getattr(dll, f"{pre}GetEventIndicators")
        self._completed = getattr(dll, f"{pre}CompletedIntegratorStep")
        if v3:
            nx, nz = p._fmu.getNumberOfContinuousStates(), p._fmu.getNumberOfEventIndicators()
        else:
            md = p.model_description
            nx, nz = md.numberOfContinuousStates, md.numberOfEventIndicators
        if getattr(self, "nx", None) != nx or getattr(self, "nz", None) != nz:
            self.nx, self.nz = int(nx), int(nz)
            n, m = max(self.nx, 1), max(self.nz, 1)
            self.x0, self.x, self.tmp = np.zeros(n), np.zeros(n), np.zeros(n)
            self.k = [np.zeros(n) for _ in range(4)]
            self.z, self.zp = np.zeros(m), np.zeros(m)
            self._ba, self._bb = np.zeros(m, dtype=bool), np.zeros(m, dtype=bool)
            self._px = [a.ctypes.data_as(_DOUBLE_P) for a in (self.x0, self.x, self.tmp)]
            self._pk = [a.ctypes.data_as(_DOUBLE_P) for a in self.k]
            self._pz = self.z.ctypes.data_as(_DOUBLE_P)
            self._pzp = self.zp.ctypes.data_as(_DOUBLE_P)
            self._cvode = None
        bool_t = ctypes.c_bool if v3 else ctypes.c_int
        self._enter, self._terminate = bool_t(0), bool_t(0)
        self._penter, self._pterminate = ctypes.byref(self._enter), ctypes.byref(self._terminate)
        self._true = bool_t(1)

    def _check(self, status: int, what: str) -> None:
        if status > 1:
            self.plant._fail(what, status)

    # -- events ------------------------------------------------------------------------
    def start(self) -> None:
        """After ``exitInitializationMode``: the initial event iteration, then continuous-time
        mode; reads the event indicators."""
        self.attach()
        self.next_event = math.inf
        self.events = 0
        n_in = len(self.plant.input_names)
        self._u_last = np.full(n_in, np.nan)
        self._u_diff = np.zeros(n_in, dtype=bool)
        self._restart = True
        self._update_discrete(self.plant.t, initial=True)
        self._read_z(self.zp)
        if self.solver_name == "cvode" and self._cvode is None:
            self._make_cvode()

    def sync(self) -> None:
        """After a state was restored: re-read the event indicators (next step restarts)."""
        self._read_z(self.zp)
        self._restart = True

    def _read_z(self, out: np.ndarray) -> None:
        if self.nz:
            st = self._get_z(self.plant._comp, self._pz if out is self.z else self._pzp,
                             self.nz)
            if st > 1:
                self.plant._fail("getting the event indicators", st)

    def _update_discrete(self, t: float, *, initial: bool = False) -> None:
        p = self.plant
        fmu = p._fmu
        try:
            if not initial:
                fmu.enterEventMode()
            need, terminate = True, False
            while need and not terminate:
                if p.fmi_version == 2:
                    need, terminate, _, _, defined, t_next = fmu.newDiscreteStates()
                else:
                    need, terminate, _, _, defined, t_next = fmu.updateDiscreteStates()
            if terminate:
                raise FmuError(f"{p.path}: the FMU requested termination in the event update at "
                               f"t = {t!r} s{p._log_tail()}")
            fmu.enterContinuousTimeMode()
        except FmuError:
            raise
        except Exception as exc:
            raise FmuError(f"{p.path}: event update at t = {t!r} s failed: {exc}"
                           f"{p._log_tail()}") from exc
        self.next_event = float(t_next) if defined and t_next > t else math.inf
        self.events += 0 if initial else 1

    def _event(self, t: float) -> None:
        self._update_discrete(t)
        self._read_z(self.zp)

    def inputs_changed(self, u: np.ndarray) -> None:
        """New inputs ``u`` at the current time: the integrator restarts if they differ from
        the last ones; an input event if an indicator changed sign."""
        np.not_equal(u, self._u_last, out=self._u_diff)
        if self._u_diff.any():
            np.copyto(self._u_last, u)
            self._restart = True
        if self.nz:
            self._read_z(self.z)
            if _crossed(self.zp, self.z, self._ba, self._bb):
                self._event(self.plant.t)
            else:
                np.copyto(self.zp, self.z)

    # -- integration -------------------------------------------------------------------
    def advance(self, t0: float, dt: float) -> None:
        """Integrate from ``t0`` to ``t0 + dt`` with the inputs held; handle events."""
        if self.solver_name == "cvode":
            self._advance_cvode(t0, t0 + dt)
        else:
            self._advance_fixed(t0, dt)

    def _f(self, t: float, px: Any, pk: Any) -> None:
        comp, nx = self.plant._comp, self.nx
        st = self._set_time(comp, t)
        if st > 1:
            self.plant._fail("setting the time", st)
        st = self._set_x(comp, px, nx)
        if st > 1:
            self.plant._fail("setting the continuous states", st)
        st = self._get_dx(comp, pk, nx)
        if st > 1:
            self.plant._fail("getting the derivatives", st)

    def _substep(self, t: float, s: float) -> None:
        """One RK4 / Euler step of length ``s`` from ``(t, x0)``; leaves ``x`` set in the FMU."""
        x0, tmp, k = self.x0, self.tmp, self.k
        px0, px, ptmp = self._px
        self._f(t, px0, self._pk[0])
        if self.solver_name == "euler":
            np.multiply(k[0], s, out=tmp)
            np.add(x0, tmp, out=self.x)
        else:
            for i, (c, tc) in enumerate(((0.5, 0.5), (0.5, 0.5), (1.0, 1.0))):
                np.multiply(k[i], c * s, out=tmp)
                np.add(x0, tmp, out=tmp)
                self._f(t + tc * s, ptmp, self._pk[i + 1])
            np.add(k[1], k[2], out=tmp)
            np.multiply(tmp, 2.0, out=tmp)
            np.add(tmp, k[0], out=tmp)
            np.add(tmp, k[3], out=tmp)
            np.multiply(tmp, s / 6.0, out=tmp)
            np.add(x0, tmp, out=self.x)
        comp = self.plant._comp
        self._check(self._set_time(comp, t + s), "setting the time")
        self._check(self._set_x(comp, px, self.nx), "setting the continuous states")

    def _locate(self, t: float, s: float) -> float:
        """Smallest substep (to ``1e-12 (1 + |t|)``) after which an indicator has crossed."""
        lo, hi = 0.0, s
        tol = 1e-12 * (1.0 + abs(t))
        for _ in range(_BISECTIONS):
            if hi - lo <= tol:
                break
            mid = 0.5 * (lo + hi)
            self._substep(t, mid)
            self._read_z(self.z)
            if _crossed(self.zp, self.z, self._ba, self._bb):
                hi = mid
            else:
                lo = mid
        self._substep(t, hi)
        self._read_z(self.z)
        return hi

    def _advance_fixed(self, t0: float, dt: float) -> None:
        comp, nx = self.plant._comp, self.nx
        h = dt / self.n_substeps
        t = t0
        for i in range(1, self.n_substeps + 1):
            t_end = t0 + i * h if i < self.n_substeps else t0 + dt
            while t < t_end:
                target = t_end
                time_event = self.next_event <= t_end + 1e-12 * (1.0 + abs(t_end))
                if time_event:
                    target = max(self.next_event, t)
                if nx:
                    self._check(self._get_x(comp, self._px[0], nx), "getting the states")
                s = target - t
                self._substep(t, s)
                state_event = False
                if self.nz:
                    self._read_z(self.z)
                    if _crossed(self.zp, self.z, self._ba, self._bb):
                        s = self._locate(t, s)
                        state_event, time_event = True, False
                    np.copyto(self.zp, self.z)
                t = t + s if state_event else target
                if self._completed_step(t) or state_event or time_event:
                    self._event(t)

    def _completed_step(self, t: float) -> bool:
        if not self.needs_completed:
            return False
        self._check(self._completed(self.plant._comp, self._true, self._penter, self._pterminate),
                    "completedIntegratorStep")
        if self._terminate.value:
            raise FmuError(f"{self.plant.path}: the FMU requested termination in "
                           f"completedIntegratorStep at t = {t!r} s{self.plant._log_tail()}")
        return bool(self._enter.value)

    def _make_cvode(self) -> None:
        from ilc_cosim.plants.cvode import CVodeIntegrator

        self._cvode = CVodeIntegrator(self, rtol=self.rtol)

    def _advance_cvode(self, t0: float, t1: float) -> None:
        cv = self._cvode
        if self._restart:
            cv.restart(t0)
            self._restart = False
        t = t0
        eps = 1e-12 * (1.0 + abs(t1))
        while t1 - t > eps:
            target = min(t1, self.next_event)
            root, t = cv.step(target)
            time_event = abs(t - self.next_event) <= eps
            step_event = self._completed_step(t)
            if root or step_event or time_event:
                self._event(t)
                cv.restart(t)
                self._restart = False
            elif self.nz:
                self._read_z(self.zp)

"""SUNDIALS CVode (BDF, dense Newton) for a model-exchange FMU, through ``fmpy.sundials``.

:class:`CVodeIntegrator` builds on :class:`fmpy.sundials.CVodeSolver` (fmpy's own ME
integrator) with three changes for a sampled-data master:

* the right-hand side, root and state callbacks call the FMU's C functions directly
  (no fmpy call logging, no lookup by name) and report an FMU error to CVode as an
  unrecoverable right-hand-side failure (return ``-1``) instead of raising inside a
  ctypes callback;
* the integration stops exactly at the communication point or time event
  (``CVodeSetStopTime``), so the FMU is never evaluated beyond it;
* :meth:`restart` re-initialises CVode at every communication point: the held input
  jumps there, and BDF history across a jump would be wrong.
"""

from __future__ import annotations

import ctypes
from typing import Any

import numpy as np

from ilc_cosim.exceptions import FmuError

__all__ = ["CVodeIntegrator"]


def _solver_class() -> type:
    try:
        from fmpy.sundials import CVodeSolver
    except Exception as exc:  # pragma: no cover - fmpy ships SUNDIALS binaries
        raise FmuError(f"solver 'cvode' needs fmpy's SUNDIALS libraries: {exc}; use "
                       "solver = 'rk4'") from exc
    return CVodeSolver


class CVodeIntegrator:
    """CVode over one :class:`~ilc_cosim.plants.model_exchange.ModelExchangeStepper`.

    Parameters
    ----------
    stepper : ModelExchangeStepper
        Provides the bound C functions, ``nx``, ``nz`` and the owning plant.
    rtol : float
        Relative tolerance; absolute tolerances are ``rtol`` times the state nominals.
    """

    def __init__(self, stepper: Any, *, rtol: float) -> None:
        from fmpy.sundials.cvode import (
            CV_NORMAL,
            CV_ROOT_RETURN,
            CVode,
            CVodeGetRootInfo,
            sundials_cvode,
        )
        from fmpy.sundials.nvector_serial import NV_DATA_S

        self._cvode_fn, self._root_info = CVode, CVodeGetRootInfo
        self._normal, self._root_return = CV_NORMAL, CV_ROOT_RETURN
        self._nv_data = NV_DATA_S
        stop = sundials_cvode.CVodeSetStopTime
        stop.argtypes, stop.restype = [ctypes.c_void_p, ctypes.c_double], ctypes.c_int
        self._set_stop = stop
        self.stepper = stepper
        self.failure: tuple[str, int] | None = None
        st = stepper
        p = st.plant
        comp = lambda: p._comp  # noqa: E731 - the component may change on re-instantiation

        def get_x(px: Any, n: int) -> None:
            self._status(st._get_x(comp(), px, n), "getting the continuous states")

        def set_x(px: Any, n: int) -> None:
            self._status(st._set_x(comp(), px, n), "setting the continuous states")

        def get_dx(px: Any, n: int) -> None:
            self._status(st._get_dx(comp(), px, n), "getting the derivatives")

        def get_z(pz: Any, n: int) -> None:
            self._status(st._get_z(comp(), pz, n), "getting the event indicators")

        def nominals(px: Any, n: int) -> None:
            arr = np.ctypeslib.as_array(px, (n,))
            try:
                p._fmu.getNominalsOfContinuousStates(px, n)
            except Exception:  # an FMU without nominals: unit nominals
                arr[:] = 1.0
            np.abs(arr, out=arr)
            arr[arr == 0.0] = 1.0

        def set_time(t: float) -> None:
            self._status(st._set_time(comp(), t), "setting the time")

        owner = self

        class _Solver(_solver_class()):  # type: ignore[misc]
            def f(self, t, y, ydot, user_data):  # noqa: ANN001 - ctypes callback
                set_time(t)
                if not self.discrete:
                    set_x(owner._nv_data(y), self.nx)
                    get_dx(owner._nv_data(ydot), self.nx)
                else:
                    np.ctypeslib.as_array(owner._nv_data(ydot), (self.nx,))[:] = 0.0
                return -1 if owner.failure else 0

            def g(self, t, y, gout, user_data):  # noqa: ANN001 - ctypes callback
                set_time(t)
                if not self.discrete:
                    set_x(owner._nv_data(y), self.nx)
                get_z(gout, self.nz)
                return -1 if owner.failure else 0

        self._solver = _Solver(
            nx=st.nx, nz=st.nz, get_x=get_x, set_x=set_x, get_dx=get_dx, get_z=get_z,
            get_nominals=nominals, set_time=set_time, input=None, startTime=p.t,
            relativeTolerance=rtol, maxNumSteps=100_000,
        )
        self._tret = ctypes.c_double(0.0)
        self._roots = np.zeros(max(st.nz, 1), dtype=np.intc)
        self._roots_ptr = self._roots.ctypes.data_as(ctypes.POINTER(ctypes.c_int))

    def _status(self, status: int, what: str) -> None:
        if status > 1 and self.failure is None:
            self.failure = (what, status)

    def _raise_failure(self) -> None:
        what, status = self.failure
        self.failure = None
        self.stepper.plant._fail(what, status)

    def restart(self, t: float) -> None:
        """Re-initialise at ``t`` from the FMU's current states (after an input change or
        an event)."""
        self._solver.reset(t)
        if self.failure:
            self._raise_failure()

    def step(self, t_stop: float) -> tuple[bool, float]:
        """Integrate until ``t_stop`` or a root; returns ``(root found, time reached)``."""
        s = self._solver
        self._set_stop(s.cvode_mem, t_stop)
        if not s.discrete:
            s.get_x(s.px, s.nx)
        flag = self._cvode_fn(s.cvode_mem, t_stop, s.x, ctypes.byref(self._tret), self._normal)
        if self.failure:
            self._raise_failure()
        if flag < 0:
            info = s.error_info or ("?", "?", "?", "?")
            p = self.stepper.plant
            raise FmuError(f"{p.path}: CVode failed at t = {self._tret.value!r} s (flag {flag}, "
                           f"{info[1]}: {info[3]}){p._log_tail()}")
        t = self._tret.value
        if not s.discrete:
            s.set_x(s.px, s.nx)
        s.set_time(t)
        if self.failure:
            self._raise_failure()
        root = flag == self._root_return
        if root and s.nz:
            self._root_info(s.cvode_mem, self._roots_ptr)
        return root, t

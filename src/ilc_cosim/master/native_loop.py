"""The compiled trial loop: one C call runs a whole trial against an FMU.

The per-step work (read the outputs, compute the error and its rate, evaluate the law's
per-step part generated from its CasADi definition, set the inputs, doStep) runs in C
and calls the FMU's own FMI 2.0 / 3.0 functions, so Python is entered once per trial.
It performs the same floating-point operations in the same order as the Python loop
in :mod:`ilc_cosim.master.trial` (both compiled with ``-ffp-contract=off``), so the two agree
bit for bit.
"""

from __future__ import annotations

import ctypes
from importlib import resources

import casadi as ca
import numpy as np

from ilc_cosim.master.compiled import compile_c, generate_c

__all__ = ["CompiledTrialLoop", "STAGES"]

STAGES = {1: "reading the outputs", 2: "setting the inputs", 3: "doStep",
          4: "doStep (the FMU set terminateSimulation)"}

_P = ctypes.c_void_p
_ARGTYPES = [
    ctypes.c_int, _P, _P, _P, _P,           # fmi_version, comp, set, get, doStep
    _P, ctypes.c_long, _P, ctypes.c_long,  # vr_in, n_in, vr_out, n_out
    ctypes.c_long, ctypes.c_int, ctypes.c_long, ctypes.c_double,  # n, has_vel, n_samples, dt
    _P, _P, _P,                            # r, rd, u_ff
    _P, _P, _P, _P, _P, _P,                # y, u, e, de, kp, kd
    _P, _P, _P,                            # t_reached, stage, k_failed
]


class CompiledTrialLoop:
    """A trial loop compiled for one law's per-step function.

    Parameters
    ----------
    law_step : casadi.Function
        ``(u_ff, e, de) -> (u, kp, kd)`` (``LearningLaw.step_function(n)``).

    Raises
    ------
    BuildError
        If there is no C compiler or compilation fails.
    """

    def __init__(self, law_step: ca.Function) -> None:
        name = law_step.name()
        loop = resources.files("ilc_cosim.master").joinpath("templates", "trial_loop.c").read_text()
        lib_path = compile_c(
            f"trial_{name}",
            {"law.c": generate_c(law_step), "trial_loop.c": loop},
            "trial_loop.c",
            flags=('-DLAW_SOURCE="law.c"', f"-DLAW_NAME={name}", f"-DLAW_WORK={name}_work"),
        )
        self._lib = ctypes.CDLL(str(lib_path))
        self._fn = self._lib.ilc_trial
        self._fn.argtypes = _ARGTYPES
        self._fn.restype = ctypes.c_int
        self._t = ctypes.c_double()
        self._stage = ctypes.c_int()
        self._k = ctypes.c_long()

    def run(
        self,
        iface,
        *,
        n: int,
        has_velocity: bool,
        dt: float,
        r: np.ndarray,
        rd: np.ndarray,
        buffers: dict[str, np.ndarray],
    ) -> tuple[float, tuple[str, int] | None]:
        """Run one trial from the FMU's current (reset) state.

        Returns
        -------
        t_reached : float
            Communication time the FMU reached, s.
        failure : (str, int) or None
            What failed and the FMI status, or None.
        """
        b = buffers
        status = self._fn(
            iface.fmi_version, iface.component, iface.set_real, iface.get_real,
            iface.do_step, ctypes.addressof(iface.vr_in), iface.n_in,
            ctypes.addressof(iface.vr_out), iface.n_out, n, int(has_velocity), r.shape[0], dt,
            r.ctypes.data, rd.ctypes.data, b["u_ff"].ctypes.data,
            b["y"].ctypes.data, b["u"].ctypes.data, b["e"].ctypes.data, b["de"].ctypes.data,
            b["kp"].ctypes.data, b["kd"].ctypes.data,
            ctypes.addressof(self._t), ctypes.addressof(self._stage), ctypes.addressof(self._k),
        )
        t = self._t.value
        stage = self._stage.value
        if stage == 0:
            return t, None
        what = STAGES[stage]
        if stage == 3:
            what = f"doStep from t = {t!r} s to t = {t + dt!r} s"
        elif stage == 4:
            what = f"doStep from t = {t!r} s (the FMU set terminateSimulation)"
        return t, (what, status)

"""A :class:`~ilc_cosim.plants.Plant` backed by any FMI 2.0 / 3.0 co-simulation FMU (fmpy).

Names are mapped to value references once, in the constructor. The per-step calls
(:meth:`FmuPlant.step`, :meth:`FmuPlant.read`) go straight to the FMU's C functions with
preallocated ctypes arrays and numpy buffers: nothing is allocated and nothing is looked
up by name.
"""

from __future__ import annotations

import ctypes
import difflib
import hashlib
import shutil
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ilc_cosim.exceptions import ConfigError, FmuError
from ilc_cosim.plants.archive import ArchiveLimits, safe_extract
from ilc_cosim.plants.fmu_handles import (
    FmuState,
    NativeInterface,
    read_cosimulation_description,
    status_name,
)

__all__ = ["FmuPlant", "FmuState", "NativeInterface"]  # the last two re-exported

_REAL_TYPES = {"Real", "Float64"}
_INT_TYPES = {"Integer", "Int32"}
_DOUBLE_P = ctypes.POINTER(ctypes.c_double)


def _bound(value: Any, default: float) -> float:
    try:
        return float(value) if value is not None else default
    except (TypeError, ValueError):
        return default


def _check_range(path: Path, kind: str, var: Any, value: float) -> None:
    """A parameter / start value must be finite and inside the variable's declared
    ``min`` / ``max`` (modelDescription.xml)."""
    try:
        fval = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{path}: {kind} {var.name!r}: expected a number, got {value!r}"
                          ) from None
    if not np.isfinite(fval):
        raise ConfigError(f"{path}: {kind} {var.name!r}: expected a finite number, got {fval}")
    lo, hi = _bound(var.min, -np.inf), _bound(var.max, np.inf)
    if not lo <= fval <= hi:
        raise ConfigError(f"{path}: {kind} {var.name!r}: expected a value in [{lo:g}, {hi:g}] "
                          f"(declared in modelDescription.xml), got {fval:g}")


class FmuPlant:
    """A plant stepped through an FMI 2.0 or 3.0 co-simulation FMU.

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file.
    inputs : sequence of str
        FMU input variables (Real / Float64, causality input), in the order of the
        ``u`` vectors given to :meth:`step`.
    outputs : sequence of str
        FMU variables (Real / Float64) to read, in the order :meth:`read` writes them.
    velocity_of : Mapping[str, str] or None
        Position-output -> velocity-output pairs (names among ``outputs``).
    parameters : Mapping[str, float] or None
        Values set by name before initialisation (and again after every reset);
        Real/Float64 or Integer/Int32 variables.
    start_values : Mapping[str, float] or None
        Start values set by name before initialisation, e.g. ``{"q1_0": 0.3}``.
    instance_name : str
        FMI instance name.
    limits : ArchiveLimits or None
        Limits the archive must respect before anything is extracted (default: the
        constants of :mod:`ilc_cosim.plants.archive`).

    Attributes
    ----------
    input_limits : (ndarray, ndarray)
        ``min`` and ``max`` of each input from the model description (-inf / inf where
        none is declared).

    Raises
    ------
    FmuError
        If the file is not an FMU, is FMI 1.0 or model-exchange-only, or a name is
        unknown or of the wrong type; the message names the file.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        inputs: Sequence[str],
        outputs: Sequence[str],
        velocity_of: Mapping[str, str] | None = None,
        parameters: Mapping[str, float] | None = None,
        start_values: Mapping[str, float] | None = None,
        instance_name: str = "ilc",
        limits: ArchiveLimits | None = None,
    ) -> None:
        self.path = Path(path)
        self._limits = limits
        self._fmu: Any = None
        self._unzip_dir: Path | None = None
        self._states: dict[int, FmuState] = {}
        self._closed = False
        md, self._cs_attrs = read_cosimulation_description(self.path, limits)
        self.model_description = md
        self.fmi_version = 2 if md.fmiVersion == "2.0" else 3
        self.model_name: str = md.modelName
        self._vars = {v.name: v for v in md.modelVariables}
        self.input_names = tuple(inputs)
        self.output_names = tuple(outputs)
        in_vars = [self._variable(n, "input", real=True) for n in self.input_names]
        for v in in_vars:
            if v.causality != "input":
                raise FmuError(f"{self.path}: variable {v.name!r} is not an input "
                               f"(causality {v.causality!r})")
        self.input_limits = (np.array([_bound(v.min, -np.inf) for v in in_vars]),
                             np.array([_bound(v.max, np.inf) for v in in_vars]))
        out_vars = [self._variable(n, "output", real=True) for n in self.output_names]
        self.velocity_of = dict(velocity_of or {})
        for pos, vel in self.velocity_of.items():
            for n in (pos, vel):
                if n not in self.output_names:
                    raise FmuError(f"{self.path}: velocity_of names {n!r}, which is not among "
                                   f"the outputs ({', '.join(self.output_names)})")
        self._settings: list[tuple[Any, float]] = []
        for kind, values in (("parameter", parameters), ("start value", start_values)):
            for name, value in (values or {}).items():
                var = self._variable(name, kind, real=False)
                if var.type not in _REAL_TYPES | _INT_TYPES:
                    raise FmuError(f"{self.path}: {kind} {name!r} has type {var.type}; "
                                   "expected a Real/Float64 or Integer/Int32 variable")
                _check_range(self.path, kind, var, value)
                self._settings.append((var, value))
        self.checksum = hashlib.sha256(self.path.read_bytes()).hexdigest()
        self.t = 0.0
        self._log: deque[str] = deque(maxlen=20)
        n_in, n_out = len(in_vars), len(out_vars)
        self._vr_in = (ctypes.c_uint * max(n_in, 1))(*[v.valueReference for v in in_vars])
        self._vr_out = (ctypes.c_uint * max(n_out, 1))(*[v.valueReference for v in out_vars])
        self._n_in, self._n_out = n_in, n_out
        self._u_buf = np.zeros(max(n_in, 1))
        self._y_buf = np.zeros(max(n_out, 1))
        self._u_ptr = self._u_buf.ctypes.data_as(_DOUBLE_P)
        self._y_ptr = self._y_buf.ctypes.data_as(_DOUBLE_P)
        self._y_view = self._y_buf[:n_out]
        self._u_view = self._u_buf[:n_in]
        try:
            self._load(instance_name)
            self._initialise()
        except BaseException:
            self.close()
            raise

    # -- set-up ----------------------------------------------------------------------
    def _variable(self, name: str, kind: str, *, real: bool) -> Any:
        var = self._vars.get(name)
        if var is None:
            lower: dict[str, list[str]] = {}
            for n in self._vars:
                lower.setdefault(n.lower(), []).append(n)
            close = [n for key in difflib.get_close_matches(name.lower(), list(lower), n=3)
                     for n in lower[key]]
            hint = f"; close matches: {', '.join(close)}" if close else ""
            if len(self._vars) <= 30:
                hint += f" (variables: {', '.join(self._vars)})"
            raise FmuError(f"{self.path}: no variable named {name!r} (wanted as {kind}){hint}")
        if real and var.type not in _REAL_TYPES:
            raise FmuError(f"{self.path}: {kind} {name!r} has type {var.type}; "
                           "expected a Real (FMI 2) / Float64 (FMI 3) variable")
        return var

    def _load(self, instance_name: str) -> None:
        md = self.model_description
        self._unzip_dir = safe_extract(self.path, self._limits)
        kwargs = dict(guid=md.guid, unzipDirectory=str(self._unzip_dir),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)
        try:
            if self.fmi_version == 2:
                from fmpy.fmi2 import FMU2Slave

                self._fmu = FMU2Slave(**kwargs)
            else:
                from fmpy.fmi3 import FMU3Slave

                self._fmu = FMU3Slave(**kwargs)
        except Exception as exc:
            raise FmuError(f"{self.path}: cannot load the FMU's shared library: {exc}") from exc
        self._instantiate()
        dll = self._fmu.dll
        p = "fmi2" if self.fmi_version == 2 else "fmi3"
        real = "Real" if self.fmi_version == 2 else "Float64"
        self._c_set_real = getattr(dll, f"{p}Set{real}")
        self._c_get_real = getattr(dll, f"{p}Get{real}")
        self._c_do_step = getattr(dll, f"{p}DoStep")
        if self.fmi_version == 3:
            self._flags = [ctypes.c_bool(False) for _ in range(3)]
            self._last_time = ctypes.c_double(0.0)
            self._flag_ptrs = [ctypes.pointer(f) for f in self._flags]
            self._last_ptr = ctypes.pointer(self._last_time)

    def _on_log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        text = (message or b"").decode("utf-8", "replace")
        self._log.append(f"[{status_name(status)}] {text}")

    def _instantiate(self) -> None:
        fmu = self._fmu
        try:
            if self.fmi_version == 2:
                from fmpy import calloc, free
                from fmpy.fmi2 import (
                    fmi2CallbackAllocateMemoryTYPE,
                    fmi2CallbackFreeMemoryTYPE,
                    fmi2CallbackFunctions,
                    fmi2CallbackLoggerTYPE,
                )

                cb = fmi2CallbackFunctions()
                cb.logger = fmi2CallbackLoggerTYPE(
                    lambda env, name, status, cat, msg: self._on_log(status, cat, msg))
                cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
                cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
                try:
                    from fmpy.logging import addLoggerProxy

                    addLoggerProxy(ctypes.byref(cb))
                except Exception:  # pragma: no cover - formatting proxy is optional
                    pass
                self._callbacks = cb
                fmu.instantiate(callbacks=cb)
            else:
                fmu.instantiate(
                    logMessage=lambda env, status, cat, msg: self._on_log(status, cat, msg))
        except Exception as exc:
            raise FmuError(f"{self.path}: instantiation failed: {exc}{self._log_tail()}") from exc
        self._comp = fmu.component

    def _apply_settings(self) -> None:
        for var, value in self._settings:
            try:
                if var.type in _REAL_TYPES:
                    (self._fmu.setReal if self.fmi_version == 2 else self._fmu.setFloat64)(
                        [var.valueReference], [float(value)])
                else:
                    (self._fmu.setInteger if self.fmi_version == 2 else self._fmu.setInt32)(
                        [var.valueReference], [int(value)])
            except Exception as exc:
                raise FmuError(f"{self.path}: setting {var.name!r} = {value!r} failed: "
                               f"{exc}{self._log_tail()}") from exc

    def _initialise(self) -> None:
        fmu = self._fmu
        try:
            if self.fmi_version == 2:
                fmu.setupExperiment(startTime=0.0)
                self._apply_settings()
                fmu.enterInitializationMode()
            else:
                self._apply_settings()
                fmu.enterInitializationMode(startTime=0.0)
            fmu.exitInitializationMode()
        except FmuError:
            raise
        except Exception as exc:
            raise FmuError(f"{self.path}: initialisation failed: {exc}{self._log_tail()}") from exc
        self.t = 0.0

    def _log_tail(self) -> str:
        return ("; FMU log: " + " | ".join(self._log)) if self._log else ""

    # -- Plant protocol --------------------------------------------------------------
    def reset(self) -> None:
        """Return to t = 0 with the configured parameters and start values.

        Uses the FMU's reset; when that fails, frees and re-instantiates the FMU.
        """
        self._check_open()
        try:
            self._fmu.reset()
        except Exception:
            try:
                self._fmu.terminate()
            except Exception:  # noqa: S110 - the instance is discarded anyway
                pass
            self._free_states()
            free = getattr(self._fmu, f"fmi{self.fmi_version}FreeInstance")
            free(self._comp)
            self._fmu.component = None
            self._instantiate()
        self._initialise()

    def read(self, out: np.ndarray) -> None:
        """Write the current outputs into ``out`` (shape ``(n_outputs,)``), in place."""
        if self.fmi_version == 2:
            status = self._c_get_real(self._comp, self._vr_out, self._n_out, self._y_ptr)
        else:
            status = self._c_get_real(self._comp, self._vr_out, self._n_out, self._y_ptr,
                                      self._n_out)
        if status > 1:
            self._fail("reading the outputs", status)
        np.copyto(out, self._y_view)

    def set_inputs(self, u: np.ndarray) -> None:
        """Set the inputs to ``u`` without stepping (e.g. before a directional derivative)."""
        np.copyto(self._u_view, u)
        if self.fmi_version == 2:
            status = self._c_set_real(self._comp, self._vr_in, self._n_in, self._u_ptr)
        else:
            status = self._c_set_real(self._comp, self._vr_in, self._n_in, self._u_ptr,
                                      self._n_in)
        if status > 1:
            self._fail("setting the inputs", status)

    def get_real(self, names: Sequence[str]) -> np.ndarray:
        """Current values of the Real/Float64 variables ``names`` (not for the hot path)."""
        self._check_open()
        vrs = [self._variable(n, "variable", real=True).valueReference for n in names]
        try:
            values = (self._fmu.getReal(vrs) if self.fmi_version == 2
                      else self._fmu.getFloat64(vrs))
        except Exception as exc:
            raise FmuError(f"{self.path}: reading {', '.join(names)} failed: {exc}") from exc
        return np.asarray(values, dtype=float)

    def step(self, u: np.ndarray, dt: float) -> None:
        """Apply ``u`` (held constant) and advance by ``dt`` seconds with one doStep."""
        self.set_inputs(u)
        if self.fmi_version == 2:
            status = self._c_do_step(self._comp, self.t, dt, 1)
        else:
            fp = self._flag_ptrs
            status = self._c_do_step(self._comp, self.t, dt, True, fp[0], fp[1], fp[2],
                                     self._last_ptr)
            if status <= 1 and self._flags[1].value:
                self._fail(f"doStep from t = {self.t!r} s (the FMU set terminateSimulation)",
                           status)
        if status > 1:
            self._fail(f"doStep from t = {self.t!r} s to t = {self.t + dt!r} s", status)
        self.t += dt

    def native_interface(self) -> NativeInterface:
        """Addresses of the FMI functions and buffers, for a loop compiled to C.

        The addresses are valid until :meth:`close` (or a re-instantiation in
        :meth:`reset`: fetch them again after every reset).
        """
        self._check_open()

        def addr(fn: Any) -> int:
            return ctypes.cast(fn, ctypes.c_void_p).value or 0

        return NativeInterface(
            fmi_version=self.fmi_version,
            component=ctypes.cast(self._comp, ctypes.c_void_p).value or 0,
            set_real=addr(self._c_set_real),
            get_real=addr(self._c_get_real),
            do_step=addr(self._c_do_step),
            vr_in=self._vr_in,
            vr_out=self._vr_out,
            n_in=self._n_in,
            n_out=self._n_out,
        )

    def finish_native(self, t: float, failure: tuple[str, int] | None = None) -> None:
        """Record the time reached by a compiled loop; raise its failure as FmuError.

        Parameters
        ----------
        t : float
            Communication time the FMU reached, s.
        failure : (str, int) or None
            What failed (e.g. ``"doStep from t = 1.0 s"``) and the FMI status.
        """
        self.t = t
        if failure is not None:
            self._fail(*failure)

    def _fail(self, what: str, status: int) -> None:
        raise FmuError(f"{self.path}: {what} failed at t = {self.t!r} s with FMI status "
                       f"{status} ({status_name(status)}){self._log_tail()}")

    # -- extras ----------------------------------------------------------------------
    def get_state(self) -> FmuState:
        """Snapshot the FMU's complete state (requires ``canGetAndSetFMUstate``)."""
        self._check_open()
        self._require("canGetAndSetFMUstate", "canGetAndSetFMUState", "getting the FMU state")
        try:
            ptr = (self._fmu.getFMUstate() if self.fmi_version == 2
                   else self._fmu.getFMUState())
        except Exception as exc:
            raise FmuError(f"{self.path}: getting the FMU state failed: {exc}") from exc
        state = FmuState(ptr, self.t, id(self))
        self._states[id(state)] = state
        return state

    def free_state(self, state: FmuState) -> None:
        """Release a snapshot taken by :meth:`get_state` (idempotent for this plant)."""
        if self._states.pop(id(state), None) is None or self._closed:
            return
        try:
            if self.fmi_version == 2:
                self._fmu.freeFMUstate(state.pointer)
            else:
                self._fmu.freeFMUState(state.pointer)
        except Exception as exc:
            raise FmuError(f"{self.path}: freeing the FMU state failed: {exc}") from exc

    def set_state(self, state: FmuState) -> None:
        """Restore a snapshot taken by :meth:`get_state` of this plant."""
        self._check_open()
        if (not isinstance(state, FmuState) or state.owner != id(self)
                or self._states.get(id(state)) is not state):
            raise FmuError(f"{self.path}: set_state needs a live state from this plant's get_state")
        try:
            if self.fmi_version == 2:
                self._fmu.setFMUstate(state.pointer)
            else:
                self._fmu.setFMUState(state.pointer)
        except Exception as exc:
            raise FmuError(f"{self.path}: setting the FMU state failed: {exc}") from exc
        self.t = state.time

    def directional_derivative(
        self, unknowns: Sequence[str], knowns: Sequence[str], seed: Sequence[float] | np.ndarray
    ) -> np.ndarray:
        """Directional derivative ``sum_j d unknown_i / d known_j * seed_j`` at the current point.

        Parameters
        ----------
        unknowns : sequence of str
            Names of the differentiated variables (e.g. outputs, ``der(q1)``).
        knowns : sequence of str
            Names of the variables differentiated with respect to (inputs, states).
        seed : array_like
            One value per known.

        Returns
        -------
        numpy.ndarray
            One value per unknown.
        """
        self._check_open()
        self._require("providesDirectionalDerivative", "providesDirectionalDerivatives",
                      "directional derivatives")
        seed = np.asarray(seed, dtype=float).ravel()
        if seed.shape != (len(knowns),):
            raise FmuError(f"{self.path}: seed has {seed.size} entries, expected {len(knowns)} "
                           "(one per known)")
        vu = [self._variable(n, "unknown", real=True).valueReference for n in unknowns]
        vk = [self._variable(n, "known", real=True).valueReference for n in knowns]
        try:
            res = self._fmu.getDirectionalDerivative(vu, vk, list(seed))
        except Exception as exc:
            raise FmuError(f"{self.path}: directional derivative failed: "
                           f"{exc}{self._log_tail()}") from exc
        return np.array(res, dtype=float)

    def _require(self, fmi2_attr: str, fmi3_attr: str, what: str) -> None:
        attr = fmi2_attr if self.fmi_version == 2 else fmi3_attr
        if self._cs_attrs.get(attr, "false") not in ("true", "1"):
            raise FmuError(f"{self.path}: the FMU does not support {what} ({attr} is not true)")

    def _check_open(self) -> None:
        if self._closed:
            raise FmuError(f"{self.path}: the plant is closed")

    def _free_states(self) -> None:
        for s in self._states.values():
            try:
                if self.fmi_version == 2:
                    self._fmu.freeFMUstate(s.pointer)
                else:
                    self._fmu.freeFMUState(s.pointer)
            except Exception:  # noqa: S110 - best effort while releasing
                pass
        self._states.clear()

    def close(self) -> None:
        """Terminate and free the FMU instance and delete the extracted files (idempotent)."""
        if self._closed:
            return
        self._closed = True
        fmu = self._fmu
        if fmu is not None and getattr(fmu, "component", None):
            self._free_states()
            try:
                fmu.terminate()
            except Exception:  # noqa: S110 - best effort while releasing
                pass
            try:
                fmu.freeInstance()
            except Exception:  # noqa: S110
                pass
        elif fmu is not None:
            try:
                fmu.freeLibrary()
            except Exception:  # noqa: S110
                pass
        self._fmu = None
        if self._unzip_dir is not None:
            shutil.rmtree(self._unzip_dir, ignore_errors=True)
            self._unzip_dir = None

    def __enter__(self) -> FmuPlant:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - safety net
        try:
            self.close()
        except Exception:
            pass

"""A :class:`~ilc_cosim.plants.Plant` backed by any FMI 2.0 / 3.0 FMU (fmpy), co-simulation
or model exchange.

Names are mapped to value references once, in the constructor
(:mod:`ilc_cosim.plants.fmu_variables`: types, FMI 3 arrays, scales, causality). The
per-step calls (:meth:`FmuPlant.step`, :meth:`FmuPlant.read`) go straight to the FMU's C
functions with preallocated ctypes arrays and numpy buffers: nothing is allocated and
nothing is looked up by name. A model-exchange FMU is integrated between communication
points by :mod:`ilc_cosim.plants.model_exchange`.
"""

from __future__ import annotations

import ctypes
import hashlib
import shutil
from collections import deque
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ilc_cosim.exceptions import ConfigError, FmuError
from ilc_cosim.plants.archive import ArchiveLimits, safe_extract
from ilc_cosim.plants.closing import ClosesOnExit
from ilc_cosim.plants.fmu_extras import FmuExtras
from ilc_cosim.plants.fmu_handles import (
    FmuState,
    NativeInterface,
    read_fmu_description,
    status_name,
)
from ilc_cosim.plants.fmu_parameters import ParameterValue, resolve_parameter, set_parameter
from ilc_cosim.plants.fmu_variables import SignalBus, resolve_signals

__all__ = ["FmuPlant", "FmuState", "NativeInterface"]  # the last two re-exported

_REAL_TYPES = {"Real", "Float64"}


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


class FmuPlant(FmuExtras, ClosesOnExit):
    """A plant stepped through an FMI 2.0 or 3.0 FMU: co-simulation (one ``doStep`` per
    communication step) or model exchange (integrated by the master, see
    :mod:`ilc_cosim.plants.model_exchange`).

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file.
    inputs : sequence of str
        FMU input variables (causality input), in the order of the ``u`` vectors given to
        :meth:`step`: scalars, FMI 3 array elements (``"u[2]"``, 1-based) or whole arrays
        (``"u"``: all elements, row-major). Types: Float64/Real, Float32, Int32/Integer,
        Int64, Boolean (conversion rules in :mod:`ilc_cosim.plants.fmu_variables`).
    outputs : sequence of str
        FMU variables to read, in the order :meth:`read` writes them (causality output;
        a local variable, e.g. a continuous state, with an :class:`FmuWarning`).
    velocity_of : Mapping[str, str] or None
        Position-output -> velocity-output pairs (names among ``outputs``).
    parameters : Mapping[str, float or sequence] or None
        Values set by name before initialisation (and again after every reset): numbers
        for scalars and elements, row-major lists for arrays; any numeric or Boolean type.
        FMI 3 structural parameters (e.g. an array size) are set in Configuration Mode.
    start_values : Mapping[str, float or sequence] or None
        Start values set by name before initialisation, e.g. ``{"q1_0": 0.3}``.
    scales : Mapping[str, float] or None
        Scale per input or output name (default 1): the FMU receives ``scale * u``; the
        master sees ``scale * y``. ``-1`` turns a negative-gain plant into a positive one.
    interface : {"auto", "co_simulation", "model_exchange"}
        ``"auto"``: co-simulation if the FMU offers it, else model exchange.
    solver : {"cvode", "rk4", "euler"}
        Model exchange only: CVode (adaptive BDF, ``rtol``) or ``n_substeps`` fixed steps.
    n_substeps : int
        Model exchange, fixed-step solvers: substeps per communication step.
    rtol : float
        Model exchange, CVode: relative tolerance.
    instance_name : str
        FMI instance name.
    limits : ArchiveLimits or None
        Limits the archive must respect before anything is extracted (default: the
        constants of :mod:`ilc_cosim.plants.archive`).

    Attributes
    ----------
    input_limits : (ndarray, ndarray)
        ``min`` and ``max`` of each input signal in master units (declared limits divided
        by the scale; -inf / inf where none is declared).
    interface : str
        ``"co_simulation"`` or ``"model_exchange"``.

    Raises
    ------
    FmuError
        If the file is not an FMU, is FMI 1.0, lacks the requested interface, or a name
        is unknown, of an unsupported type or of the wrong causality; the message names
        the file and the variable.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        inputs: Sequence[str],
        outputs: Sequence[str],
        velocity_of: Mapping[str, str] | None = None,
        parameters: Mapping[str, Any] | None = None,
        start_values: Mapping[str, Any] | None = None,
        scales: Mapping[str, float] | None = None,
        interface: str = "auto",
        solver: str = "cvode",
        n_substeps: int = 10,
        rtol: float = 1e-8,
        instance_name: str = "ilc",
        limits: ArchiveLimits | None = None,
    ) -> None:
        self.path = Path(path)
        self._limits = limits
        self._fmu: Any = None
        self._unzip_dir: Path | None = None
        self._states: dict[int, FmuState] = {}
        self._closed = False
        md, self.interface, self._attrs = read_fmu_description(self.path, limits, interface)
        self.model_description = md
        self.fmi_version = 2 if md.fmiVersion == "2.0" else 3
        self.model_name: str = md.modelName
        self._vars = {v.name: v for v in md.modelVariables}
        given = {**dict(start_values or {}), **dict(parameters or {})}
        scales = dict(scales or {})
        unknown = [n for n in scales if n not in set(inputs) | set(outputs)]
        if unknown:
            raise FmuError(f"{self.path}: scale given for {unknown[0]!r}, which is neither a "
                           "mapped input nor a mapped output")
        self._in_signals = resolve_signals(inputs, self._vars, direction="input",
                                           parameters=given, scales=scales, path=self.path)
        self._out_signals = resolve_signals(outputs, self._vars, direction="output",
                                            parameters=given, scales=scales, path=self.path)
        self.input_names = tuple(s.name for s in self._in_signals)
        self.output_names = tuple(s.name for s in self._out_signals)
        self.velocity_of = dict(velocity_of or {})
        for pos, vel in self.velocity_of.items():
            for n in (pos, vel):
                if n not in self.output_names:
                    raise FmuError(f"{self.path}: velocity_of names {n!r}, which is not among "
                                   f"the outputs ({', '.join(self.output_names)})")
        self._settings: list[ParameterValue] = []
        for kind, values in (("parameter", parameters), ("start value", start_values)):
            for name, value in (values or {}).items():
                setting = resolve_parameter(name, value, self._vars, given, kind, self.path)
                for v in setting.values:
                    _check_range(self.path, kind, setting.variable, v)
                self._settings.append(setting)
        self.checksum = hashlib.sha256(self.path.read_bytes()).hexdigest()
        self.t = 0.0
        self._log: deque[str] = deque(maxlen=20)
        self._me = None
        if self.interface == "model_exchange":
            from ilc_cosim.plants.model_exchange import ModelExchangeStepper

            self._me = ModelExchangeStepper(self, solver=solver, n_substeps=n_substeps,
                                            rtol=rtol)
        try:
            self._load(instance_name)
            self._in = SignalBus(self._in_signals, self.fmi_version, self._fmu.dll, setter=True)
            self._out = SignalBus(self._out_signals, self.fmi_version, self._fmu.dll,
                                  setter=False)
            self.input_limits = self._in.limits()
            self._initialise()
        except BaseException:
            self.close()
            raise

    @property
    def scales(self) -> dict[str, float]:
        """Scale of every mapped signal (1.0 where none was given)."""
        return {s.name: s.scale for s in (*self._in_signals, *self._out_signals)}

    # -- set-up ----------------------------------------------------------------------
    def _variable(self, name: str, kind: str, *, real: bool) -> Any:
        var = self._vars.get(name)
        if var is None:
            from ilc_cosim.plants.fmu_variables import _unknown

            raise _unknown(name, self._vars, kind, self.path)
        if real and var.type not in _REAL_TYPES:
            raise FmuError(f"{self.path}: {kind} {name!r} has type {var.type}; "
                           "expected a Real (FMI 2) / Float64 (FMI 3) variable")
        if real and getattr(var, "dimensions", None):
            raise FmuError(f"{self.path}: {kind} {name!r} is an array; expected a scalar")
        return var

    def _load(self, instance_name: str) -> None:
        md = self.model_description
        self._unzip_dir = safe_extract(self.path, self._limits)
        me = self.interface == "model_exchange"
        element = md.modelExchange if me else md.coSimulation
        kwargs = dict(guid=md.guid, unzipDirectory=str(self._unzip_dir),
                      modelIdentifier=element.modelIdentifier, instanceName=instance_name)
        try:
            if self.fmi_version == 2:
                from fmpy.fmi2 import FMU2Model, FMU2Slave

                self._fmu = (FMU2Model if me else FMU2Slave)(**kwargs)
            else:
                from fmpy.fmi3 import FMU3Model, FMU3Slave

                self._fmu = (FMU3Model if me else FMU3Slave)(**kwargs)
        except Exception as exc:
            raise FmuError(f"{self.path}: cannot load the FMU's shared library: {exc}") from exc
        self._instantiate()
        dll = self._fmu.dll
        p = "fmi2" if self.fmi_version == 2 else "fmi3"
        real = "Real" if self.fmi_version == 2 else "Float64"
        self._c_set_real = getattr(dll, f"{p}Set{real}")
        self._c_get_real = getattr(dll, f"{p}Get{real}")
        self._c_do_step = None if me else getattr(dll, f"{p}DoStep")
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

    def _apply_settings(self, structural: bool) -> None:
        for p in self._settings:
            if p.structural != structural:
                continue
            try:
                set_parameter(self._fmu, self.fmi_version, p)
            except Exception as exc:
                raise FmuError(f"{self.path}: setting {p.name!r} = {list(p.values)!r} "
                               f"({p.variable.type}, causality {p.variable.causality!r}) "
                               f"failed: {exc}{self._log_tail()}") from exc

    def _configure(self) -> None:
        """FMI 3 structural parameters: set in Configuration Mode (after instantiation)."""
        if not any(p.structural for p in self._settings):
            return
        if self.fmi_version == 2:  # pragma: no cover - FMI 2 has no structural parameters
            self._apply_settings(True)
            return
        try:
            self._fmu.enterConfigurationMode()
            self._apply_settings(True)
            self._fmu.exitConfigurationMode()
        except FmuError:
            raise
        except Exception as exc:
            raise FmuError(f"{self.path}: Configuration Mode failed: {exc}"
                           f"{self._log_tail()}") from exc

    def _initialise(self) -> None:
        fmu = self._fmu
        try:
            self._configure()
            if self.fmi_version == 2:
                fmu.setupExperiment(startTime=0.0)
                self._apply_settings(False)
                fmu.enterInitializationMode()
            else:
                self._apply_settings(False)
                fmu.enterInitializationMode(startTime=0.0)
            fmu.exitInitializationMode()
            self.t = 0.0
            if self._me is not None:
                self._me.start()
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
        self._out.read(self._comp, out, self._fail)

    def set_inputs(self, u: np.ndarray) -> None:
        """Set the inputs to ``u`` without stepping (e.g. before a directional derivative)."""
        self._in.write(self._comp, u, self._fail)

    def get_real(self, names: Sequence[str]) -> np.ndarray:
        """Current values of the scalar Real/Float64 variables ``names`` (not for the hot
        path; no scale applied)."""
        self._check_open()
        vrs = [self._variable(n, "variable", real=True).valueReference for n in names]
        try:
            values = (self._fmu.getReal(vrs) if self.fmi_version == 2
                      else self._fmu.getFloat64(vrs))
        except Exception as exc:
            raise FmuError(f"{self.path}: reading {', '.join(names)} failed: {exc}") from exc
        return np.asarray(values, dtype=float)

    def step(self, u: np.ndarray, dt: float) -> None:
        """Apply ``u`` (held constant) and advance by ``dt`` seconds: one doStep
        (co-simulation) or an integration with event handling (model exchange)."""
        self._in.write(self._comp, u, self._fail)
        if self._me is not None:
            self._me.inputs_changed(u)
            self._me.advance(self.t, dt)
            self.t += dt
            return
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

    @property
    def supports_native(self) -> bool:
        """Whether :meth:`native_interface` can drive this plant from C: co-simulation with
        scalar Float64 inputs and outputs and unit scales only."""
        return self.interface == "co_simulation" and self._in.plain and self._out.plain

    def native_interface(self) -> NativeInterface:
        """Addresses of the FMI functions and buffers, for a loop compiled to C.

        The addresses are valid until :meth:`close` (or a re-instantiation in
        :meth:`reset`: fetch them again after every reset).

        Raises
        ------
        FmuError
            Unless :attr:`supports_native`.
        """
        self._check_open()
        if not self.supports_native:
            raise FmuError(f"{self.path}: no native interface for a model-exchange FMU or a "
                           "mapping with arrays, non-Float64 types or scales")

        def addr(fn: Any) -> int:
            return ctypes.cast(fn, ctypes.c_void_p).value or 0

        return NativeInterface(
            fmi_version=self.fmi_version,
            component=ctypes.cast(self._comp, ctypes.c_void_p).value or 0,
            set_real=addr(self._c_set_real),
            get_real=addr(self._c_get_real),
            do_step=addr(self._c_do_step),
            vr_in=self._in.groups[0].vr if self._in.groups else (ctypes.c_uint * 1)(),
            vr_out=self._out.groups[0].vr if self._out.groups else (ctypes.c_uint * 1)(),
            n_in=self._in.n,
            n_out=self._out.n,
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

    def _check_open(self) -> None:
        if self._closed:
            raise FmuError(f"{self.path}: the plant is closed")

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


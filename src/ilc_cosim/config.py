"""Experiment configuration: frozen dataclasses that map one to one onto a TOML file.

Unknown keys, wrong types and inconsistent values are :class:`ConfigError` naming the
key and the file. ``load_experiment(path)`` reads a file; ``paper_experiment()`` returns
the shipped paper experiment (``ilc_cosim/data/paper.toml``).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning import (
    MODEL_BASED_KINDS,
    FixedGains,
    LearningLaw,
    ModelBasedUpdate,
    QFilter,
    SelfLearningGains,
)
from ilc_cosim.learning.gains import as_gain_tuple
from ilc_cosim.reference import Reference, time_grid

__all__ = [
    "AnalysisConfig",
    "PlantConfig",
    "TrialConfig",
    "StopConfig",
    "OutputConfig",
    "ExperimentConfig",
    "load_experiment",
    "read_toml",
    "check_keys",
    "parse_experiment",
    "paper_experiment",
    "paper_literal_experiment",
    "builtin_experiment",
    "resolve_experiment",
    "BUILTIN_EXPERIMENTS",
    "PAPER_TOML",
]

PAPER_TOML = "paper.toml"
_MAX_ITERATIONS = 100_000
_MAX_SAMPLES = 10_000_000
_MAX_NAMES = 1000
#: names the built-in arm uses when a ``model`` plant leaves them out
_ARM_NAMES = {
    "inputs": ("tau1", "tau2", "tau3"),
    "outputs": ("q1", "q2", "q3"),
    "velocities": ("qd1", "qd2", "qd3"),
    "monitor": ("x", "y"),
}
_INTERFACES = ("auto", "co_simulation", "model_exchange")
_SOLVERS = ("cvode", "rk4", "euler")


@dataclass(frozen=True)
class PlantConfig:
    """Which plant, and how its variables map onto the learning problem.

    Parameters
    ----------
    model : str or None
        A built-in model (``"robot3r"``); exclusive with ``fmu``.
    fmu : str or None
        Path to any FMI 2.0/3.0 FMU (co-simulation or model exchange). A third-party FMU
        inherits nothing of the built-in arm: ``inputs`` and ``outputs`` are required,
        ``velocities`` and ``monitor`` default to empty.
    ssp : str or None
        Path to an SSP system of FMUs (``.ssp`` archive or ``SystemStructure.ssd``),
        stepped as one plant (:class:`~ilc_cosim.plants.system_plant.SystemPlant`);
        exclusive with ``model`` and ``fmu``. Names are system connectors or
        ``"component.variable"``; ``inputs`` and ``outputs`` are required. A missing
        file named after a built-in system (``arm_with_drives.ssp``) is built on demand.
    master : {"gauss_seidel", "jacobi"}
        The fixed-step master of an ``ssp`` system.
    backend : {"fmu", "casadi"}
        For a built-in model: step its generated FMU (default) or the CasADi model.
    fmi_version : int
        FMI version of the generated FMU (2 or 3).
    n_substeps : int
        RK4 substeps per communication step of the built-in model, or fixed substeps of
        the ``rk4`` / ``euler`` solver of a model-exchange FMU.
    inputs : tuple of str or None
        Input variables the law drives (one per tracked output). ``None``: the arm's
        ``tau1..tau3`` for a built-in model; required for an FMU.
    outputs : tuple of str or None
        Tracked output variables, in the order of ``inputs`` (``None``: ``q1..q3`` for a
        built-in model; required for an FMU).
    velocities : tuple of str or None
        Output variables that are the rates of ``outputs`` (empty: finite differences;
        ``None``: ``qd1..qd3`` for a built-in model, empty for an FMU).
    monitor : tuple of str or None
        Further outputs with a reference that are measured but not learned (``None``:
        tip ``x, y`` for a built-in model, empty for an FMU).
    scales : Mapping[str, float]
        Scale per mapped input or output name (default 1): the plant receives
        ``scale * u``, the master sees ``scale * y``. ``-1`` on the input learns a plant
        of negative gain.
    interface : {"auto", "co_simulation", "model_exchange"}
        Which FMI interface of an FMU to use (``auto``: co-simulation if offered).
    solver : {"cvode", "rk4", "euler"}
        Integrator of a model-exchange FMU between communication points.
    rtol : float
        Relative tolerance of ``solver = "cvode"``.
    parameters : Mapping[str, float or tuple of float]
        Parameter values by variable name (tuples for FMI 3 arrays, row-major).
    start : Mapping[str, float]
        Start values by variable name (for the built-in model: state names).
    align_start : bool
        Start every trial on the reference (position and rate at t = 0) instead of
        ``start``: the standard remedy for the initial-condition error.
    start_variables : tuple of str
        With ``align_start`` on a third-party FMU: the start-value variables of
        ``outputs`` followed by those of ``velocities``.
    isolated : bool or None
        Run the FMU in a worker process (:class:`~ilc_cosim.master.isolated.IsolatedFmuPlant`):
        a crash, a hang, an ``exit()`` or a memory leak of the FMU ends that law's run
        with a reason instead of killing the master. FMU backends only. Default (None):
        isolated for a third-party FMU (``fmu``), in-process for the project's own FMU
        of a built-in model (which it built, and which is faster in-process).
    timeout : float
        With ``isolated``: seconds a trial (or the FMU's loading) may take before the
        worker is killed and the trial fails.
    input_limits : tuple of float or None
        Actuator limits of the plant, ``|u_i| <= input_limits_i`` (input units, e.g.
        N·m), one value for all inputs or one per input. The master clips the applied
        input into them (and into limits the FMU declares itself, the tighter of the two).
    memory_limit_mb : float
        With ``isolated``: the worker's address-space limit, MB (besides the trial's
        signal buffers); an FMU that allocates beyond it fails.
    """

    model: str | None = "robot3r"
    fmu: str | None = None
    ssp: str | None = None
    master: str = "gauss_seidel"
    backend: str = "fmu"
    fmi_version: int = 2
    n_substeps: int = 1
    inputs: tuple[str, ...] | None = None
    outputs: tuple[str, ...] | None = None
    velocities: tuple[str, ...] | None = None
    monitor: tuple[str, ...] | None = None
    scales: Mapping[str, float] = field(default_factory=dict)
    interface: str = "auto"
    solver: str = "cvode"
    rtol: float = 1e-8
    parameters: Mapping[str, Any] = field(default_factory=dict)
    start: Mapping[str, float] = field(default_factory=dict)
    align_start: bool = False
    start_variables: tuple[str, ...] = ()
    isolated: bool | None = None
    timeout: float = 60.0
    input_limits: tuple[float, ...] | None = None
    memory_limit_mb: float = 2048.0

    def __post_init__(self) -> None:
        if self.isolated is None:  # third-party FMUs are isolated unless asked otherwise
            object.__setattr__(self, "isolated", self.fmu is not None)
        if sum(v is not None for v in (self.model, self.fmu, self.ssp)) != 1:
            raise ConfigError("plant: give exactly one of 'model', 'fmu' or 'ssp'")
        if self.master not in ("gauss_seidel", "jacobi"):
            raise ConfigError(f"plant.master: expected 'gauss_seidel' or 'jacobi', "
                              f"got {self.master!r}")
        if self.ssp is not None and self.isolated:
            raise ConfigError("plant.isolated: a system (ssp) runs its FMUs in-process; "
                              "isolation is for a single FMU")
        third_party = self.model is None
        for key, arm in _ARM_NAMES.items():
            value = getattr(self, key)
            if value is None:
                if third_party and key in ("inputs", "outputs"):
                    raise ConfigError(f"plant.{key}: required for a third-party FMU or "
                                      "system (the built-in arm's names are not inherited)")
                value = () if third_party else arm
            object.__setattr__(self, key, tuple(value))
        self._check_fmu_options()
        if self.backend not in ("fmu", "casadi"):
            raise ConfigError(f"plant.backend: expected 'fmu' or 'casadi', got {self.backend!r}")
        if self.model is None and self.backend != "fmu":
            raise ConfigError("plant.backend: a third-party FMU or system needs backend = 'fmu'")
        if self.fmi_version not in (2, 3):
            raise ConfigError(f"plant.fmi_version: expected 2 or 3, got {self.fmi_version!r}")
        if not isinstance(self.n_substeps, int) or self.n_substeps < 1:
            raise ConfigError(
                f"plant.n_substeps: expected an integer >= 1, got {self.n_substeps!r}"
            )
        if not self.inputs or len(self.inputs) != len(self.outputs):
            raise ConfigError(
                f"plant: expected one input per tracked output, got {len(self.inputs)} "
                f"inputs and {len(self.outputs)} outputs"
            )
        if self.velocities and len(self.velocities) != len(self.outputs):
            raise ConfigError(
                f"plant.velocities: expected {len(self.outputs)} names (one per output) "
                f"or none, got {len(self.velocities)}"
            )
        if not isinstance(self.isolated, bool):
            raise ConfigError(f"plant.isolated: expected true or false, got {self.isolated!r}")
        if self.isolated and self.backend != "fmu":
            raise ConfigError("plant.isolated: only an FMU plant (backend = 'fmu') can be isolated")
        if (isinstance(self.timeout, bool) or not isinstance(self.timeout, (int, float))
                or not (math.isfinite(self.timeout) and self.timeout > 0)):
            raise ConfigError(f"plant.timeout: expected a number of seconds > 0, "
                              f"got {self.timeout!r}")
        if self.input_limits is not None:
            lim = as_gain_tuple("plant.input_limits", self.input_limits, positive=True)
            if len(lim) not in (1, len(self.inputs)):
                raise ConfigError(f"plant.input_limits: expected 1 or {len(self.inputs)} "
                                  f"values (one per input), got {len(lim)}")
            object.__setattr__(self, "input_limits", lim)
        if (isinstance(self.memory_limit_mb, bool)
                or not isinstance(self.memory_limit_mb, (int, float))
                or not (math.isfinite(self.memory_limit_mb) and self.memory_limit_mb >= 64)):
            raise ConfigError(f"plant.memory_limit_mb: expected a number of MB >= 64, "
                              f"got {self.memory_limit_mb!r}")
        for key in ("inputs", "outputs", "velocities", "monitor", "start_variables"):
            if len(getattr(self, key)) > _MAX_NAMES:
                raise ConfigError(f"plant.{key}: expected at most {_MAX_NAMES} names, "
                                  f"got {len(getattr(self, key))}")
        names = list(self.outputs) + list(self.velocities) + list(self.monitor)
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ConfigError(f"plant: output names used twice: {', '.join(sorted(dup))}")
        if self.align_start and self.model is None:
            need = len(self.outputs) + len(self.velocities)
            if len(self.start_variables) != need:
                raise ConfigError(
                    f"plant.start_variables: align_start on an FMU needs {need} names "
                    f"(start variables of outputs then velocities), got {len(self.start_variables)}"
                )

    def _check_fmu_options(self) -> None:
        if self.interface not in _INTERFACES:
            raise ConfigError(f"plant.interface: expected one of {', '.join(_INTERFACES)}, "
                              f"got {self.interface!r}")
        if self.solver not in _SOLVERS:
            raise ConfigError(f"plant.solver: expected one of {', '.join(_SOLVERS)}, "
                              f"got {self.solver!r}")
        if (isinstance(self.rtol, bool) or not isinstance(self.rtol, (int, float))
                or not (math.isfinite(self.rtol) and 0 < self.rtol < 1)):
            raise ConfigError(f"plant.rtol: expected a number in (0, 1), got {self.rtol!r}")
        mapped = set(self.inputs) | set(self.outputs) | set(self.velocities) | set(self.monitor)
        for name, value in self.scales.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and value != 0):
                raise ConfigError(f"plant: scale of {name!r}: expected a finite non-zero "
                                  f"number, got {value!r}")
            if name not in mapped:
                raise ConfigError(f"plant: scale given for {name!r}, which is not a mapped "
                                  "input or output")

    @property
    def output_order(self) -> tuple[str, ...]:
        """All outputs read per sample: tracked, velocities, monitored."""
        return tuple(self.outputs) + tuple(self.velocities) + tuple(self.monitor)


@dataclass(frozen=True)
class TrialConfig:
    """Trial length and communication step.

    Parameters
    ----------
    duration : float
        Trial length T, s.
    step : float
        Communication step dt, s; must divide ``duration``.
    """

    duration: float = 10.0
    step: float = 0.001

    def __post_init__(self) -> None:
        for name in ("duration", "step"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                math.isfinite(v) and v > 0
            ):
                raise ConfigError(f"trial.{name}: expected a finite number > 0 s, got {v!r}")
        n = round(self.duration / self.step)
        if n + 1 > _MAX_SAMPLES:
            raise ConfigError(f"trial: {n + 1} samples exceed the limit of {_MAX_SAMPLES}")
        time_grid(self.duration, self.step)


@dataclass(frozen=True)
class StopConfig:
    """When a learning run stops before the iteration limit.

    Parameters
    ----------
    tolerance : float or None
        Converged when the max |e| over all tracked signals is at or below this value
        (units of the tracked signals, rad for the 3R arm).
    divergence_factor : float
        Diverged when the max |e| exceeds this factor times that of the first trial.
    """

    tolerance: float | None = None
    divergence_factor: float = 100.0

    def __post_init__(self) -> None:
        if self.tolerance is not None and not (
            math.isfinite(self.tolerance) and self.tolerance > 0
        ):
            raise ConfigError(f"stop.tolerance: expected a number > 0, got {self.tolerance!r}")
        if not (math.isfinite(self.divergence_factor) and self.divergence_factor > 1):
            raise ConfigError(
                f"stop.divergence_factor: expected a number > 1, got {self.divergence_factor!r}"
            )


_ANALYSIS_METHODS = ("auto", "batched", "state", "pulse")


@dataclass(frozen=True)
class AnalysisConfig:
    """How ``analyze`` (and ``run``) identifies a third-party FMU's lifted plant.

    Parameters
    ----------
    horizon : int
        Communication steps identified (the dense lifted plant is ``(N ny) x (N nu)``).
    method : {"auto", "batched", "state", "pulse"}
        ``batched``: one simulation per input channel with shifted pulses, recovered by
        linear superposition; ``state``: get/set-state sweeps; ``pulse``: one trial per
        pulse (the slow reference); ``auto``: ``state`` when the FMU can get/set its
        state, else ``batched``.
    operating_point : tuple of float
        Constant input (one value per input, law units) to identify about; empty: zero.
    eps : float or None
        Pulse amplitude (default ``1e-3 max(1, |operating point|)``).
    check : bool
        Estimate the identification error against one extra random input.
    seed : int
        Seed of that random input.
    """

    horizon: int = 300
    method: str = "auto"
    operating_point: tuple[float, ...] = ()
    eps: float | None = None
    check: bool = True
    seed: int = 0

    def __post_init__(self) -> None:
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or not (
                1 <= self.horizon <= 100_000):
            raise ConfigError(f"analysis.horizon: expected an integer in 1..100000 steps, "
                              f"got {self.horizon!r}")
        if self.method not in _ANALYSIS_METHODS:
            raise ConfigError(f"analysis.method: expected one of {', '.join(_ANALYSIS_METHODS)}"
                              f", got {self.method!r}")
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                   for v in self.operating_point):
            raise ConfigError(f"analysis.operating_point: expected finite numbers, got "
                              f"{self.operating_point!r}")
        if self.eps is not None and not (isinstance(self.eps, (int, float)) and
                                         math.isfinite(self.eps) and self.eps > 0):
            raise ConfigError(f"analysis.eps: expected a number > 0, got {self.eps!r}")
#: Iterations whose full signals ``store = "milestones"`` keeps (besides the last).
MILESTONES = (1, 5, 10, 30)


@dataclass(frozen=True)
class OutputConfig:
    """What the run store keeps (``[output]`` in the experiment file).

    Metrics of every trial are always kept; ``store`` says for which trials the full
    signals (``y, u, u_ff, e, de, kp, kd``) are kept too.

    Parameters
    ----------
    store : str
        ``"all"`` (every trial, the default), ``"every:N"`` (trial 1, every N-th trial
        and the last) or ``"milestones"`` (trials 1, 5, 10, 30 and the last).
    """

    store: str = "all"

    def __post_init__(self) -> None:
        s = self.store
        ok = isinstance(s, str) and (s in ("all", "milestones") or (
            s.startswith("every:") and s[6:].isdigit() and int(s[6:]) >= 1))
        if not ok:
            raise ConfigError(
                f'output.store: expected "all", "milestones" or "every:N" (N an integer '
                f">= 1), got {s!r}"
            )

    def keeps(self, iteration: int, last: bool) -> bool:
        """Whether the full signals of trial ``iteration`` (1-based) are kept; ``last``:
        it is the last trial of its law."""
        if self.store == "all" or last or iteration == 1:
            return True
        if self.store == "milestones":
            return iteration in MILESTONES
        return iteration % int(self.store[6:]) == 0


@dataclass(frozen=True)
class ExperimentConfig:
    """A whole ILC experiment: plant, trial, reference, laws, iterations, stop rules,
    output (what the run store keeps)."""

    name: str
    plant: PlantConfig
    trial: TrialConfig
    reference: Reference
    laws: tuple[LearningLaw, ...]
    iterations: int = 30
    stop: StopConfig = field(default_factory=StopConfig)
    description: str = ""
    source: str = "<python>"
    analysis: AnalysisConfig = field(default_factory=AnalysisConfig)
    output: OutputConfig = field(default_factory=OutputConfig)

    def __post_init__(self) -> None:
        if not self.name or not all(c.isalnum() or c in "-_" for c in self.name):
            raise ConfigError(
                f"{self.source}: name: expected letters, digits, - or _, got {self.name!r}"
            )
        if not self.laws:
            raise ConfigError(f"{self.source}: expected at least one [[laws]] table")
        names = [law.name for law in self.laws]
        if len(set(names)) != len(names):
            raise ConfigError(f"{self.source}: law names must be unique, got {names}")
        if not isinstance(self.iterations, int) or not 1 <= self.iterations <= _MAX_ITERATIONS:
            raise ConfigError(
                f"{self.source}: iterations: expected an integer in 1..{_MAX_ITERATIONS}, "
                f"got {self.iterations!r}"
            )
        signals = set(self.reference.signal_names)
        missing = [s for s in self.plant.outputs + self.plant.monitor if s not in signals]
        if missing:
            raise ConfigError(
                f"{self.source}: [reference] has no signal for {', '.join(missing)} "
                f"(tracked and monitored outputs each need one)"
            )
        for law in self.laws:
            try:
                law.check_size(len(self.plant.outputs))
            except ConfigError as exc:
                raise ConfigError(f"{self.source}: {exc}") from None
        op = self.analysis.operating_point
        if op and len(op) != len(self.plant.inputs):
            raise ConfigError(f"{self.source}: analysis.operating_point: expected "
                              f"{len(self.plant.inputs)} values (one per input), got {len(op)}")


# -- TOML parsing ---------------------------------------------------------------------

_TYPES = {float: "a number", int: "an integer", str: "a string", bool: "true or false"}


def _value(table: Mapping[str, Any], key: str, kind: type, where: str, default: Any) -> Any:
    if key not in table:
        return default
    v = table[key]
    ok = isinstance(v, kind) and not (kind is not bool and isinstance(v, bool))
    if kind is float and isinstance(v, int) and not isinstance(v, bool):
        v, ok = float(v), True
    if not ok:
        raise ConfigError(f"{where}.{key}: expected {_TYPES[kind]}, got {v!r}")
    return v


def _names(table: Mapping[str, Any], key: str, where: str, default: tuple) -> tuple[str, ...]:
    if key not in table:
        return default
    v = table[key]
    if not isinstance(v, list) or not all(isinstance(s, str) for s in v):
        raise ConfigError(f"{where}.{key}: expected a list of strings, got {v!r}")
    if len(v) > _MAX_NAMES:
        raise ConfigError(f"{where}.{key}: expected at most {_MAX_NAMES} names, got {len(v)}")
    return tuple(v)


def _signals(table: Mapping[str, Any], key: str, where: str,
             scales: dict[str, float]) -> tuple[str, ...] | None:
    """Names of ``key``: strings, or tables ``{name = "F", scale = -1.0}`` whose scale is
    collected into ``scales``; ``None`` when the key is absent."""
    if key not in table:
        return None
    v = table[key]
    if not isinstance(v, list):
        raise ConfigError(f"{where}.{key}: expected a list of strings (names) or "
                          f"{{name, scale}} tables, got {v!r}")
    if len(v) > _MAX_NAMES:
        raise ConfigError(f"{where}.{key}: expected at most {_MAX_NAMES} names, got {len(v)}")
    names = []
    for i, item in enumerate(v):
        if isinstance(item, str):
            names.append(item)
            continue
        w = f"{where}.{key}[{i}]"
        check_keys(item, {"name", "scale"}, w)
        name = _value(item, "name", str, w, None)
        if name is None:
            raise ConfigError(f"{w}: missing 'name'")
        scale = _value(item, "scale", float, w, 1.0)
        if not math.isfinite(scale) or scale == 0.0:
            raise ConfigError(f"{w}.scale: expected a finite non-zero number, got {scale!r}")
        if scale != 1.0:
            scales[name] = scale
        names.append(name)
    return tuple(names)


def _parameter_values(table: Any, where: str) -> dict[str, Any]:
    """``name = number`` or ``name = [numbers]`` (an FMI 3 array, row-major)."""
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where}: expected a table of name = number")
    out: dict[str, Any] = {}
    for k, v in table.items():
        if isinstance(v, list):
            if not v or len(v) > 1_000_000 or not all(
                    isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
                raise ConfigError(f"{where}.{k}: expected a number or a non-empty list of "
                                  f"numbers, got {v!r}")
            out[k] = tuple(float(x) for x in v)
        elif isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{where}.{k}: expected a number or a list of numbers, got {v!r}")
        else:
            out[k] = float(v)
    return out


def _expand_arrays(fmu: str | None, names: dict[str, tuple[str, ...] | None],
                   scales: dict[str, float], parameters: Mapping[str, Any],
                   where: str) -> None:
    """Replace whole FMI 3 array names by their element names (``u`` -> ``u[1]``, ...),
    reading the FMU's model description (when the file exists)."""
    if fmu is None or not Path(fmu).is_file():
        return
    from ilc_cosim.plants.fmu_variables import expand_names, variables_of

    variables = variables_of(fmu)
    for key, value in names.items():
        if value is None:
            continue
        expanded = expand_names(variables, value, parameters, fmu)
        if expanded != value:
            for name in value:
                if name in scales and name not in expanded:
                    s = scales.pop(name)
                    scales.update({e: s for e in expanded if e.startswith(name + "[")})
            names[key] = expanded


def _parse_analysis(table: Any, where: str) -> AnalysisConfig:
    check_keys(table, {"horizon", "method", "operating_point", "eps", "check", "seed"}, where)
    op = table.get("operating_point", [])
    if not isinstance(op, list) or not all(
            isinstance(x, (int, float)) and not isinstance(x, bool) for x in op):
        raise ConfigError(f"{where}.operating_point: expected a list of numbers (one per "
                          f"input), got {op!r}")
    return AnalysisConfig(
        horizon=_value(table, "horizon", int, where, 300),
        method=_value(table, "method", str, where, "auto"),
        operating_point=tuple(float(x) for x in op),
        eps=_value(table, "eps", float, where, None),
        check=_value(table, "check", bool, where, True),
        seed=_value(table, "seed", int, where, 0),
    )


def _numbers(table: Any, where: str) -> dict[str, float]:
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where}: expected a table of name = number")
    out = {}
    for k, v in table.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError(f"{where}.{k}: expected a number, got {v!r}")
        out[k] = float(v)
    return out


def check_keys(table: Any, allowed: set[str], where: str) -> None:
    """Raise :class:`ConfigError` unless ``table`` is a mapping with only ``allowed`` keys.

    The message names ``where`` (file and table) and the first unknown key.
    """
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where}: expected a table, got {table!r}")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ConfigError(
            f"{where}: unknown key {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})"
        )


def _gain(v: Any, where: str) -> Any:
    if isinstance(v, list):
        if len(v) > 1000:
            raise ConfigError(f"{where}: expected at most 1000 values, got {len(v)}")
        return tuple(v)
    return v


_LAW_GAINS = {
    "pd": (FixedGains, ("kp", "kd")),
    "self_learning": (SelfLearningGains, ("a_p", "b_p", "c_p", "a_d", "b_d", "c_d", "d_d")),
}


def _parse_law(table: Any, where: str) -> LearningLaw:
    common = {"name", "type", "mode", "lead", "forgetting", "q_filter", "input_limit",
              "feedback"}
    if not isinstance(table, Mapping):
        raise ConfigError(f"{where}: expected a table")
    kind = _value(table, "type", str, where, None)
    if kind in MODEL_BASED_KINDS:
        check_keys(table, common - {"lead", "forgetting"} | _MODEL_BASED_KEYS, where)
        return _parse_model_based(table, kind, where)
    if kind not in _LAW_GAINS:
        raise ConfigError(f"{where}.type: expected one of "
                          f"{', '.join((*_LAW_GAINS, *MODEL_BASED_KINDS))}, got {kind!r}")
    cls, gain_keys = _LAW_GAINS[kind]
    check_keys(table, common | set(gain_keys), where)
    missing = [k for k in gain_keys if k not in table]
    if missing:
        raise ConfigError(f"{where}: missing gain {missing[0]!r} for type {kind!r}")
    try:
        gains = cls(**{k: _gain(table[k], f"{where}.{k}") for k in gain_keys})
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None
    return _law_from_parts(table, kind, where, gains, None)


_MODEL_BASED_KEYS = {"model", "weights", "rate_weights", "input_weights", "input_penalty",
                     "step", "model_parameters", "identification"}


def _parse_model_based(table: Mapping[str, Any], kind: str, where: str) -> LearningLaw:
    """A gradient / norm-optimal / Newton law (:class:`ModelBasedUpdate`); mode
    ``parallel`` when it has ``[laws.feedback]``, else ``previous``."""
    opts: dict[str, Any] = {"kind": kind}
    for key in ("weights", "rate_weights", "input_weights", "input_penalty"):
        if key in table:
            opts[key] = _gain(table[key], f"{where}.{key}")
    for key, typ in (("model", str), ("step", float), ("identification", str)):
        if key in table:
            opts[key] = _value(table, key, typ, where, None)
    if "model_parameters" in table:
        opts["model_parameters"] = _numbers(table["model_parameters"],
                                            f"{where}.model_parameters")
    try:
        spec = ModelBasedUpdate(**opts)
    except ConfigError as exc:
        raise ConfigError(f"{where}.{exc}") from None
    return _law_from_parts(table, kind, where, FixedGains(kp=0.0, kd=0.0), spec)


def _law_from_parts(table: Mapping[str, Any], kind: str, where: str, gains: Any,
                    model_based: ModelBasedUpdate | None) -> LearningLaw:
    q_filter = None
    if "q_filter" in table:
        q = table["q_filter"]
        check_keys(q, {"cutoff", "order", "method"}, f"{where}.q_filter")
        q_filter = QFilter(
            cutoff=_value(q, "cutoff", float, f"{where}.q_filter", None),
            order=_value(q, "order", int, f"{where}.q_filter", 2),
            method=_value(q, "method", str, f"{where}.q_filter", "dct"),
        )
    feedback = None
    if "feedback" in table:
        fb = table["feedback"]
        check_keys(fb, {"kp", "kd"}, f"{where}.feedback")
        missing = [k for k in ("kp", "kd") if k not in fb]
        if missing:
            raise ConfigError(f"{where}.feedback: missing gain {missing[0]!r}")
        try:
            feedback = FixedGains(kp=_gain(fb["kp"], f"{where}.feedback.kp"),
                                  kd=_gain(fb["kd"], f"{where}.feedback.kd"))
        except ConfigError as exc:
            raise ConfigError(f"{where}.feedback: {exc}") from None
    limit = table.get("input_limit")
    default_mode = "current" if model_based is None else (
        "parallel" if feedback is not None else "previous")
    try:
        return LearningLaw(
            name=_value(table, "name", str, where, kind),
            gains=gains,
            mode=_value(table, "mode", str, where, default_mode),
            lead=_value(table, "lead", int, where, 0),
            forgetting=_value(table, "forgetting", float, where, 0.0),
            q_filter=q_filter,
            input_limit=_gain(limit, f"{where}.input_limit") if limit is not None else None,
            feedback=feedback,
            model_based=model_based,
        )
    except ConfigError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def parse_experiment(data: Mapping[str, Any], source: str = "<dict>") -> ExperimentConfig:
    """Build an :class:`ExperimentConfig` from a parsed TOML document.

    Raises
    ------
    ConfigError
        For unknown keys, wrong types or inconsistent values, naming ``source`` and key.
    """
    top = {"name", "description", "iterations", "plant", "trial", "reference", "laws", "stop",
           "analysis", "output"}
    check_keys(data, top, source)
    p = data.get("plant", {})
    w = f"{source}: plant"
    plant_keys = {
        "model", "fmu", "backend", "fmi_version", "n_substeps", "inputs", "outputs",
        "velocities", "monitor", "parameters", "start", "align_start", "start_variables",
        "isolated", "timeout", "input_limits", "memory_limit_mb", "interface", "solver",
        "rtol", "ssp", "master",
    }
    check_keys(p, plant_keys, w)
    d = PlantConfig()
    fmu = _value(p, "fmu", str, w, None)
    if fmu is not None and not Path(fmu).is_absolute() and source not in ("<dict>", "<python>"):
        fmu = str((Path(source).parent / fmu).resolve())
    ssp = _value(p, "ssp", str, w, None)
    if ssp is not None and not Path(ssp).is_absolute() and source not in ("<dict>", "<python>"):
        ssp = str((Path(source).parent / ssp).resolve())
    try:
        scales: dict[str, float] = {}
        names = {key: _signals(p, key, w, scales)
                 for key in ("inputs", "outputs", "velocities", "monitor")}
        parameters = _parameter_values(p.get("parameters", {}), f"{w}.parameters")
        _expand_arrays(fmu, names, scales, parameters, w)
        plant = PlantConfig(
            model=_value(p, "model", str, w, None if (fmu or ssp) else d.model),
            fmu=fmu,
            ssp=ssp,
            master=_value(p, "master", str, w, d.master),
            backend=_value(p, "backend", str, w, d.backend),
            fmi_version=_value(p, "fmi_version", int, w, d.fmi_version),
            n_substeps=_value(p, "n_substeps", int, w, d.n_substeps),
            **names,
            scales=scales,
            interface=_value(p, "interface", str, w, d.interface),
            solver=_value(p, "solver", str, w, d.solver),
            rtol=_value(p, "rtol", float, w, d.rtol),
            parameters=parameters,
            start=_parameter_values(p.get("start", {}), f"{w}.start"),
            align_start=_value(p, "align_start", bool, w, False),
            start_variables=_names(p, "start_variables", w, ()),
            isolated=_value(p, "isolated", bool, w, None),
            timeout=_value(p, "timeout", float, w, d.timeout),
            input_limits=(_gain(p["input_limits"], f"{w}.input_limits")
                          if "input_limits" in p else None),
            memory_limit_mb=_value(p, "memory_limit_mb", float, w, d.memory_limit_mb),
        )
        t = data.get("trial", {})
        check_keys(t, {"duration", "step"}, f"{source}: trial")
        trial = TrialConfig(
            duration=_value(t, "duration", float, f"{source}: trial", 10.0),
            step=_value(t, "step", float, f"{source}: trial", 0.001),
        )
        s = data.get("stop", {})
        check_keys(s, {"tolerance", "divergence_factor"}, f"{source}: stop")
        stop = StopConfig(
            tolerance=_value(s, "tolerance", float, f"{source}: stop", None),
            divergence_factor=_value(s, "divergence_factor", float, f"{source}: stop", 100.0),
        )
        analysis = _parse_analysis(data.get("analysis", {}), f"{source}: analysis")
        o = data.get("output", {})
        check_keys(o, {"store"}, f"{source}: output")
        output = OutputConfig(store=_value(o, "store", str, f"{source}: output", "all"))
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(source) else f"{source}: {msg}") from None
    r = data.get("reference")
    if r is None:
        raise ConfigError(f"{source}: missing [reference] table")
    check_keys(r, {"signals", "constants", "csv"}, f"{source}: reference")
    signals = r.get("signals", {})
    if not isinstance(signals, Mapping) or not all(isinstance(v, str) for v in signals.values()):
        raise ConfigError(f"{source}: reference.signals: expected a table of name = \"expression\"")
    csv_path = _value(r, "csv", str, f"{source}: reference", None)
    if csv_path is not None and not Path(csv_path).is_absolute() and source != "<dict>":
        csv_path = str(Path(source).parent / csv_path)
    reference = Reference(
        expressions=dict(signals),
        constants=_numbers(r.get("constants", {}), f"{source}: reference.constants"),
        csv_path=csv_path,
        source=f"{source}: reference",
    )
    laws_data = data.get("laws", [])
    if not isinstance(laws_data, list):
        raise ConfigError(f"{source}: laws: expected an array of tables [[laws]]")
    laws = tuple(_parse_law(t, f"{source}: laws[{i}]") for i, t in enumerate(laws_data))
    return ExperimentConfig(
        name=_value(data, "name", str, source, "experiment"),
        description=_value(data, "description", str, source, ""),
        plant=plant,
        trial=trial,
        reference=reference,
        laws=laws,
        iterations=_value(data, "iterations", int, source, 30),
        stop=stop,
        source=source,
        analysis=analysis,
        output=output,
    )


def read_toml(path: str | Path, kind: str = "experiment") -> dict[str, Any]:
    """Parse a TOML file of at most 10 MB.

    Raises
    ------
    ConfigError
        Naming the file, if it cannot be read, is too large or is not valid TOML.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read {kind} file: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: {kind} file is not UTF-8 text") from None
    if len(text) > 10_000_000:
        raise ConfigError(f"{path}: file is larger than 10 MB; refusing to parse it")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None


def load_experiment(path: str | Path) -> ExperimentConfig:
    """Read an experiment TOML file.

    Raises
    ------
    ConfigError
        If the file cannot be read, is not valid TOML, or its content is invalid.
    """
    return parse_experiment(read_toml(path), str(path))


#: experiments shipped with the package: name -> file in ``ilc_cosim/data``
BUILTIN_EXPERIMENTS = {"paper": "paper.toml", "paper-literal": "paper_literal.toml",
                       "paper-model-based": "paper_model_based.toml",
                       "arm-drives": "arm_drives.toml"}


def builtin_toml_text(name: str = "paper") -> str:
    """The text of a shipped experiment (:data:`BUILTIN_EXPERIMENTS`)."""
    if name not in BUILTIN_EXPERIMENTS:
        raise ConfigError(f"experiment {name!r}: not a file and not a built-in experiment "
                          f"(built-in: {', '.join(BUILTIN_EXPERIMENTS)})")
    return resources.files("ilc_cosim").joinpath(
        "data", BUILTIN_EXPERIMENTS[name]).read_text("utf-8")


def builtin_experiment(name: str = "paper") -> ExperimentConfig:
    """A shipped experiment by name: ``"paper"`` (the default of ``ilc-cosim run``: the
    physically plausible version with the designed Q-filters) or ``"paper-literal"``
    (the paper as written: at rest, no filter)."""
    return parse_experiment(tomllib.loads(builtin_toml_text(name)),
                            f"ilc_cosim/data/{BUILTIN_EXPERIMENTS.get(name, name)}")


def resolve_experiment(name_or_path: str | Path | None) -> ExperimentConfig:
    """An experiment file, a built-in experiment name, or (None) the default ``paper``."""
    if name_or_path is None:
        return builtin_experiment("paper")
    if str(name_or_path) in BUILTIN_EXPERIMENTS and not Path(name_or_path).exists():
        return builtin_experiment(str(name_or_path))
    return load_experiment(name_or_path)


def paper_toml_text() -> str:
    """The text of the shipped paper experiment (``ilc_cosim/data/paper.toml``)."""
    return builtin_toml_text("paper")


def paper_experiment() -> ExperimentConfig:
    """The default paper experiment (three laws, 30 iterations, through the 3R FMU)."""
    return builtin_experiment("paper")


def paper_literal_experiment() -> ExperimentConfig:
    """The paper as written: two laws, at rest, no Q-filter (see ``paper_literal.toml``)."""
    return builtin_experiment("paper-literal")

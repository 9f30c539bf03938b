"""Run an SSP system in libcosim (DNV's co-simulation library, ``libcosimpy``), for an
independent check of :class:`~ilc_cosim.plants.system_plant.SystemPlant`.

libcosim loads the same ``.ssp`` file with its own SSP parser (parameter bindings
included) and steps it with its fixed-step algorithm: every component steps from t to
t + h with the inputs transferred after the previous step, i.e. Jacobi, the master
``SystemPlant(..., master="jacobi")`` implements. The system inputs are set by an
override manipulator before each step; outputs are read by a last-value observer after
it. ``libcosimpy`` is optional (``pip install libcosimpy``, a manylinux wheel).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ilc_cosim.exceptions import ConfigError

__all__ = ["run_libcosim"]


def _import():
    try:
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimManipulator import CosimManipulator
        from libcosimpy.CosimObserver import CosimObserver
    except ImportError as exc:  # pragma: no cover - optional dependency
        raise ImportError("the libcosim check needs libcosimpy: pip install libcosimpy") \
            from exc
    log_output_level(CosimLogLevel.FATAL)  # FMI Library's parser diagnostics otherwise
    return CosimExecution, CosimManipulator, CosimObserver


def run_libcosim(
    ssp: str | Path,
    inputs: Sequence[str],
    outputs: Sequence[str],
    u: np.ndarray,
    dt: float,
) -> np.ndarray:
    """Outputs ``(N + 1, n_outputs)`` of the system driven by ``u`` (``(N, n_inputs)``,
    held over each step of ``dt`` s), read at t = 0, dt, ..., N dt.

    Parameters
    ----------
    inputs, outputs : sequence of str
        ``"component.variable"`` names (component = libcosim slave instance name).

    Raises
    ------
    ConfigError
        If libcosim cannot load the system or a name is unknown.
    """
    CosimExecution, CosimManipulator, CosimObserver = _import()
    step_ns = int(round(dt * 1e9))
    try:
        execution = CosimExecution.from_ssp_file(str(ssp), step_ns)
    except AssertionError as exc:
        raise ConfigError(f"{ssp}: libcosim cannot load the system: {exc}") from exc

    def ref(name: str) -> tuple[int, int]:
        element, _, var = name.partition(".")
        index = execution.slave_index_from_instance_name(element)
        for v in execution.slave_variables(index):
            if v.name.decode() == var:
                return index, int(v.reference)
        raise ConfigError(f"{ssp}: libcosim: {element!r} has no variable {var!r}")

    in_refs = [ref(n) for n in inputs]
    out_refs = [ref(n) for n in outputs]
    manipulator = CosimManipulator.create_override()
    observer = CosimObserver.create_last_value()
    execution.add_manipulator(manipulator)
    execution.add_observer(observer)
    n = u.shape[0]
    y = np.empty((n + 1, len(outputs)))

    def read(k: int) -> None:
        for j, (index, vr) in enumerate(out_refs):
            y[k, j] = observer.last_real_values(index, [vr])[0]

    for k in range(n):
        for (index, vr), value in zip(in_refs, u[k], strict=True):
            manipulator.slave_real_values(index, [vr], [float(value)])
        if not execution.step():
            raise ConfigError(f"{ssp}: libcosim: step {k} failed")
        if k == 0:
            y[0] = np.nan  # libcosim's observer has no sample before the first step
        read(k + 1)
    return y

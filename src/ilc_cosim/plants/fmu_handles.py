"""Small types shared by the FMU plants: state snapshots, the native interface handed to
the compiled trial loop, FMI status names, and reading a co-simulation model description."""

from __future__ import annotations

import ctypes
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ilc_cosim.exceptions import FmuError
from ilc_cosim.plants.archive import (
    ArchiveLimits,
    check_model_description,
    read_model_description_xml,
)

__all__ = ["FmuState", "NativeInterface", "read_cosimulation_description", "status_name"]

_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


def status_name(status: int) -> str:
    """Name of an FMI status code (``"OK"``, ``"Error"``, ...)."""
    return _STATUS[status] if 0 <= status < len(_STATUS) else f"illegal status {status}"


class FmuState:
    """An opaque FMU state snapshot taken by :meth:`FmuPlant.get_state`.

    Attributes
    ----------
    time : float
        Simulation time (s) at which the snapshot was taken.
    """

    __slots__ = ("pointer", "time", "owner")

    def __init__(self, pointer: ctypes.c_void_p, time: float, owner: int) -> None:
        self.pointer = pointer
        self.time = time
        self.owner = owner


def read_cosimulation_description(
    path: Path, limits: ArchiveLimits | None = None
) -> tuple[Any, dict[str, str]]:
    """fmpy's model description of ``path`` and the attributes of its ``<CoSimulation>``.

    The attributes are read from the XML because fmpy drops some FMI 3.0 capability flags
    (``providesDirectionalDerivatives``). The archive and the XML are checked against
    ``limits`` first (:mod:`ilc_cosim.plants.archive`).
    """
    import fmpy

    xml = read_model_description_xml(path, limits)
    root = check_model_description(xml, path, limits)
    version = root.get("fmiVersion", "")
    if not (version == "2.0" or version.startswith("3.")):
        raise FmuError(
            f"{path}: FMI {version or '(no fmiVersion)'} FMUs are not supported; "
            "expected an FMI 2.0 or 3.0 co-simulation FMU"
        )
    try:
        md = fmpy.read_model_description(str(path))
    except Exception as exc:  # fmpy raises bare Exceptions / lxml errors
        raise FmuError(f"{path}: invalid modelDescription.xml: {exc}") from exc
    if md.coSimulation is None:
        kinds = [k for k, v in (("model exchange", md.modelExchange),
                                ("scheduled execution", getattr(md, "scheduledExecution", None)))
                 if v is not None]
        raise FmuError(
            f"{path}: the FMU supports {' and '.join(kinds) or 'no interface'} only; "
            "co-simulation is needed"
        )
    cs = root.find("CoSimulation")
    return md, dict(cs.attrib) if cs is not None else {}


@dataclass(frozen=True)
class NativeInterface:
    """What a compiled trial loop needs to call an FMU directly (see ``native_interface``).

    ``component`` and the function entries are raw addresses; ``vr_in``/``vr_out`` are
    ctypes arrays of value references.
    """

    fmi_version: int
    component: int
    set_real: int
    get_real: int
    do_step: int
    vr_in: Any
    vr_out: Any
    n_in: int
    n_out: int

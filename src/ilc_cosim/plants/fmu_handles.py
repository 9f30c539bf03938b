"""Small types shared by the FMU plants: state snapshots, the native interface handed to
the compiled trial loop, FMI status names, and reading a model description."""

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

__all__ = ["FmuState", "NativeInterface", "INTERFACES", "read_fmu_description", "status_name"]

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


INTERFACES = ("co_simulation", "model_exchange")
_TAGS = {"co_simulation": "CoSimulation", "model_exchange": "ModelExchange"}


def read_fmu_description(
    path: Path, limits: ArchiveLimits | None = None, interface: str = "auto"
) -> tuple[Any, str, dict[str, str]]:
    """fmpy's model description of ``path``, the interface to use and its XML attributes.

    Parameters
    ----------
    interface : {"auto", "co_simulation", "model_exchange"}
        ``"auto"``: co-simulation when the FMU offers it, else model exchange.

    The attributes are read from the XML because fmpy drops some FMI 3.0 capability flags
    (``providesDirectionalDerivatives``). The archive and the XML are checked against
    ``limits`` first (:mod:`ilc_cosim.plants.archive`).

    Raises
    ------
    FmuError
        For FMI 1.0, an invalid description, or an FMU without the requested interface.
    """
    import fmpy

    if interface not in ("auto", *INTERFACES):
        raise FmuError(f"{path}: interface: expected 'auto', 'co_simulation' or "
                       f"'model_exchange', got {interface!r}")
    xml = read_model_description_xml(path, limits)
    root = check_model_description(xml, path, limits)
    version = root.get("fmiVersion", "")
    if not (version == "2.0" or version.startswith("3.")):
        raise FmuError(
            f"{path}: FMI {version or '(no fmiVersion)'} FMUs are not supported; "
            "expected an FMI 2.0 or 3.0 co-simulation or model-exchange FMU"
        )
    try:
        md = fmpy.read_model_description(str(path))
    except Exception as exc:  # fmpy raises bare Exceptions / lxml errors
        raise FmuError(f"{path}: invalid modelDescription.xml: {exc}") from exc
    offered = [k for k, v in (("co_simulation", md.coSimulation),
                              ("model_exchange", md.modelExchange)) if v is not None]
    if interface == "auto":
        if not offered:
            other = " (scheduled execution only)" if getattr(md, "scheduledExecution", None) else ""
            raise FmuError(f"{path}: the FMU offers neither co-simulation nor model "
                           f"exchange{other}; one of them is needed")
        interface = offered[0]
    elif interface not in offered:
        raise FmuError(f"{path}: interface {interface!r} requested, but the FMU offers "
                       f"{' and '.join(offered) or 'neither co-simulation nor model exchange'}")
    element = root.find(_TAGS[interface])
    return md, interface, dict(element.attrib) if element is not None else {}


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

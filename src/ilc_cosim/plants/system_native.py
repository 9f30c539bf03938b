"""The compiled master of a system of FMUs (``templates/system_master.c``), bound by ctypes.

:class:`NativeSystem` lays the system's tables out once (components, links, system
inputs and outputs) as ctypes arrays in an ``IlcSystem`` struct; :meth:`interface`
returns a :class:`~ilc_cosim.plants.fmu_handles.NativeInterface` whose "component" is
that struct and whose functions are the master's ``ilc_sys_*``, with FMI 2.0
signatures: the compiled ILC trial loop drives the whole system as if it were one FMU.
The library is compiled once per source text and cached.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import tempfile
from collections.abc import Sequence
from importlib import resources
from pathlib import Path

from ilc_cosim.export.build import compile_shared_library, find_compiler
from ilc_cosim.plants.fmu_handles import NativeInterface

__all__ = ["NativeSystem", "system_library"]

_P = ctypes.c_void_p
_L = ctypes.POINTER(ctypes.c_long)
_U = ctypes.POINTER(ctypes.c_uint)


class _IlcSystem(ctypes.Structure):
    _fields_ = [
        ("n_comp", ctypes.c_long), ("fmi_version", ctypes.POINTER(ctypes.c_int)),
        ("comp", ctypes.POINTER(_P)), ("set_real", ctypes.POINTER(_P)),
        ("get_real", ctypes.POINTER(_P)), ("do_step", ctypes.POINTER(_P)),
        ("order", _L),
        ("n_link", ctypes.c_long), ("link_src", _L), ("link_src_vr", _U), ("link_dst", _L),
        ("link_dst_vr", _U), ("comp_first", _L), ("comp_links", _L),
        ("n_ft", ctypes.c_long), ("ft", _L),
        ("n_in", ctypes.c_long), ("in_first", _L), ("in_comp", _L), ("in_vr", _U),
        ("n_out", ctypes.c_long), ("out_comp", _L), ("out_vr", _U),
        ("jacobi", ctypes.c_int), ("buf", ctypes.POINTER(ctypes.c_double)),
        ("fail_comp", ctypes.c_long), ("fail_stage", ctypes.c_int),
    ]


_LIB: ctypes.CDLL | None = None


def system_library() -> ctypes.CDLL:
    """The compiled system master (built on first use, cached by its source's hash).

    Raises
    ------
    BuildError
        If there is no C compiler or compilation fails.
    """
    global _LIB
    if _LIB is not None:
        return _LIB
    source = resources.files("ilc_cosim.plants").joinpath("templates",
                                                          "system_master.c").read_text()
    compiler = find_compiler()
    root = os.environ.get("ILC_COSIM_CACHE")
    directory = (Path(root) if root else Path.home() / ".cache" / "ilc-cosim") / "functions"
    directory.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256(compiler.encode() + b"\0" + source.encode()).hexdigest()[:16]
    target = directory / f"system_master_{digest}.so"
    if not target.exists():
        with tempfile.TemporaryDirectory(dir=directory) as tmp:
            src = Path(tmp) / "system_master.c"
            src.write_text(source)
            lib = Path(tmp) / target.name
            compile_shared_library([src], Path(tmp), lib, compiler, build_root=Path(tmp))
            os.replace(lib, target)
    lib = ctypes.CDLL(str(target))
    for name in ("ilc_sys_set_real", "ilc_sys_get_real"):
        getattr(lib, name).restype = ctypes.c_int
    lib.ilc_sys_do_step.restype = ctypes.c_int
    lib.ilc_sys_do_step.argtypes = [_P, ctypes.c_double, ctypes.c_double, ctypes.c_int]
    lib.ilc_sys_gather.restype = ctypes.c_int
    lib.ilc_sys_gather.argtypes = [_P]
    _LIB = lib
    return lib


def _arr(ctype, values: Sequence) -> ctypes.Array:
    return (ctype * max(len(values), 1))(*values)


class NativeSystem:
    """The tables of one system for the compiled master.

    Parameters
    ----------
    n_comp : int
        Components (indexed 0..n_comp-1).
    order : sequence of int
        Stepping order.
    links : sequence of (src, src_vr, dst, dst_vr)
        Component links, in topological order of the feedthrough graph.
    ft : sequence of int
        Links (indices) propagated after a Gauss-Seidel step.
    inputs : sequence of sequence of (comp, vr)
        Per system input, the component inputs it sets.
    outputs : sequence of (comp, vr)
        Per system output, the component output it reads.
    jacobi : bool
        Jacobi instead of Gauss-Seidel.
    """

    def __init__(self, n_comp: int, order: Sequence[int],
                 links: Sequence[tuple[int, int, int, int]], ft: Sequence[int],
                 inputs: Sequence[Sequence[tuple[int, int]]],
                 outputs: Sequence[tuple[int, int]], jacobi: bool) -> None:
        self.lib = system_library()
        grouped = sorted(range(len(links)), key=lambda k: links[k][2])  # stable
        first = [0] * (n_comp + 1)
        for k in grouped:
            first[links[k][2] + 1] += 1
        for c in range(n_comp):
            first[c + 1] += first[c]
        in_first = [0]
        for targets in inputs:
            in_first.append(in_first[-1] + len(targets))
        self._keep = keep = {
            "fmi_version": _arr(ctypes.c_int, [2] * n_comp),
            "comp": _arr(_P, [None] * n_comp), "set_real": _arr(_P, [None] * n_comp),
            "get_real": _arr(_P, [None] * n_comp), "do_step": _arr(_P, [None] * n_comp),
            "order": _arr(ctypes.c_long, list(order)),
            "link_src": _arr(ctypes.c_long, [lk[0] for lk in links]),
            "link_src_vr": _arr(ctypes.c_uint, [lk[1] for lk in links]),
            "link_dst": _arr(ctypes.c_long, [lk[2] for lk in links]),
            "link_dst_vr": _arr(ctypes.c_uint, [lk[3] for lk in links]),
            "comp_first": _arr(ctypes.c_long, first),
            "comp_links": _arr(ctypes.c_long, grouped),
            "ft": _arr(ctypes.c_long, list(ft)),
            "in_first": _arr(ctypes.c_long, in_first),
            "in_comp": _arr(ctypes.c_long, [c for t in inputs for c, _ in t]),
            "in_vr": _arr(ctypes.c_uint, [v for t in inputs for _, v in t]),
            "out_comp": _arr(ctypes.c_long, [c for c, _ in outputs]),
            "out_vr": _arr(ctypes.c_uint, [v for _, v in outputs]),
            "buf": _arr(ctypes.c_double, [0.0] * len(links)),
        }
        s = _IlcSystem()
        for name, array in keep.items():
            setattr(s, name, ctypes.cast(array, type(getattr(s, name))))
        s.n_comp, s.n_link, s.n_ft = n_comp, len(links), len(ft)
        s.n_in, s.n_out, s.jacobi = len(inputs), len(outputs), int(jacobi)
        self.struct = s
        self._vr_in = _arr(ctypes.c_uint, list(range(len(inputs))))
        self._vr_out = _arr(ctypes.c_uint, list(range(len(outputs))))

    def bind(self, ifaces: Sequence[NativeInterface]) -> None:
        """Point the tables at the components' current FMI instances and functions."""
        k = self._keep
        for c, iface in enumerate(ifaces):
            k["fmi_version"][c] = iface.fmi_version
            k["comp"][c] = iface.component
            k["set_real"][c] = iface.set_real
            k["get_real"][c] = iface.get_real
            k["do_step"][c] = iface.do_step
        self.struct.fail_comp, self.struct.fail_stage = -1, 0

    def gather(self) -> int:
        """Jacobi: read the links' current values (after initialisation)."""
        return self.lib.ilc_sys_gather(ctypes.byref(self.struct))

    def step(self, t: float, h: float) -> int:
        """One master step (for tests; the trial loop calls the C function itself)."""
        return self.lib.ilc_sys_do_step(ctypes.byref(self.struct), t, h, 1)

    @property
    def failure(self) -> tuple[int, int]:
        """(component index, stage) of the last failure, (-1, 0) if none."""
        return self.struct.fail_comp, self.struct.fail_stage

    def interface(self) -> NativeInterface:
        """The system as one FMI 2.0 co-simulation "FMU" for the compiled trial loop."""

        def addr(fn: object) -> int:
            return ctypes.cast(fn, ctypes.c_void_p).value or 0

        lib = self.lib
        return NativeInterface(
            fmi_version=2, component=ctypes.addressof(self.struct),
            set_real=addr(lib.ilc_sys_set_real), get_real=addr(lib.ilc_sys_get_real),
            do_step=addr(lib.ilc_sys_do_step), vr_in=self._vr_in, vr_out=self._vr_out,
            n_in=self.struct.n_in, n_out=self.struct.n_out,
        )

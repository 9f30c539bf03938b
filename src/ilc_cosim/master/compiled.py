"""Compile a CasADi Function to native code and call it on rows of numpy arrays.

The trial loop evaluates the learning law's per-step part at every communication point.
Evaluating a CasADi ``Function`` from Python costs tens of microseconds per call; the
generated C code called through ``ctypes`` with pointers prepared in advance costs about
a microsecond. Where no C compiler is available the evaluator falls back to the CasADi
virtual machine (same results, slower) and says so once.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import tempfile
import warnings
from collections.abc import Sequence
from pathlib import Path

import casadi as ca
import numpy as np

from ilc_cosim.exceptions import BuildError, IlcWarning
from ilc_cosim.export.build import find_compiler

__all__ = ["RowEvaluator", "ColumnMap", "compile_function", "compile_c", "generate_c",
           "cache_dir"]


def cache_dir() -> Path:
    """Directory for compiled artefacts: ``$ILC_COSIM_CACHE`` or ``~/.cache/ilc-cosim``."""
    root = os.environ.get("ILC_COSIM_CACHE")
    path = Path(root) if root else Path.home() / ".cache" / "ilc-cosim"
    path.mkdir(parents=True, exist_ok=True)
    return path


def generate_c(fun: ca.Function) -> str:
    """C source of ``fun`` from CasADi's code generator (``casadi_int`` is ``long``)."""
    with tempfile.TemporaryDirectory() as tmp:
        gen = ca.CodeGenerator(f"{fun.name()}.c", {"with_header": False, "casadi_int": "long"})
        gen.add(fun)
        return Path(gen.generate(tmp + os.sep)).read_text()


def compile_c(
    name: str,
    files: dict[str, str],
    main: str,
    *,
    flags: Sequence[str] = (),
    directory: Path | None = None,
) -> Path:
    """Compile ``files[main]`` (which may ``#include`` the other ``files``) to a shared
    library, cached under ``directory`` (default ``cache_dir()/functions``) by a hash of
    the sources, flags and compiler, and written atomically.

    Raises
    ------
    BuildError
        If no C compiler is found or compilation fails (the message holds its output).
    """
    compiler = find_compiler()
    directory = directory or cache_dir() / "functions"
    directory.mkdir(parents=True, exist_ok=True)
    digest = hashlib.sha256(compiler.encode() + "\0".join(flags).encode())
    for fname in sorted(files):
        digest.update(fname.encode() + b"\0" + files[fname].encode() + b"\0")
    target = directory / f"{name}_{digest.hexdigest()[:16]}.so"
    if target.exists():
        return target
    with tempfile.TemporaryDirectory(dir=directory) as tmp:
        for fname, text in files.items():
            (Path(tmp) / fname).write_text(text)
        tmp_lib = Path(tmp) / target.name
        cmd = [compiler, "-O3", "-fPIC", "-shared", "-ffp-contract=off", *flags,
               str(Path(tmp) / main), "-o", str(tmp_lib), "-lm"]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise BuildError(f"compiling {name!r} failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
        os.replace(tmp_lib, target)
    return target


def compile_function(fun: ca.Function, directory: Path | None = None) -> Path:
    """Generate C for ``fun``, compile it into a shared library and return its path."""
    name = fun.name()
    return compile_c(name, {f"{name}.c": generate_c(fun)}, f"{name}.c", directory=directory)


def _bind_generated(lib_path: Path, name: str) -> tuple:
    """Load CasADi-generated code for function ``name``: ``(lib, fn, arg, res, iw, w)``,
    the entry point and its argument, result and work arrays, sized by ``<name>_work``."""
    lib = ctypes.CDLL(str(lib_path))
    sizes = [ctypes.c_long() for _ in range(4)]
    getattr(lib, f"{name}_work")(*(ctypes.byref(v) for v in sizes))
    arg = (ctypes.c_void_p * max(sizes[0].value, 1))()
    res = (ctypes.c_void_p * max(sizes[1].value, 1))()
    iw = (ctypes.c_long * max(sizes[2].value, 1))()
    w = (ctypes.c_double * max(sizes[3].value, 1))()
    fn = getattr(lib, name)
    fn.restype = ctypes.c_int
    return lib, fn, arg, res, iw, w


class RowEvaluator:
    """Evaluate a CasADi Function on row ``k`` of preallocated 2-D arrays, in place.

    Each Function input ``i`` reads ``inputs[i][k]`` and each output ``j`` writes
    ``outputs[j][k]`` (rows of C-contiguous float64 arrays whose row length equals the
    Function's input/output size). Arrays may also be 1-D (a single row, any ``k``).

    Parameters
    ----------
    fun : casadi.Function
        Dense-input, dense-output function.
    inputs, outputs : sequence of ndarray
        Buffers, bound once; the evaluator keeps references to them.
    compiled : bool
        Try to compile ``fun`` to C; on failure fall back to CasADi with a one-line notice.
    """

    def __init__(
        self,
        fun: ca.Function,
        inputs: Sequence[np.ndarray],
        outputs: Sequence[np.ndarray],
        *,
        compiled: bool = True,
    ) -> None:
        if len(inputs) != fun.n_in() or len(outputs) != fun.n_out():
            raise ValueError(
                f"{fun.name()}: expected {fun.n_in()} inputs and {fun.n_out()} outputs, "
                f"got {len(inputs)} and {len(outputs)}"
            )
        for kind, arrays, sizes in (
            ("input", inputs, [fun.numel_in(i) for i in range(fun.n_in())]),
            ("output", outputs, [fun.numel_out(i) for i in range(fun.n_out())]),
        ):
            for i, (a, size) in enumerate(zip(arrays, sizes, strict=True)):
                if a.dtype != np.float64 or not a.flags.c_contiguous or a.shape[-1] != size:
                    raise ValueError(
                        f"{fun.name()}: {kind} {i} must be C-contiguous float64 with rows "
                        f"of {size}, got {a.dtype} {a.shape}"
                    )
        self.fun = fun
        self._inputs = list(inputs)
        self._outputs = list(outputs)
        self._lib = None
        self.compiled = False
        if compiled:
            try:
                self._bind_native(compile_function(fun))
                self.compiled = True
            except BuildError as exc:
                first = str(exc).splitlines()[0]
                warnings.warn(
                    f"{fun.name()}: using the CasADi interpreter ({first})", IlcWarning,
                    stacklevel=2,
                )

    def _bind_native(self, lib_path: Path) -> None:
        self._lib, self._fn, self._arg, self._res, self._iw, self._w = _bind_generated(
            lib_path, self.fun.name())
        self._in_base = [(a.ctypes.data, a.strides[0] if a.ndim == 2 else 0)
                         for a in self._inputs]
        self._out_base = [(a.ctypes.data, a.strides[0] if a.ndim == 2 else 0)
                          for a in self._outputs]
        self._args = (self._arg, self._res, self._iw, self._w, 0)

    def __call__(self, k: int) -> None:
        """Evaluate on row ``k`` of every bound array."""
        if self._lib is not None:
            arg, res = self._arg, self._res
            for i, (base, stride) in enumerate(self._in_base):
                arg[i] = base + k * stride
            for j, (base, stride) in enumerate(self._out_base):
                res[j] = base + k * stride
            if self._fn(*self._args):
                raise RuntimeError(f"{self.fun.name()}: evaluation failed at row {k}")
            return
        rows = [a[k] if a.ndim == 2 else a for a in self._inputs]
        values = self.fun.call(rows)
        for out, val in zip(self._outputs, values, strict=True):
            target = out[k] if out.ndim == 2 else out
            target[:] = np.asarray(val).ravel()


class ColumnMap:
    """A CasADi Function mapped over the columns of its inputs (``fun.map(N)``), called
    like the Function itself -- ``fmap(E, dE)`` with ``n x N`` inputs, an ``n x N``
    result -- but evaluated by its generated C code where a compiler is available.

    The between-trial update of a law maps its PD term over every sample of a trial;
    the CasADi virtual machine takes about 7 ms for that on a 10 s / 1 ms trial of the
    arm, the compiled map a small fraction of it, with the same arithmetic (the results
    are identical bit for bit, tested). Inputs given as the transposes of C-contiguous
    ``(N, n)`` arrays are used without a copy.

    Parameters
    ----------
    fun : casadi.Function
        A mapped function with dense inputs and outputs.
    compiled : bool
        Try to compile ``fun``; without a compiler (or with ``False``) the CasADi VM
        evaluates it.
    """

    def __init__(self, fun: ca.Function, *, compiled: bool = True) -> None:
        self.fun = fun
        self.compiled = False
        dense = all(fun.sparsity_in(i).is_dense() for i in range(fun.n_in())) and all(
            fun.sparsity_out(j).is_dense() for j in range(fun.n_out()))
        if compiled and dense:
            try:
                lib_path = compile_function(fun)
            except BuildError:
                return
            self._lib, self._fn, self._arg, self._res, self._iw, self._w = _bind_generated(
                lib_path, fun.name())
            self.compiled = True

    def __call__(self, *args: np.ndarray):
        """``fun(*args)``: one ndarray, or a tuple of them for several outputs."""
        if not self.compiled:
            return self.fun(*args)
        fun = self.fun
        if len(args) != fun.n_in():
            raise ValueError(f"{fun.name()}: expected {fun.n_in()} inputs, got {len(args)}")
        # column-major n x N data is the row-major (N, n) array: its transpose, contiguous
        cols = []
        for i, a in enumerate(args):
            a = np.asarray(a, dtype=float)
            if a.shape != (fun.size1_in(i), fun.size2_in(i)):
                raise ValueError(f"{fun.name()}: input {i} must be {fun.size1_in(i)} x "
                                 f"{fun.size2_in(i)}, got {a.shape}")
            cols.append(np.ascontiguousarray(a.T))
        outs = [np.empty((fun.size2_out(j), fun.size1_out(j))) for j in range(fun.n_out())]
        for i, c in enumerate(cols):
            self._arg[i] = c.ctypes.data
        for j, o in enumerate(outs):
            self._res[j] = o.ctypes.data
        if self._fn(self._arg, self._res, self._iw, self._w, 0):
            raise RuntimeError(f"{fun.name()}: evaluation failed")
        results = [o.T for o in outs]
        return results[0] if len(results) == 1 else tuple(results)

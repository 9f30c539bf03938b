"""An FMU plant that lives in a worker process: crashes and hangs end a trial, not the run.

:class:`IsolatedFmuPlant` implements the :class:`~ilc_cosim.plants.Plant` protocol; the
:class:`~ilc_cosim.plants.FmuPlant` it drives runs in a worker started with the ``spawn``
method of :mod:`multiprocessing`. Two protocols:

* **per trial** (the fast path the :class:`~ilc_cosim.master.trial.TrialRunner` uses):
  :meth:`IsolatedFmuPlant.trial_session` starts, in the worker, a trial runner for one
  law whose signal buffers live in memory shared with the master; each trial is one
  request, run by the worker's (compiled, when possible) trial loop. The rows written
  before a crash stay visible to the master, which therefore knows the time reached;
* **per step** (the fallback): :meth:`reset`, :meth:`read` and :meth:`step` are one
  request each.

A worker that dies (a segfault: negative exit code) or does not answer within
``timeout`` seconds per trial (it is then killed) becomes an
:class:`~ilc_cosim.exceptions.FmuError` naming the FMU, the trial and the time reached.
The next request starts a fresh worker. What isolation does *not* do: the worker runs
with the user's rights, on the same filesystem and network; a malicious FMU is not
contained.
"""

from __future__ import annotations

import mmap
import multiprocessing as mp
import os
import shutil
import signal
import tempfile
import time
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ilc_cosim.atomic import owned_temp_prefix, remove_stale_dirs
from ilc_cosim.exceptions import ConfigError, FmuError, FmuFailure
from ilc_cosim.plants.closing import ClosesOnExit

__all__ = ["IsolatedFmuPlant", "RemoteTrials"]

_FIELDS = ("y", "u", "u_ff", "e", "de", "kp", "kd")
_POLL = 0.05
_MEMORY_LIMIT_MB: float | None = None  # in a worker: its limit besides the buffers


def _layout(n_samples: int, n: int, ny: int) -> tuple[list[tuple[str, tuple[int, int], int]], int]:
    out, offset = [], 0
    for name in _FIELDS:
        shape = (n_samples, ny if name == "y" else n)
        out.append((name, shape, offset))
        offset += shape[0] * shape[1] * 8
    return out, max(offset, 8)


def _views(buf: mmap.mmap, layout: list) -> dict[str, np.ndarray]:
    return {name: np.frombuffer(buf, dtype=float, count=shape[0] * shape[1],
                                offset=off).reshape(shape) for name, shape, off in layout}


def _signal_name(code: int | None) -> str:
    if code is None:
        return "unknown exit status"
    if code < 0:
        try:
            return f"signal {signal.Signals(-code).name} (exit code {code})"
        except ValueError:
            return f"signal {-code} (exit code {code})"
    return f"exit code {code}; the FMU called exit({code})?"


class RemoteTrials:
    """Trials of one law run by the worker, over buffers shared with the master.

    Made by :meth:`IsolatedFmuPlant.trial_session`; ``buffers`` are the arrays the
    worker writes (``y, u, u_ff, e, de, kp, kd``, each ``(n_samples, n_signals)``).
    """

    def __init__(self, owner: IsolatedFmuPlant, buffers: dict[str, np.ndarray], dt: float,
                 generation: int, native: bool) -> None:
        self._owner = owner
        self.buffers = buffers
        self.dt = dt
        self.native = native
        self._generation = generation

    def time_reached(self) -> float:
        """Time (s) of the last sample whose outputs the worker recorded."""
        rows = np.flatnonzero(np.isfinite(self.buffers["y"]).all(axis=1))
        return float(rows[-1] * self.dt) if rows.size else 0.0

    def run(self, iteration: int) -> str | None:
        """Run trial ``iteration`` from ``buffers["u_ff"]``; the failure message or None."""
        owner = self._owner
        if owner._generation != self._generation or not owner._alive():
            return (f"{owner.path}: the FMU's worker process is gone (it failed in an earlier "
                    f"trial); trial {iteration} not run")
        owner.trial = iteration
        try:
            failure, caught = owner._request(("run", iteration), f"trial {iteration}",
                                             deadline=time.monotonic() + owner.timeout,
                                             where=self.time_reached)
        except FmuError as exc:
            return str(exc)
        for category, message in caught:
            warnings.warn(message, category, stacklevel=2)
        return failure


class IsolatedFmuPlant(ClosesOnExit):
    """A :class:`~ilc_cosim.plants.FmuPlant` in a worker process.

    Parameters
    ----------
    path : path-like
        The ``.fmu`` file.
    inputs, outputs, velocity_of, parameters, start_values
        As for :class:`~ilc_cosim.plants.FmuPlant`.
    timeout : float
        Seconds one trial (and loading the FMU, and setting up a law's trials) may take;
        then the worker is killed and the trial fails.
    memory_limit_mb : float or None
        Address-space limit of the worker, MB (``RLIMIT_AS``); an FMU that allocates
        beyond it fails (its allocations return NULL). None: no limit.

    Raises
    ------
    FmuError
        If the FMU cannot be loaded (the worker's message).
    FmuFailure
        If the worker dies, calls ``exit()`` or hangs while loading the FMU.
    ConfigError
        If a parameter value is outside the FMU's declared range.

    Notes
    -----
    The worker dies with the master (:func:`~ilc_cosim.master.workers.watch_parent`), and
    its temporary folder ``ilc_isolated_<master pid>_*`` is removed by the worker then, or
    else by the next isolated plant started once the master is gone. Ctrl-C in the master
    kills the worker (it may be hung) and raises :class:`KeyboardInterrupt`.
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
        timeout: float = 60.0,
        memory_limit_mb: float | None = None,
        **fmu_options: Any,
    ) -> None:
        if not (isinstance(timeout, (int, float)) and timeout > 0):
            raise FmuError(f"{path}: timeout: expected a number of seconds > 0, got {timeout!r}")
        self.path = Path(path)
        self.timeout = float(timeout)
        self.memory_limit_mb = memory_limit_mb
        self._kwargs = dict(path=str(path), inputs=tuple(inputs), outputs=tuple(outputs),
                            velocity_of=dict(velocity_of or {}),
                            parameters=dict(parameters or {}),
                            start_values=dict(start_values or {}),
                            **fmu_options)  # scales, interface, solver, ... (FmuPlant's)
        self._ctx = mp.get_context("spawn")
        self._proc: Any = None
        self._conn: Any = None
        self._workdir: Path | None = None
        self._generation = 0
        self._deadline = 0.0
        self._closed = False
        self.trial = 0
        self.t = 0.0
        info = self._start()
        self.input_names: tuple[str, ...] = tuple(info["input_names"])
        self.output_names: tuple[str, ...] = tuple(info["output_names"])
        self.velocity_of: dict[str, str] = dict(info["velocity_of"])
        self.model_name: str = info["model_name"]
        self.fmi_version: int = info["fmi_version"]
        self.checksum: str = info["checksum"]
        self.input_limits = info["input_limits"]
        self.interface: str = info.get("interface", "co_simulation")
        self._y = np.zeros(len(self.output_names))

    # -- worker management -------------------------------------------------------------
    def _start(self) -> dict:
        self._stop()
        remove_stale_dirs("ilc_isolated_")  # folders of masters that were killed
        self._workdir = Path(tempfile.mkdtemp(prefix=owned_temp_prefix("ilc_isolated_")))
        parent, child = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker_main, args=(
            child, self._kwargs, str(self._workdir), os.getpid(), self.memory_limit_mb),
            daemon=True)
        proc.start()
        child.close()
        self._proc, self._conn = proc, parent
        self._generation += 1
        return self._request(None, "loading the FMU", deadline=time.monotonic() + self.timeout)

    def _alive(self) -> bool:
        return self._proc is not None and self._proc.is_alive()

    def _stop(self, kill: bool = False) -> None:
        proc, conn = self._proc, self._conn
        self._proc = self._conn = None
        if proc is not None:
            if not kill and proc.is_alive():
                try:
                    conn.send(("close",))
                except (OSError, ValueError):
                    pass
                proc.join(5.0)
            if proc.is_alive():
                proc.kill()
            proc.join(5.0)
            proc.close()
        if conn is not None:
            conn.close()
        if self._workdir is not None:
            shutil.rmtree(self._workdir, ignore_errors=True)
            self._workdir = None

    def _ensure(self) -> None:
        if self._closed:
            raise FmuError(f"{self.path}: the plant is closed")
        if not self._alive():
            self._start()

    def _request(self, msg: tuple | None, what: str, *, deadline: float,
                 where: Any = None) -> Any:
        """Send ``msg`` (None: only wait) and return the worker's answer, or raise."""
        conn, proc = self._conn, self._proc
        if msg is not None:
            try:
                conn.send(msg)
            except (OSError, ValueError):
                pass  # the worker is gone: reported below
        try:
            while True:
                if conn.poll(_POLL):
                    try:
                        status, payload = conn.recv()
                    except (EOFError, OSError):
                        proc.join(1.0)
                        break
                    if status == "error":
                        raise FmuError(payload)
                    if status == "config_error":
                        raise ConfigError(payload)
                    return payload
                if not proc.is_alive():
                    break
                if time.monotonic() > deadline:
                    t = where() if where is not None else self.t
                    self._stop(kill=True)
                    raise FmuFailure(f"{self.path}: no answer within the timeout of "
                                     f"{self.timeout:g} s during {what} (at t = {t:.6g} s "
                                     "reached); the worker process was killed")
        except KeyboardInterrupt:  # Ctrl-C: the worker may be hung; the master decides
            self._stop(kill=True)
            raise
        code = proc.exitcode
        t = where() if where is not None else self.t
        self._stop(kill=True)
        limit = ("" if self.memory_limit_mb is None else
                 f"; the worker's memory limit is {self.memory_limit_mb:g} MB "
                 "(plant.memory_limit_mb)")
        raise FmuFailure(f"{self.path}: the FMU's worker process died ({_signal_name(code)}) "
                         f"during {what}, at t = {t:.6g} s reached{limit}")

    # -- per-trial protocol ---------------------------------------------------------------
    def trial_session(self, law: Any, r: np.ndarray, rd: np.ndarray, dt: float, *,
                      has_velocity: bool, compiled: bool = True,
                      native: bool = True, input_limits: tuple | None = None) -> RemoteTrials:
        """Set up, in the worker, the trials of ``law`` (see :class:`RemoteTrials`).

        Starts a fresh worker if the previous one died.
        """
        self._ensure()
        n_samples, n = r.shape
        layout, size = _layout(n_samples, n, len(self.output_names))
        shm_dir = "/dev/shm" if os.path.isdir("/dev/shm") else None
        fd, name = tempfile.mkstemp(prefix="ilc_trial_", dir=shm_dir)
        try:
            os.ftruncate(fd, size)
            buf = mmap.mmap(fd, size)
            os.close(fd)
            fd = -1
            msg = ("session", name, layout, law, np.ascontiguousarray(r),
                   np.ascontiguousarray(rd), float(dt), bool(has_velocity), bool(compiled),
                   bool(native), input_limits)
            native = self._request(msg, f"setting up the trials of law {law.name!r}",
                                   deadline=time.monotonic() + self.timeout)
        finally:
            if fd >= 0:
                os.close(fd)
            os.unlink(name)
        return RemoteTrials(self, _views(buf, layout), float(dt), self._generation, native)

    # -- per-step protocol (Plant) -----------------------------------------------------------
    def reset(self) -> None:
        """Return to t = 0 (starts a fresh worker if the previous one died)."""
        self._ensure()
        self.trial += 1
        self._deadline = time.monotonic() + self.timeout
        self._request(("reset",), f"the reset before trial {self.trial}", deadline=self._deadline)
        self.t = 0.0

    def read(self, out: np.ndarray) -> None:
        """Write the current outputs into ``out``."""
        self._check()
        np.copyto(out, self._request(("read",), f"trial {self.trial} (reading the outputs)",
                                     deadline=self._deadline))

    def step(self, u: np.ndarray, dt: float) -> None:
        """Apply ``u`` and advance by ``dt`` seconds in the worker."""
        self._check()
        self._request(("step", np.array(u, dtype=float), float(dt)),
                      f"trial {self.trial} (doStep)", deadline=self._deadline)
        self.t += dt

    def _check(self) -> None:
        if self._closed:
            raise FmuError(f"{self.path}: the plant is closed")
        if not self._alive():
            raise FmuError(f"{self.path}: the FMU's worker process is gone (trial {self.trial})")

    def close(self) -> None:
        """Stop the worker (it frees the FMU) and delete its files (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._stop()



# -- the worker ------------------------------------------------------------------------------
def _worker_main(conn: Any, kwargs: dict, workdir: str, master: int,
                 memory_limit_mb: float | None) -> None:  # pragma: no cover - subprocess
    """Serve requests of an :class:`IsolatedFmuPlant` until ``close`` or end of pipe."""
    from ilc_cosim.master.workers import limit_memory, watch_parent

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the master decides when to stop
    watch_parent(workdir, parent=master)  # die with the master, removing the folder
    tempfile.tempdir = workdir  # extracted FMU files go where the master cleans up
    from ilc_cosim.plants.fmu_plant import FmuPlant

    global _MEMORY_LIMIT_MB
    _MEMORY_LIMIT_MB = memory_limit_mb
    limit_memory(memory_limit_mb)
    try:
        plant = FmuPlant(**kwargs)
    except ConfigError as exc:
        conn.send(("config_error", str(exc)))
        return
    except FmuError as exc:
        conn.send(("error", str(exc)))
        return
    except Exception as exc:
        conn.send(("error", f"{kwargs['path']}: {type(exc).__name__}: {exc}"))
        return
    conn.send(("ok", {
        "input_names": plant.input_names, "output_names": plant.output_names,
        "velocity_of": plant.velocity_of, "model_name": plant.model_name,
        "fmi_version": plant.fmi_version, "checksum": plant.checksum,
        "input_limits": plant.input_limits, "interface": plant.interface,
    }))
    y = np.zeros(len(plant.output_names))
    runner = None
    try:
        while True:
            try:
                msg = conn.recv()
            except (EOFError, OSError):
                break
            op = msg[0]
            if op == "close":
                break
            try:
                reply, runner = _serve(op, msg, plant, y, runner)
                conn.send(("ok", reply))
            except FmuError as exc:
                conn.send(("error", str(exc)))
            except Exception as exc:
                conn.send(("error", f"{kwargs['path']}: {op}: {type(exc).__name__}: {exc}"))
    finally:
        plant.close()
        conn.close()


def _serve(op: str, msg: tuple, plant: Any, y: np.ndarray, runner: Any) -> tuple[Any, Any]:
    """Answer one request; returns the reply and the (possibly new) trial runner."""
    if op == "reset":
        plant.reset()
        return None, runner
    if op == "read":
        plant.read(y)
        return y, runner
    if op == "step":
        plant.step(msg[1], msg[2])
        return None, runner
    if op == "session":
        from ilc_cosim.master.trial import TrialRunner
        from ilc_cosim.master.workers import limit_memory

        _, name, layout, law, r, rd, dt, has_velocity, compiled, native, limits = msg
        with open(name, "r+b") as fh:
            size = os.fstat(fh.fileno()).st_size
            if _MEMORY_LIMIT_MB is not None:  # the limit is besides the signal buffers
                limit_memory(_MEMORY_LIMIT_MB + size / 2**20)
            buf = mmap.mmap(fh.fileno(), 0)
        runner = TrialRunner(plant, law, r, rd, dt, has_velocity=has_velocity,
                             compiled=compiled, native=native, buffers=_views(buf, layout),
                             input_limits=limits)
        return runner.native, runner
    if op == "run":
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            failure = runner.run_in_place(msg[1])
        return (failure, [(w.category, str(w.message)) for w in record]), runner
    raise FmuError(f"unknown request {op!r}")

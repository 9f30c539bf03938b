"""The local process pool of a sweep: a dead worker fails only the point it was running.

Each worker (a ``spawn`` process) runs one point at a time, sent over its own pipe, so the
parent always knows which point a worker holds. A worker that dies (a segfaulting
in-process FMU, the OOM killer, ``kill -9``) becomes a ``failed`` record of *that* point
with the reason, as Dask records a point whose worker died; a fresh worker takes its
place and the sweep goes on. Workers ignore Ctrl-C (the parent decides: it stops them and
re-raises) and die with the parent (:func:`~ilc_cosim.master.workers.watch_parent`).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections import deque
from collections.abc import Callable
from multiprocessing.connection import wait
from typing import Any

__all__ = ["run_pool", "death_reason"]

Sink = Callable[[dict], None]


def death_reason(code: int | None) -> str:
    """Why a worker process ended, from its exit code (negative: the signal)."""
    if code is None:
        return "the worker process vanished"
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"the worker process died running the point ({name}, exit code {code})"
    return f"the worker process ended running the point (exit code {code})"


def _worker(conn: Any, parent: int, fn: Callable[[dict], dict]) -> None:  # pragma: no cover
    """Run the points sent over ``conn`` until ``None`` or the end of the pipe."""
    from ilc_cosim.master.workers import watch_parent

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides when to stop
    watch_parent(parent=parent)
    while True:
        try:
            point = conn.recv()
        except (EOFError, OSError):
            break
        if point is None:
            break
        conn.send(fn(point))
    conn.close()


class _Slot:
    def __init__(self, ctx: Any, fn: Callable[[dict], dict]) -> None:
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, os.getpid(), fn), daemon=True)
        self.proc.start()
        child.close()
        self.point: dict | None = None

    def stop(self, kill: bool = False) -> None:
        if not kill and self.proc.is_alive():
            try:
                self.conn.send(None)
            except (OSError, ValueError):
                pass
            self.proc.join(5.0)
        if self.proc.is_alive():
            self.proc.kill()
        self.proc.join(5.0)
        self.conn.close()


def run_pool(todo: list[dict], sink: Sink, workers: int, fn: Callable[[dict], dict],
             failed: Callable[[dict, str], dict]) -> None:
    """Run ``fn`` on every point of ``todo`` in ``workers`` processes; ``sink`` each
    result in the parent as it arrives.

    Parameters
    ----------
    todo : list of dict
        Points (picklable).
    sink : callable
        Called in this process with each record.
    workers : int
        Pool size.
    fn : callable
        A top-level function ``point -> record``.
    failed : callable
        ``(point, reason) -> record`` of a point whose worker died.
    """
    ctx = mp.get_context("spawn")
    queue = deque(todo)
    slots = [_Slot(ctx, fn) for _ in range(max(1, min(workers, len(todo))))]
    try:
        for slot in slots:
            _feed(slot, queue)
        while any(s.point is not None for s in slots):
            busy = [s for s in slots if s.point is not None]
            ready = set(wait([s.conn for s in busy] + [s.proc.sentinel for s in busy]))
            for i, slot in enumerate(slots):
                if slot.point is None:
                    continue
                if slot.conn in ready:
                    try:
                        record = slot.conn.recv()
                    except (EOFError, OSError):  # died while answering: see below
                        record = None
                    if record is not None:
                        slot.point = None
                        sink(record)
                        _feed(slot, queue)
                        continue
                if slot.proc.sentinel in ready or not slot.proc.is_alive():
                    slot.proc.join(1.0)
                    point, slot.point = slot.point, None
                    sink(failed(point, death_reason(slot.proc.exitcode)))
                    slot.stop(kill=True)
                    if queue:  # a fresh worker takes over
                        slots[i] = _Slot(ctx, fn)
                        _feed(slots[i], queue)
    except BaseException:  # Ctrl-C, a failing sink: stop every worker now
        for slot in slots:
            slot.stop(kill=True)
        raise
    for slot in slots:
        slot.stop()


def _feed(slot: _Slot, queue: deque) -> None:
    if queue:
        slot.point = queue.popleft()
        try:
            slot.conn.send(slot.point)
        except (OSError, ValueError):
            pass  # the worker is gone: its sentinel reports it

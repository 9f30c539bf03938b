"""Writing the run store in a background thread, while the next trial runs.

A trial of the compiled loop runs in C with the GIL released, so the writes of the
previous trial (about 2 MB to the page cache, then two flushes) overlap with it instead
of adding to the run's time. The thread does every HDF5 call of the writer, in the order
they were asked for, so the commit protocol of :mod:`ilc_cosim.results.h5store` is
unchanged: a trial still waiting in the queue when the process dies is simply not
committed, as if the process had died a moment earlier. The queue holds at most
``depth`` trials, so memory stays flat; an error in the thread is raised by the next
call.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable

from ilc_cosim.results.h5store import StoreWriter

__all__ = ["BackgroundWriter"]


class BackgroundWriter:
    """Runs the calls of a :class:`StoreWriter` in one background thread.

    Parameters
    ----------
    writer : StoreWriter
    depth : int
        Calls that may wait in the queue before :meth:`append` blocks.

    Attributes
    ----------
    busy_seconds : float
        Time the thread spent writing (it overlaps with the trials).
    """

    def __init__(self, writer: StoreWriter, depth: int = 2) -> None:
        self._writer = writer
        self._queue: queue.Queue[tuple[Callable, tuple] | None] = queue.Queue(depth)
        self._error: BaseException | None = None
        self.busy_seconds = 0.0
        self._thread = threading.Thread(target=self._work, name="ilc-run-store", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while True:
            item = self._queue.get()
            try:
                if item is None:
                    return
                if self._error is None:
                    t0 = time.perf_counter()
                    item[0](*item[1])
                    self.busy_seconds += time.perf_counter() - t0
            except BaseException as exc:  # handed to the main thread
                self._error = exc
            finally:
                self._queue.task_done()

    def _put(self, fn: Callable, *args) -> None:
        self._raise()
        if not self._thread.is_alive():
            raise RuntimeError("the run store's writer thread has stopped")
        self._queue.put((fn, args))

    def _raise(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def append(self, *args) -> None:
        """:meth:`StoreWriter.append`, queued (the arrays must not change afterwards)."""
        self._put(self._writer.append, *args)

    def set_verdict(self, *args) -> None:
        """:meth:`StoreWriter.set_verdict`, queued."""
        self._put(self._writer.set_verdict, *args)

    def flush(self) -> None:
        """Wait until every queued call is done; raise the thread's error, if any."""
        self._queue.join()
        self._raise()

    def close(self) -> None:
        """Finish the queued calls, stop the thread and close the writer."""
        try:
            if self._thread.is_alive():
                self._queue.join()
                self._queue.put(None)
                self._thread.join()
        finally:
            self._writer.close()
        self._raise()

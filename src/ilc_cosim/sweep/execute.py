"""Run a sweep: serially, on a local process pool (default) or on Dask distributed.

Every executor ships the same top-level :func:`~ilc_cosim.sweep.point.run_point` with a
plain dict per point; the parent process writes each result as it arrives. The FMU of a
built-in model is built (or found cached) once in the parent before dispatch, so the
workers load it from the cache.
"""

from __future__ import annotations

import logging
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ilc_cosim.exceptions import ConfigError, IlcError
from ilc_cosim.sweep.point import failed_record, run_point
from ilc_cosim.sweep.sampling import SweepPlan, build_plan
from ilc_cosim.sweep.spec import SweepSpec, load_sweep
from ilc_cosim.sweep.store import SweepStore, load_points

__all__ = ["SweepResult", "run_sweep", "EXECUTORS"]

EXECUTORS = ("local", "dask", "serial")
Sink = Callable[[dict], None]


@dataclass(frozen=True)
class SweepResult:
    """What a sweep run left on disk.

    Attributes
    ----------
    out_dir : Path
    spec_hash : str
    points : tuple of dict
        Every finished point record (this run and earlier ones), by index.
    computed : tuple of int
        Indices computed by this call (the others were already on disk).
    missing : tuple of int
        Indices still without a result (the cluster failed, or had no worker left).
    stopped : str
        Why the sweep stopped before every point finished ("" when it did not), e.g.
        no Dask worker left for ``worker_timeout`` s.
    """

    out_dir: Path
    spec_hash: str
    points: tuple[dict, ...]
    computed: tuple[int, ...]
    missing: tuple[int, ...]
    stopped: str = ""

    def count(self, status: str) -> int:
        """Number of points with ``status`` ("ok", "diverged", "failed")."""
        return sum(1 for p in self.points if p["status"] == status)

    @property
    def complete(self) -> bool:
        """True when every point has a result."""
        return not self.missing


def _prepare(plan: SweepPlan) -> None:
    plant = plan.config.plant
    if plant.model is not None and plant.backend == "fmu":
        from ilc_cosim.export import ensure_fmu

        ensure_fmu(plant.model, fmi_version=plant.fmi_version, n_substeps=plant.n_substeps)


def _run_serial(todo: list[dict], sink: Sink, workers: int | None, scheduler: str | None,
                worker_timeout: float = 0.0) -> None:
    for point in todo:
        sink(run_point(point))


def _run_local(todo: list[dict], sink: Sink, workers: int | None, scheduler: str | None,
               worker_timeout: float = 0.0) -> None:
    from ilc_cosim.sweep.pool import run_pool

    n = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    run_pool(todo, sink, n, run_point, failed_record)  # a dead worker fails its point only


#: seconds a Dask sweep waits with no worker left before it stops (completed points kept)
WORKER_TIMEOUT = 60.0


def _run_dask(todo: list[dict], sink: Sink, workers: int | None, scheduler: str | None,
              worker_timeout: float = WORKER_TIMEOUT) -> str:
    try:
        from distributed import Client, LocalCluster
        from distributed.scheduler import KilledWorker
    except ImportError:
        raise IlcError("executor 'dask' needs dask distributed: pip install 'dask[distributed]'"
                       ) from None
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(  # loopback only, no dashboard
            n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
            host="127.0.0.1", dashboard_address=None, silence_logs=logging.ERROR,
        )
        client = Client(cluster)
    try:
        futures = client.map(run_point, todo, pure=False)
        by_key = {f.key: p for f, p in zip(futures, todo, strict=True)}

        def collect(fut) -> None:
            try:
                sink(fut.result())
            except KilledWorker as exc:  # the point killed its workers: record it
                sink(failed_record(by_key[fut.key], f"worker died running the point: {exc}"))
            except Exception:  # cluster trouble: left missing, a rerun computes it
                pass

        return _collect_dask(client, futures, collect, worker_timeout)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _collect_dask(client: Any, futures: list, collect: Callable[[Any], None],
                  worker_timeout: float) -> str:
    """Collect ``futures`` as they finish; stop once the cluster has had no worker for
    ``worker_timeout`` s. Returns why it stopped early ("" if every point finished)."""
    from distributed import wait

    pending = set(futures)
    alone_since: float | None = None
    while pending:
        try:
            done, pending = wait(pending, timeout=1.0, return_when="FIRST_COMPLETED")
        except TimeoutError:  # distributed's TimeoutError is the built-in one
            done = set()
        for fut in done:
            collect(fut)
        if done or not pending:
            alone_since = None
            continue
        if client.scheduler_info().get("workers"):
            alone_since = None
        elif alone_since is None:
            alone_since = time.monotonic()
        elif time.monotonic() - alone_since > worker_timeout:
            for fut in pending:
                fut.cancel()
            return (f"no Dask worker left for {worker_timeout:g} s (scheduler "
                    f"{client.scheduler.address}); stopped with {len(pending)} points not "
                    "computed: start workers and rerun to resume")
    return ""


_RUNNERS = {"serial": _run_serial, "local": _run_local, "dask": _run_dask}


def run_sweep(
    spec: SweepSpec | str | Path,
    *,
    out_dir: str | Path,
    executor: str = "local",
    workers: int | None = None,
    scheduler: str | None = None,
    quiet: bool = False,
    worker_timeout: float = WORKER_TIMEOUT,
) -> SweepResult:
    """Run every point of a sweep not yet in ``out_dir``.

    Parameters
    ----------
    spec : SweepSpec, str or Path
        A sweep, or the path of a sweep TOML file.
    out_dir : str or Path
        Output directory; rerunning into it with the same spec computes only the missing
        points.
    executor : {"local", "dask", "serial"}
        Local process pool (spawn context), Dask distributed, or this process.
    workers : int or None
        Local pool size, or the workers of the Dask ``LocalCluster`` started when no
        ``scheduler`` is given; default ``os.cpu_count()``.
    scheduler : str or None
        Address of a running Dask scheduler (``tcp://host:8786``); implies ``"dask"``.
        Its workers need ilc-cosim installed and the same paths for files the experiment
        names (FMUs, reference CSVs).
    quiet : bool
        No progress bar.
    worker_timeout : float
        Dask: seconds to wait while the cluster has no worker left; then the sweep stops,
        the finished points kept and the reason in :attr:`SweepResult.stopped`.

    Returns
    -------
    SweepResult

    Raises
    ------
    ConfigError
        For a bad spec, a bad executor, or an output directory of another sweep.
    """
    if scheduler is not None:
        executor = "dask"
    if executor not in EXECUTORS:
        raise ConfigError(f"executor: expected one of {', '.join(EXECUTORS)}, got {executor!r}")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise ConfigError(f"workers: expected an integer >= 1, got {workers!r}")
    if not isinstance(spec, SweepSpec):
        spec = load_sweep(spec)
    plan = build_plan(spec)
    store = SweepStore(out_dir, plan)
    todo = [p for p in plan.points if p["index"] not in store.done]
    computed: list[int] = []
    stopped = ""
    if todo:
        _prepare(plan)
        bar = _progress(len(todo), spec.name, quiet)
        counts = {"ok": 0, "diverged": 0, "failed": 0}

        def sink(record: dict) -> None:
            store.write_point(record)
            computed.append(record["index"])
            counts[record["status"]] = counts.get(record["status"], 0) + 1
            if bar is not None:
                bar.set_postfix(counts, refresh=False)
                bar.update(1)

        try:
            stopped = _RUNNERS[executor](todo, sink, workers, scheduler, worker_timeout) or ""
        finally:
            if bar is not None:
                bar.close()
    from ilc_cosim.sweep.summary import write_summary

    points = tuple(p for p in load_points(store.out_dir) if p.get("spec_hash") == plan.spec_hash)
    write_summary(store.out_dir)
    done = {p["index"] for p in points}
    missing = tuple(i for i in range(len(plan.points)) if i not in done)
    return SweepResult(store.out_dir, plan.spec_hash, points, tuple(sorted(computed)), missing,
                       stopped)


def _progress(total: int, name: str, quiet: bool):
    from ilc_cosim.master.progress import progress

    return progress(total, name, "point", quiet=quiet)

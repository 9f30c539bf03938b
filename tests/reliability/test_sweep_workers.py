"""Sweep workers: a local-pool worker that dies fails only its point (recorded with the
reason) and the sweep goes on; workers die with a killed parent; Ctrl-C exits 130 with the
finished points kept; a Dask sweep with no worker left stops after a stated timeout; the
clusters the project starts listen on loopback only."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from reliability_helpers import misbehave_experiment
from test_isolation import _children, _wait_for, _wait_gone
from tomli_w_fallback import dumps

from ilc_cosim.sweep import load_points, run_sweep


def _sweep(tmp_path: Path, fmu: Path, modes: list[int], name: str = "mb") -> Path:
    base = misbehave_experiment(fmu, "none", isolated=False, iterations=2)
    (tmp_path / "exp.toml").write_text(dumps(base))
    spec = tmp_path / f"{name}.toml"
    spec.write_text(f"""
base = "exp.toml"
name = "{name}"
seed = 1
[[vary]]
kind = "grid"
target = "plant"
param = "mode"
values = {[float(m) for m in modes]}
""")
    return spec


def test_dead_pool_worker_fails_only_its_point_and_the_sweep_goes_on(misbehave_fmu, tmp_path):
    # mode 4: the in-process (isolated = false) FMU segfaults, killing its pool worker
    spec = _sweep(tmp_path, misbehave_fmu, [0, 4, 0, 4, 0, 0])
    res = run_sweep(spec, out_dir=tmp_path / "out", executor="local", workers=2, quiet=True)
    assert res.missing == ()  # before: "n of 6 computed, missing ..." without a reason
    status = {p["index"]: p["status"] for p in res.points}
    assert status == {0: "ok", 1: "failed", 2: "ok", 3: "failed", 4: "ok", 5: "ok"}
    for i in (1, 3):
        reason = res.points[i]["reason"]
        assert "worker process died running the point (SIGSEGV" in reason, reason


def _sweep_cli(spec: Path, out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "ilc_cosim.cli", "sweep", str(spec), "--out", str(out),
         "--workers", "2", "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE)


def test_killed_sweep_parent_takes_its_workers_and_tracker_along(misbehave_fmu, tmp_path):
    spec = _sweep(tmp_path, misbehave_fmu, [3, 3, 3])  # every point hangs in its worker
    proc = _sweep_cli(spec, tmp_path / "out")
    try:
        _wait_for(proc.stderr, b"misbehave: hanging", 90)
        children = _children(proc.pid)  # the pool workers and the resource tracker
        assert len(children) >= 2, children
        proc.kill()
        proc.wait(10)
        # workers look at their parent every 0.2 s (master.workers.WATCH_INTERVAL) and
        # Linux also sends them SIGKILL (PR_SET_PDEATHSIG); 10 s is slack for a busy box
        left = _wait_gone(children, 10)
    finally:
        proc.kill()
    assert not left, [Path(f"/proc/{p}/cmdline").read_bytes()[:200] for p in left]


def test_ctrl_c_stops_a_sweep_with_exit_130_and_keeps_finished_points(misbehave_fmu, tmp_path):
    spec = _sweep(tmp_path, misbehave_fmu, [0, 0, 3, 3, 0])  # points 2 and 3 hang
    proc = _sweep_cli(spec, tmp_path / "out")
    try:
        seen = _wait_for(proc.stderr, b"misbehave: hanging", 90)
        if seen.count(b"misbehave: hanging") < 2:
            _wait_for(proc.stderr, b"misbehave: hanging", 30)
        children = _children(proc.pid)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err.decode()[-1000:]
    lines = [ln for ln in err.decode().splitlines() if not ln.startswith("misbehave:")]
    assert lines == [f"interrupted: 2 finished points are saved in {tmp_path / 'out'}; rerun "
                     "the same command to compute the others"], lines
    assert [p["index"] for p in load_points(tmp_path / "out")] == [0, 1]
    assert not _wait_gone(children, 10)


def test_dask_sweep_with_no_worker_left_stops_after_the_timeout(misbehave_fmu, tmp_path,
                                                                monkeypatch):
    distributed = pytest.importorskip("distributed")
    import ilc_cosim.sweep.store as store

    spec = _sweep(tmp_path, misbehave_fmu, [0, 3, 0])  # point 1 hangs its worker
    cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                       host="127.0.0.1", dashboard_address=None)
    real = store.SweepStore.write_point

    def write_then_retire(self, record):  # after the first point, every worker goes
        real(self, record)
        cluster.scale(0)

    monkeypatch.setattr(store.SweepStore, "write_point", write_then_retire)
    box: dict = {}

    def go() -> None:
        box["res"] = run_sweep(spec, out_dir=tmp_path / "out", scheduler=cluster.scheduler_address,
                               quiet=True, worker_timeout=2.0)

    t0 = time.monotonic()
    thread = threading.Thread(target=go, daemon=True)
    thread.start()
    thread.join(90)  # before: waited forever
    try:
        assert not thread.is_alive(), "the sweep still waits with no worker left"
    finally:
        cluster.close()
    res = box["res"]
    assert "no Dask worker left for 2 s" in res.stopped and "rerun to resume" in res.stopped
    assert len(res.points) >= 1 and res.missing  # the finished point is kept
    assert time.monotonic() - t0 < 60


def test_dask_cluster_the_project_starts_listens_on_loopback_only(misbehave_fmu, tmp_path,
                                                                  monkeypatch):
    distributed = pytest.importorskip("distributed")
    seen: dict = {}

    class Recording(distributed.LocalCluster):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            seen["kwargs"] = kw
            seen["addresses"] = [self.scheduler_address] + [
                w.worker_address for w in self.workers.values()]

    monkeypatch.setattr(distributed, "LocalCluster", Recording)
    spec = _sweep(tmp_path, misbehave_fmu, [0])
    res = run_sweep(spec, out_dir=tmp_path / "out", executor="dask", workers=1, quiet=True)
    assert res.count("ok") == 1
    assert seen["kwargs"]["host"] == "127.0.0.1" and seen["kwargs"]["dashboard_address"] is None
    assert len(seen["addresses"]) == 2
    assert all(a.startswith("tcp://127.0.0.1:") for a in seen["addresses"]), seen["addresses"]

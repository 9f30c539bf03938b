"""Third-party FMUs run isolated by default; in the worker an ``exit()``, a leak past the
memory limit and a hang are FMU failures (exit 3); Ctrl-C saves the completed trials
(exit 130); the workers die with their master and their folders do not outlive it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
from reliability_helpers import misbehave_experiment
from tomli_w_fallback import dumps

from ilc_cosim.config import parse_experiment
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.results.run_store import load_run


def _toml(tmp_path: Path, fmu: Path, mode: str, **kw) -> Path:
    path = tmp_path / f"{mode}.toml"
    path.write_text(dumps(misbehave_experiment(fmu, mode, **kw)))
    return path


def _cli(toml: Path, out: Path, *extra: str, **popen) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "ilc_cosim.cli", "run", str(toml), "--out", str(out),
         "--no-report", *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, **popen)


def _own_lines(err: str) -> list[str]:
    """stderr lines of ilc-cosim (not the test FMU's own ``misbehave:`` notes)."""
    return [ln for ln in err.strip().splitlines() if ln and not ln.startswith("misbehave:")]


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def _wait_for(stream, needle: bytes, timeout: float) -> bytes:
    """Read ``stream`` (a pipe) until ``needle`` appears; what was read."""
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(stream, selectors.EVENT_READ)
    seen = b""
    end = time.monotonic() + timeout
    while needle not in seen:
        left = end - time.monotonic()
        if left <= 0 or not sel.select(left):
            pytest.fail(f"{needle!r} not seen within {timeout} s: {seen[-500:]!r}")
        chunk = os.read(stream.fileno(), 65536)
        if not chunk:
            pytest.fail(f"stream closed before {needle!r}: {seen[-500:]!r}")
        seen += chunk
    return seen


def test_third_party_fmus_are_isolated_by_default(misbehave_fmu) -> None:
    third = parse_experiment(misbehave_experiment(misbehave_fmu, isolated=None))
    assert third.plant.isolated is True
    from ilc_cosim.config import paper_experiment

    assert paper_experiment().plant.isolated is False  # the project's own FMU: in-process
    forced = parse_experiment(misbehave_experiment(misbehave_fmu, isolated=False))
    assert forced.plant.isolated is False


def test_segfault_with_the_default_settings_is_exit_3_not_a_crash(misbehave_fmu, tmp_path):
    toml = _toml(tmp_path, misbehave_fmu, "segfault", isolated=None, fail_trial=2)
    proc = _cli(toml, tmp_path / "run", "--quiet")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 3, err.decode()  # before: -11, the master itself crashed
    (line,) = _own_lines(err.decode())
    assert "Misbehave.fmu" in line and "SIGSEGV" in line and "trial 2" in line, line
    run = load_run(tmp_path / "run")
    assert run.info["laws"][0]["verdict"]["status"] == "fmu_error"


def test_fmu_calling_exit_is_an_fmu_failure_not_a_silent_success(misbehave_fmu, tmp_path):
    toml = _toml(tmp_path, misbehave_fmu, "exit", isolated=None, fail_trial=2)
    proc = _cli(toml, tmp_path / "run", "--quiet")
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 3, (out, err)  # before: 0, no output, no run
    (line,) = _own_lines(err.decode())
    assert "worker process died (exit code 0; the FMU called exit(0)?)" in line, line
    assert "trial 2" in line
    run = load_run(tmp_path / "run")  # the completed trial is kept
    assert run.complete_trials("pd0") == 2 and run.trial("pd0", 2).y.shape[0] > 0


def test_leaking_fmu_is_stopped_by_the_worker_memory_limit(misbehave_fmu) -> None:
    # 4 MiB per step over 100 steps per trial: 400 MB a trial without a limit; the worker
    # starts at ~330 MB of address space (measured VmPeak), so 600 MB stops it in trial 1
    cfg = parse_experiment(misbehave_experiment(misbehave_fmu, "leak", isolated=None,
                                                fail_at=0.0, iterations=2,
                                                memory_limit_mb=600.0))
    result = run_experiment(cfg, quiet=True)
    v = result.laws[0].verdict
    assert v.status == "fmu_error" and v.iterations == 1, v
    assert "out of memory" in v.reason or "memory limit is 600 MB" in v.reason, v.reason
    assert result.plant_info["memory_limit_mb"] == 600.0


class _StopAt:
    """A Python plant (y' = u) whose step raises KeyboardInterrupt in trial ``trial``, as
    Ctrl-C does between two steps of an in-process plant."""

    input_names, output_names, velocity_of = ("u",), ("y",), {}

    def __init__(self, trial: int) -> None:
        self.trial, self.k, self.y = trial, 0, 0.0

    def reset(self) -> None:
        self.k += 1
        self.y = 0.0

    def read(self, out: np.ndarray) -> None:
        out[0] = self.y

    def step(self, u: np.ndarray, dt: float) -> None:
        if self.k == self.trial and self.y != 0.0:
            raise KeyboardInterrupt
        self.y += float(u[0]) * dt

    def close(self) -> None:
        pass


def test_ctrl_c_between_steps_keeps_the_completed_trials(misbehave_fmu) -> None:
    from ilc_cosim.exceptions import RunInterrupted

    data = misbehave_experiment(misbehave_fmu, laws=2, iterations=5)
    data["plant"]["velocities"] = []
    data["stop"] = {"divergence_factor": 1e300}  # this toy loop is not the point
    cfg = parse_experiment(data)
    with pytest.raises(RunInterrupted) as info:
        run_experiment(cfg, quiet=True, plant=_StopAt(trial=3))
    result = info.value.result
    assert [len(lr.metrics) for lr in result.laws] == [2]  # law 2 never started
    v = result.laws[0].verdict
    assert v.status == "interrupted" and v.iterations == 2 and "trial 3" in v.reason


def test_ctrl_c_during_an_isolated_hang_saves_and_exits_130(misbehave_fmu, tmp_path):
    toml = _toml(tmp_path, misbehave_fmu, "hang", isolated=True, fail_trial=3, iterations=5)
    proc = _cli(toml, tmp_path / "run", "--quiet")
    try:
        _wait_for(proc.stderr, b"misbehave: hanging", 60)
        workers = _children(proc.pid)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    err = err.decode()
    assert proc.returncode == 130, err
    (line,) = _own_lines(err)
    out = tmp_path / "run"
    assert line == (f"interrupted: completed trials saved to {out.resolve()} (pd0 2); "
                    f"continue with ilc-cosim run --resume {out.resolve()}"), line
    run = load_run(out)  # the run store keeps the completed trials; a resume continues
    assert run.status == "interrupted" and run.complete_trials("pd0") == 2
    assert workers and not _wait_gone(workers, 10)  # the worker and the resource tracker


def _wait_gone(pids: list[int], timeout: float) -> list[int]:
    """Those of ``pids`` still alive after up to ``timeout`` s (a busy machine: slack)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end and any(_alive(p) for p in pids):
        time.sleep(0.1)
    return [p for p in pids if _alive(p)]


def _wait_for_trials(run_dir: Path, n: int, timeout: float) -> None:
    """Wait until the run being written holds ``n`` complete trials of its first law."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            run = load_run(run_dir)
            if run.complete_trials(run.law_names[0]) >= n:
                return
        except (ConfigError, OSError, KeyError):  # not created yet, or mid-creation
            pass
        time.sleep(0.05)
    pytest.fail(f"{run_dir}: no {n} complete trial(s) within {timeout} s")


def test_ctrl_c_in_process_saves_and_exits_130(misbehave_fmu, tmp_path) -> None:
    # 1 s trials, many iterations: interrupted once the run directory holds trial 1
    # (stderr is a pipe: no progress bar to watch, one line per law at its end)
    toml = _toml(tmp_path, misbehave_fmu, "none", isolated=False, iterations=20000,
                 duration=1.0)
    proc = _cli(toml, tmp_path / "run")
    try:
        _wait_for_trials(tmp_path / "run", 1, 60)
        # one press is enough, even when its KeyboardInterrupt lands in a callback that
        # swallows it (master.interrupt); the CI run that pressed once before the guard
        # went on for 11,933 trials
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    assert proc.returncode == 130, err[-2000:]
    last = err.decode().replace("\r", "\n").strip().splitlines()[-1]
    assert last.startswith(f"interrupted: completed trials saved to {tmp_path / 'run'}"), last
    run = load_run(tmp_path / "run")
    assert run.status == "interrupted" and run.complete_trials(run.law_names[0]) >= 1


def test_killed_master_takes_its_hung_worker_and_folder_along(misbehave_fmu, tmp_path):
    toml = _toml(tmp_path, misbehave_fmu, "hang", isolated=True, fail_trial=1)
    proc = _cli(toml, tmp_path / "run", "--quiet")
    try:
        _wait_for(proc.stderr, b"misbehave: hanging", 60)
        workers = _children(proc.pid)
        folders = list(Path(tempfile.gettempdir()).glob(f"ilc_isolated_{proc.pid}_*"))
        assert workers and folders
        proc.kill()  # SIGKILL: no cleanup code of the master runs
        proc.wait(10)
        # the worker's watchdog looks every 0.2 s (workers.WATCH_INTERVAL); 10 s is slack
        end = time.monotonic() + 10
        while time.monotonic() < end and (any(_alive(w) for w in workers)
                                          or any(f.exists() for f in folders)):
            time.sleep(0.1)
    finally:
        proc.kill()
    assert not any(_alive(w) for w in workers)
    assert not any(f.exists() for f in folders)


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_folders_of_dead_owners_are_removed_by_the_next_run(misbehave_fmu) -> None:
    from ilc_cosim.master.isolated import IsolatedFmuPlant
    from ilc_cosim.plants import FmuPlant

    root = Path(tempfile.gettempdir())
    dead = _dead_pid()
    stale = [root / f"ilc_isolated_{dead}_abc", root / f"ilc_fmu_{dead}_abc"]
    live = root / f"ilc_isolated_{os.getppid()}_abc"  # our parent is alive: kept
    for d in [*stale, live]:
        d.mkdir()
        (d / "x").write_text("left behind")
    try:
        with IsolatedFmuPlant(misbehave_fmu, inputs=["u"], outputs=["y"], timeout=30):
            pass
        with FmuPlant(misbehave_fmu, inputs=["u"], outputs=["y"]):
            pass
        assert not any(d.exists() for d in stale)
        assert live.exists()
    finally:
        import shutil

        for d in [*stale, live]:
            shutil.rmtree(d, ignore_errors=True)

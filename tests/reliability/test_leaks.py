"""Long campaigns leak nothing: flat memory over 500 trials against one FMU instance, no
file descriptor or temp directory left by FmuPlant / IsolatedFmuPlant open-close cycles.
(benchmarks/long_run.py is the 10,000-trial version.)"""

from __future__ import annotations

import multiprocessing
import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

from ilc_cosim.learning import FixedGains, LearningLaw
from ilc_cosim.master.trial import TrialRunner
from ilc_cosim.plants import FmuPlant

IO = {"inputs": ["tau1", "tau2", "tau3"], "outputs": ["q1", "q2", "q3", "qd1", "qd2", "qd3"]}


def _rss_kib() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError("no VmRSS")


def _fds() -> int:
    return len(os.listdir("/proc/self/fd"))


@pytest.fixture()
def private_tmp(tmp_path, monkeypatch) -> Path:
    """A temp folder of this test only (other processes' files do not count)."""
    root = tmp_path / "tmp"
    root.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(root))
    return root


@pytest.mark.parametrize("native", [True, False], ids=["compiled-loop", "python-loop"])
def test_500_trials_flat_memory(build_robot3r_fmu, private_tmp, native) -> None:
    t = np.arange(101) * 0.001
    r = np.column_stack([np.sin(t), 0.5 * np.sin(t), 0.2 * t])
    rd = np.column_stack([np.cos(t), 0.5 * np.cos(t), 0.2 + 0 * t])
    law = LearningLaw(name="pd", gains=FixedGains(kp=(500.0, 200.0, 50.0),
                                                  kd=(250.0, 80.0, 15.0)))
    with FmuPlant(build_robot3r_fmu(), **IO) as plant:
        runner = TrialRunner(plant, law, r, rd, 0.001, has_velocity=True, native=native)
        assert runner.native is native
        u_ff = np.zeros_like(r)
        for k in range(50):  # warm-up: allocator pools, caches
            runner.run(u_ff, k + 1)
        rss0, fds0 = _rss_kib(), _fds()
        for k in range(500):
            trial = runner.run(u_ff, k + 1)
            assert trial.failure is None
        growth = _rss_kib() - rss0
        assert growth < 3 * 1024, f"RSS grew by {growth} KiB over 500 trials"
        assert _fds() == fds0


def test_fmu_plant_open_close_cycles_leak_no_fd_or_temp_dir(build_robot3r_fmu, private_tmp):
    path = build_robot3r_fmu()
    with FmuPlant(path, **IO):  # warm-up (first dlopen, imports)
        pass
    fds0 = _fds()
    rss0 = _rss_kib()
    for _ in range(50):
        plant = FmuPlant(path, **IO)
        plant.reset()
        plant.step(np.zeros(3), 0.001)
        plant.close()
    assert _fds() == fds0
    assert os.listdir(private_tmp) == []
    assert _rss_kib() - rss0 < 20 * 1024


def test_isolated_open_close_cycles_leak_nothing(build_robot3r_fmu, private_tmp) -> None:
    from ilc_cosim.master.isolated import IsolatedFmuPlant

    path = build_robot3r_fmu()
    with IsolatedFmuPlant(path, **IO, timeout=60):  # starts multiprocessing's helper once
        pass
    fds0 = _fds()
    for _ in range(3):
        with IsolatedFmuPlant(path, **IO, timeout=60) as plant:
            y = np.zeros(6)
            plant.reset()
            plant.read(y)
    assert _fds() == fds0
    assert os.listdir(private_tmp) == []
    assert not multiprocessing.active_children()

"""Results on disk: a run killed at any moment leaves the previous complete run or the new
one; a second run into the same directory is refused; killed writers leave no debris."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ilc_cosim.cli import main
from ilc_cosim.config import builtin_toml_text
from ilc_cosim.results.run_store import load_run

SMALL = (builtin_toml_text("paper-literal")
         .replace('backend = "fmu"', 'backend = "casadi"')
         .replace("duration = 10.0", "duration = 0.2")
         .replace("iterations = 30", "iterations = 4")
         .replace("align_start = false", "align_start = true"))


@pytest.fixture()
def small_toml(tmp_path: Path) -> Path:
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    return path


def _cli(toml: Path, out: Path, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "ilc_cosim.cli", "run", str(toml), "--out", str(out),
         "--no-report", "--quiet", *extra],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )


def _complete_or_absent(out: Path) -> str:
    if not out.exists():
        return "absent"
    run = load_run(out)  # raises if torn
    assert run.law_names == ["pd", "self_learning"]
    assert len(run.metrics) == 2 * 4 * 5
    assert set(run.signals()) >= {"t", "pd__y", "self_learning__u"}
    return "complete"


def test_killed_run_leaves_absent_or_complete_dir(small_toml, tmp_path) -> None:
    out = tmp_path / "run"
    t0 = time.monotonic()
    assert _cli(small_toml, tmp_path / "timing").wait(120) == 0
    duration = time.monotonic() - t0
    rng = random.Random(1234)
    seen = []
    for i in range(10):
        extra = ("--overwrite",) if i >= 5 else ()
        if i == 5 and not out.exists():  # the overwrite half needs a previous run
            assert _cli(small_toml, out).wait(120) == 0
        proc = _cli(small_toml, out, *extra)
        time.sleep(rng.uniform(0.3, 1.05) * duration)
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
        state = _complete_or_absent(out)
        if i >= 5:
            assert state == "complete"  # the previous run survives a killed overwrite
        seen.append(state)
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".run.")]
    # the staging dirs of killed writers are cleaned by the next save
    assert _cli(small_toml, out, "--overwrite").wait(120) == 0
    assert _complete_or_absent(out) == "complete"
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".run.")], leftovers


def test_second_run_into_the_same_directory_refuses(small_toml, tmp_path, capsys) -> None:
    out = tmp_path / "run"
    argv = ["run", str(small_toml), "--out", str(out), "--no-report", "--no-analysis", "--quiet"]
    assert main(argv) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    assert main(argv) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_overwrite_swaps_atomically(small_toml, tmp_path, monkeypatch) -> None:
    """The replacement goes through the atomic exchange: no moment without a run."""
    import ilc_cosim.results.run_store as io

    out = tmp_path / "run"
    argv = ["run", str(small_toml), "--out", str(out), "--no-report", "--no-analysis", "--quiet"]
    assert main(argv) == 0
    calls = []
    real = io._exchange

    def spy(a, b):
        calls.append((a, b))
        ok = real(a, b)
        assert out.exists()
        return ok

    monkeypatch.setattr(io, "_exchange", spy)
    monkeypatch.setattr(os, "replace", lambda *a: pytest.fail("non-atomic replacement used"))
    assert main([*argv, "--overwrite"]) == 0
    assert calls and load_run(out)

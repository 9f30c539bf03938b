"""Results on disk: a run killed at any moment leaves nothing or a readable run (every
complete trial); a second run into the same directory is refused; a result saved from
memory replaces a previous run atomically; killed writers leave no debris."""

from __future__ import annotations

import os
import random
import shutil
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
         "--no-report", "--no-analysis", "--quiet", *extra],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )


def _readable_or_absent(out: Path) -> str:
    if not out.exists() or not (out / "run.json").exists():
        return "absent"
    run = load_run(out)  # raises if torn
    assert run.law_names == ["pd", "self_learning"]
    for law in run.law_names:
        done = run.complete_trials(law)
        assert len(run.curve(law, "q1")) == done
        for k in run.kept_iterations(law):  # every complete trial reads back
            assert run.trial(law, k).y.shape == (201, 8)
        assert run.kept_iterations(law) == list(range(1, done + 1))
    return run.status


def test_killed_run_leaves_absent_or_readable_dir(small_toml, tmp_path) -> None:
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
        if i < 5 and out.exists():
            shutil.rmtree(out)
        proc = _cli(small_toml, out, *extra)
        time.sleep(rng.uniform(0.3, 1.05) * duration)
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)
        state = _readable_or_absent(out)
        if i >= 5:  # --overwrite deletes the previous run when the new one starts
            assert state in ("running", "complete", "absent"), state
        seen.append(state)
    assert _cli(small_toml, out, "--overwrite").wait(120) == 0
    assert _readable_or_absent(out) == "complete"
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith(".run.")]


def test_second_run_into_the_same_directory_refuses(small_toml, tmp_path, capsys) -> None:
    out = tmp_path / "run"
    argv = ["run", str(small_toml), "--out", str(out), "--no-report", "--no-analysis", "--quiet"]
    assert main(argv) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    capsys.readouterr()
    assert main(argv) == 2
    assert "already holds a run" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_save_run_overwrite_swaps_atomically(small_toml, tmp_path, monkeypatch) -> None:
    """A result saved from memory replaces a run through the atomic exchange: no moment
    without a run."""
    import ilc_cosim.results.run_store as io
    from ilc_cosim.config import load_experiment
    from ilc_cosim.master.experiment import run_experiment

    out = tmp_path / "run"
    result = run_experiment(load_experiment(small_toml), quiet=True, keep_trials=True)
    io.save_run(result, out)
    calls = []
    real = io._exchange

    def spy(a, b):
        calls.append((a, b))
        ok = real(a, b)
        assert out.exists()
        return ok

    monkeypatch.setattr(io, "_exchange", spy)
    real_replace = os.replace

    def guarded(a, b, *args, **kw):  # renames inside the staging directory are fine
        if out.resolve() in (Path(a).resolve(), Path(b).resolve()):
            pytest.fail("non-atomic replacement used")
        return real_replace(a, b, *args, **kw)

    monkeypatch.setattr(os, "replace", guarded)
    io.save_run(result, out, overwrite=True)
    assert calls and load_run(out).status == "complete"

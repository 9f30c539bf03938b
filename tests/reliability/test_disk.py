"""Results on disk: a run killed at any moment leaves the previous complete run or the new
one; a second run into the same directory is refused; killed writers leave no debris."""

from __future__ import annotations

import os
import signal
import tomllib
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


def _complete_or_absent(out: Path) -> str:
    """"absent", or the number of iterations of the complete run in ``out`` (raises if
    the directory is torn)."""
    if not out.exists():
        return "absent"
    run = load_run(out)  # raises if torn
    assert run.law_names == ["pd", "self_learning"]
    n = max(m["iteration"] for m in run.metrics)
    assert len(run.metrics) == 2 * n * 5  # 2 laws x n iterations x 5 signals
    sig = run.signals()  # every array readable
    assert sig["pd__y"].shape[0] == n and set(sig) >= {"t", "pd__y", "self_learning__u"}
    return f"{n} iterations"


def _result(iterations: int):
    from ilc_cosim.config import parse_experiment
    from ilc_cosim.master.experiment import run_experiment

    text = SMALL.replace("iterations = 4", f"iterations = {iterations}")
    return run_experiment(parse_experiment(tomllib.loads(text), "<dict>"), quiet=True)


def _kill_during_save(result, out: Path, stage: str, overwrite: bool) -> int:
    """Fork a writer that SIGKILLs itself at ``stage`` of ``save_run``; its wait status."""
    import numpy as np

    import ilc_cosim.results.run_store as store

    pid = os.fork()
    if pid == 0:  # pragma: no cover - the child dies by SIGKILL
        try:
            def die() -> None:
                os.kill(os.getpid(), signal.SIGKILL)

            if stage == "mid-signals":  # a part of signals.npz written, then killed
                def partial(path, **arrays):
                    Path(path).write_bytes(b"PK\x03\x04" + os.urandom(4096))
                    die()
                np.savez_compressed = partial
            else:
                real_replace, real_exchange = os.replace, store._exchange

                def replace(a, b):
                    if stage == "before-rename":
                        die()
                    real_replace(a, b)
                    die()

                def exchange(a, b):
                    if stage == "before-rename":
                        die()
                    real_exchange(a, b)
                    die()
                os.replace, store._exchange = replace, exchange
            store.save_run(result, out, overwrite=overwrite)
        finally:
            os._exit(99)  # not reached: the hooks kill first
    _, status = os.waitpid(pid, 0)
    return status


def _save(result, out: Path, *, overwrite: bool = False) -> Path:
    from ilc_cosim.results.run_store import save_run

    return save_run(result, out, overwrite=overwrite)


@pytest.mark.parametrize("overwrite", [False, True], ids=["fresh", "overwrite"])
def test_killed_run_leaves_absent_or_complete_dir(tmp_path, overwrite) -> None:
    """SIGKILL at each stage of writing a run (inside the signal file, just before and
    just after the final rename): the directory holds nothing or the previous complete run,
    or the new one, never a torn run; the next save removes the dead writers' staging."""
    old, new = _result(2), _result(3)
    outcomes = {}
    for stage in ("mid-signals", "before-rename", "after-rename"):
        out = tmp_path / stage / "run"
        out.parent.mkdir()
        if overwrite:
            _save(old, out)
        status = _kill_during_save(new, out, stage, overwrite)
        assert os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL, status
        outcomes[stage] = _complete_or_absent(out)
    before = "2 iterations" if overwrite else "absent"
    assert outcomes == {"mid-signals": before, "before-rename": before,
                        "after-rename": "3 iterations"}
    for stage in outcomes:
        parent = tmp_path / stage
        staged = [p for p in parent.iterdir() if p.name.startswith(".run.")]
        if stage != "after-rename" or overwrite:  # the rename consumed a fresh staging dir
            assert staged, stage
        _save(new, parent / "run", overwrite=True)  # the next save removes them
        assert [p.name for p in parent.iterdir()] == ["run"]
        assert _complete_or_absent(parent / "run") == "3 iterations"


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

"""A run killed (SIGKILL) while it writes keeps every complete trial readable, and
``ilc-cosim run --resume`` then gives the uninterrupted run's results bit for bit."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from ilc_cosim.cli import main
from ilc_cosim.config import builtin_toml_text, load_experiment
from ilc_cosim.exceptions import ConfigError, InitialConditionWarning
from ilc_cosim.results import h5store
from ilc_cosim.results.run_store import load_run, record_run

FIELDS = ("y", "u", "u_ff", "e", "de", "kp", "kd")
ITERATIONS = 40
SMALL = (builtin_toml_text("paper-literal")
         .replace('backend = "fmu"', 'backend = "casadi"')
         .replace("duration = 10.0", "duration = 0.3")
         .replace("iterations = 30", f"iterations = {ITERATIONS}")
         .replace("align_start = false", "align_start = true"))


def _committed(store: Path) -> int:
    try:
        with h5store.open_store(store) as f:
            return h5store.committed(f, "pd")
    except (ConfigError, KeyError, OSError):  # not created yet
        return 0


def _run_and_kill(args: list[str], store: Path, after: int) -> None:
    """Start ``ilc-cosim run ARGS`` and SIGKILL it once ``after`` trials of law pd are
    committed (polling the store while it is written)."""
    proc = subprocess.Popen([sys.executable, "-m", "ilc_cosim.cli", "run", *args,
                             "--no-report", "--no-analysis", "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while _committed(store) < after:
            assert proc.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.005)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(30)


def test_killed_run_keeps_complete_trials_and_resumes_bit_for_bit(tmp_path: Path) -> None:
    toml = tmp_path / "small.toml"
    toml.write_text(SMALL)
    out = tmp_path / "killed"
    store = out / h5store.STORE_FILE
    _run_and_kill([str(toml), "--out", str(out)], store, after=3)
    first = load_run(out).complete_trials("pd")
    # kill the resumed run too: a killed resume leaves a resumable run again
    _run_and_kill(["--resume", str(out)], store, after=first + 3)
    run = load_run(out)
    assert run.status == "running"  # the writer never finished
    done = run.complete_trials("pd")
    assert first + 3 <= done < ITERATIONS, (first, done)
    assert run.kept_iterations("pd") == list(range(1, done + 1))
    for k in range(1, done + 1):  # every complete trial reads back whole
        tr = run.trial("pd", k)
        assert tr.y.shape == (301, 8) and np.isfinite(tr.y).all()
    assert len(run.curve("pd", "q1")) == done

    assert main(["run", "--resume", str(out), "--no-report", "--no-analysis", "--quiet"]) == 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InitialConditionWarning)
        record_run(load_experiment(toml), tmp_path / "whole", quiet=True)
    a, b = load_run(tmp_path / "whole"), load_run(out)
    assert b.status == "complete"
    for name in ("metrics.csv", "inputs.csv"):
        assert (tmp_path / "whole" / name).read_bytes() == (out / name).read_bytes()
    for law in a.law_names:
        assert a.kept_iterations(law) == b.kept_iterations(law) == list(
            range(1, ITERATIONS + 1))
        for k in a.kept_iterations(law):
            ta, tb = a.trial(law, k), b.trial(law, k)
            for f in FIELDS:
                np.testing.assert_array_equal(getattr(ta, f), getattr(tb, f))
    assert [x["verdict"] for x in a.info["laws"]] == [x["verdict"] for x in b.info["laws"]]


def test_resume_with_an_experiment_argument_is_refused(tmp_path: Path, capsys) -> None:
    assert main(["run", "paper.toml", "--resume", str(tmp_path), "--quiet"]) == 2
    assert "--resume RUN_DIR continues that run" in capsys.readouterr().err


def test_resume_of_a_missing_run_is_a_clear_error(tmp_path: Path, capsys) -> None:
    assert main(["run", "--resume", str(tmp_path / "none"), "--quiet"]) == 2
    assert "not a run directory" in capsys.readouterr().err


@pytest.mark.parametrize("iterations", [ITERATIONS + 5])
def test_resume_of_a_finished_run_extends_it(tmp_path: Path, iterations: int) -> None:
    toml = tmp_path / "small.toml"
    toml.write_text(SMALL.replace(f"iterations = {ITERATIONS}", "iterations = 3"))
    out = tmp_path / "run"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InitialConditionWarning)
        assert main(["run", str(toml), "--out", str(out), "--no-report", "--no-analysis",
                     "--quiet"]) == 0
    assert main(["run", "--resume", str(out), "--iterations", "5", "--no-report",
                 "--no-analysis", "--quiet"]) == 0
    run = load_run(out)
    assert run.complete_trials("pd") == 5 and run.info["config"]["iterations"] == 5


def test_cli_store_option_keeps_the_trials_it_says(tmp_path: Path, capsys) -> None:
    toml = tmp_path / "small.toml"
    toml.write_text(SMALL.replace(f"iterations = {ITERATIONS}", "iterations = 7"))
    out = tmp_path / "run"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", InitialConditionWarning)
        assert main(["run", str(toml), "--out", str(out), "--store", "every:3",
                     "--no-report", "--no-analysis", "--quiet"]) == 0
    run = load_run(out)
    assert run.kept_iterations("pd") == [1, 3, 6, 7]
    assert run.info["store"]["policy"] == "every:3"
    assert main(["run", str(toml), "--out", str(tmp_path / "bad"), "--store", "every:x",
                 "--no-report", "--no-analysis", "--quiet"]) == 2
    assert "output.store" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()

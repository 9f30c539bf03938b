"""Refused before anything runs: parameters outside the model's declared ranges (whatever
the backend, in runs and sweep points), runs too large for memory or disk, output folders
that cannot be written; and a full disk names the path."""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from reliability_helpers import small_paper_toml

from ilc_cosim.cli import main
from ilc_cosim.config import parse_experiment, read_toml


@pytest.fixture()
def never_runs(monkeypatch) -> None:
    """Fail the test if an experiment starts."""
    import ilc_cosim.master.experiment as experiment

    def refuse(*a, **kw):
        pytest.fail("the experiment ran; it should have been refused before")

    monkeypatch.setattr(experiment, "run_experiment", refuse)


def _run(toml: Path, out: Path, *extra: str) -> list[str]:
    return ["run", str(toml), "--out", str(out), "--no-report", "--no-analysis", "--quiet",
            *extra]


@pytest.mark.parametrize("backend", ["fmu", "casadi"])
@pytest.mark.parametrize(("line", "needle"), [("m2 = -1.7", r"'m2'.*expected >= 0\.0, got -1\.7"),
                                              ("m_pl = nan", r"'m_pl'.*non-finite nan")],
                         ids=["negative-mass", "nan-payload"])
def test_invalid_parameter_is_refused_whatever_the_backend(
    tmp_path, capsys, fmu_cache, never_runs, backend, line, needle
) -> None:
    toml = tmp_path / "bad.toml"
    toml.write_text(small_paper_toml(backend, parameters=line))
    assert main(_run(toml, tmp_path / "run")) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and __import__("re").search(needle, err[0]), err
    assert not (tmp_path / "run").exists()


def test_sweep_point_with_an_invalid_value_is_refused_not_diverged(tmp_path, fmu_cache):
    from ilc_cosim.sweep import run_sweep

    spec = tmp_path / "s.toml"
    spec.write_text("""
base = "paper"
name = "wide"
seed = 3
[override]
iterations = 2
trial = { duration = 0.05 }
[[vary]]
kind = "random"
target = "plant"
param = "m2"
distribution = "uniform"
relative = 5.0
n = 6
""")
    res = run_sweep(spec, out_dir=tmp_path / "out", executor="serial", quiet=True)
    m2 = {p["index"]: p["plant_parameters"]["m2"] for p in res.points}
    negative = [i for i, v in m2.items() if v < 0]
    assert negative and len(negative) < len(m2), m2  # the seed gives both kinds
    for p in res.points:
        if p["index"] in negative:
            assert p["status"] == "failed" and p["reason"].startswith("refused:"), p["reason"]
            assert "'m2'" in p["reason"] and "expected >= 0.0" in p["reason"]
        else:
            assert not p["reason"].startswith("refused"), p["reason"]


def test_third_party_fmu_parameter_outside_its_declared_range(limited_fmu, tmp_path) -> None:
    from ilc_cosim.exceptions import ConfigError
    from ilc_cosim.plants import FmuPlant

    md = (Path(__file__).parent / "fmus" / "modelDescription.xml").read_text()
    assert 'name="fail_at"' in md
    with pytest.raises(ConfigError, match=r"Limited\.fmu: parameter 'fail_at': expected a "
                                          r"finite number, got nan"):
        FmuPlant(limited_fmu, inputs=["u"], outputs=["y"], parameters={"fail_at": np.nan})


# -- size of a run ---------------------------------------------------------------------
def test_estimate_matches_what_a_run_keeps(tmp_path) -> None:
    from ilc_cosim.master.experiment import run_experiment
    from ilc_cosim.results.budget import estimate_run_size

    cfg = parse_experiment(read_toml_text(small_paper_toml("casadi")), "<dict>")
    size = estimate_run_size(cfg)
    result = run_experiment(cfg, quiet=True, keep_trials=True)
    one = sum(getattr(result.laws[0].trials[0], f).nbytes
              for f in ("y", "u", "u_ff", "e", "de", "kp", "kd"))
    assert size.trials == 8 and size.samples == 201
    # the estimate assumes every law runs every iteration: exact when none stops early
    assert sum(len(lr.trials) for lr in result.laws) == size.trials
    # streamed store: memory is a few trials' worth, flat in the iterations
    assert 4 * one <= size.memory <= 4 * one + 201 * 8 * 11
    from ilc_cosim.results.run_store import save_run

    out = save_run(result, tmp_path / "run")
    on_disk = sum(p.stat().st_size for p in out.iterdir())
    signals = size.trials * one
    # run.h5 holds every kept trial uncompressed (plus HDF5 metadata and the checksum of
    # every chunk): at least the raw signals, at most the estimate
    assert signals <= on_disk <= size.disk


def read_toml_text(text: str) -> dict:
    import tomllib

    return tomllib.loads(text)


def test_run_too_large_for_memory_is_refused_up_front(tmp_path, capsys, never_runs,
                                                       monkeypatch) -> None:
    import ilc_cosim.results.budget as budget

    toml = tmp_path / "huge.toml"
    toml.write_text(small_paper_toml("casadi", duration=9999.0, iterations=30)
                    .replace('store = "all"', 'store = "milestones"'))
    cfg = parse_experiment(read_toml(toml), str(toml))
    size = budget.estimate_run_size(cfg)
    assert size.samples == 9_999_001  # just under the 10 M-sample limit
    # the streamed store needs a few trials' buffers (9 GB here), not all 60 trials: a
    # machine with less memory than that free must refuse before running
    monkeypatch.setattr(budget, "available_memory", lambda: size.memory // 2)
    assert main(_run(toml, tmp_path / "run")) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert "huge.toml: the run needs about" in line and "GB of memory" in line, line
    assert "60 trials of 9999001 samples" in line


def test_run_too_large_for_the_disk_is_refused_up_front(tmp_path, capsys, never_runs,
                                                        monkeypatch) -> None:
    toml = tmp_path / "small.toml"
    toml.write_text(small_paper_toml("casadi"))
    real = shutil.disk_usage
    monkeypatch.setattr(shutil, "disk_usage", lambda p: real(p)._replace(free=100_000))
    assert main(_run(toml, tmp_path / "run")) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert f"{tmp_path / 'run'}: the run needs about" in line and "of disk" in line, line
    assert "has 100.0 kB free" in line


def test_full_disk_while_saving_names_the_path(tmp_path, capsys, monkeypatch) -> None:
    toml = tmp_path / "small.toml"
    toml.write_text(small_paper_toml("casadi"))

    from ilc_cosim.results import h5store

    def full(*a, **kw):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # as h5py raises it

    monkeypatch.setattr(h5store.StoreWriter, "append", full)
    assert main(_run(toml, tmp_path / "run")) == 2
    (line,) = capsys.readouterr().err.strip().splitlines()
    assert str((tmp_path / "run").resolve()) in line and "run.h5" in line, line
    assert "No space left on device" in line


def _without_root_powers() -> list[str]:
    """A command prefix that drops the capabilities that let root write into read-only
    folders (nothing when we are not root; skips without ``setpriv``)."""
    if os.geteuid() != 0:
        return []
    setpriv = shutil.which("setpriv")
    if setpriv is None:
        pytest.skip("running as root without setpriv: a read-only folder cannot be made")
    return [setpriv, "--bounding-set=-dac_override,-dac_read_search,-fowner", "--"]


def test_read_only_output_folder_is_refused_before_running(tmp_path) -> None:
    toml = tmp_path / "small.toml"
    toml.write_text(small_paper_toml("casadi", iterations=2))
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o555)
    try:
        proc = subprocess.run(
            [*_without_root_powers(), sys.executable, "-m", "ilc_cosim.cli", "run", str(toml),
             "--out", str(ro / "run"), "--no-report", "--no-analysis", "--quiet"],
            capture_output=True, text=True, timeout=120)
    finally:
        os.chmod(ro, 0o755)
    assert proc.returncode == 2, proc.stderr
    (line,) = proc.stderr.strip().splitlines()
    assert f"{ro}: not writable (Permission denied)" in line, line
    assert "run written" not in proc.stdout and not (ro / "run").exists()

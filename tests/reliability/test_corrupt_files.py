"""Corrupt run files: ``ilc-cosim report`` ends with exit 2 and one line naming the file
(never a traceback); a report killed while writing leaves temp files that the next report
removes."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from reliability_helpers import small_paper_toml

from ilc_cosim.cli import main


@pytest.fixture(scope="module")
def saved_run(tmp_path_factory) -> Path:
    import tomllib

    from ilc_cosim.config import parse_experiment
    from ilc_cosim.master.experiment import run_experiment
    from ilc_cosim.results.run_store import save_run

    cfg = parse_experiment(tomllib.loads(small_paper_toml("casadi", iterations=2)), "<dict>")
    return save_run(run_experiment(cfg, quiet=True, keep_trials=True),
                    tmp_path_factory.mktemp("r") / "run")


def _copy(run: Path, dest: Path) -> Path:
    import shutil

    return Path(shutil.copytree(run, dest))


def _truncate(p: Path) -> None:
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])


def _flip_head(p: Path) -> None:
    """Flip the first 512 bytes: HDF5's superblock and root metadata, which carry
    checksums. (Raw signal chunks carry none -- run.h5 writes them directly, for speed --
    so a bit flipped inside a signal is not detected; see README, run store.)"""
    data = bytearray(p.read_bytes())
    data[:512] = bytes(b ^ 0xFF for b in data[:512])
    p.write_bytes(bytes(data))


@pytest.mark.parametrize(("name", "damage"), [
    ("run.h5", _truncate), ("run.h5", _flip_head),
    ("run.json", _truncate), ("run.json", lambda p: p.write_bytes(b"\xff\xfe[1, 2]")),
    ("metrics.csv", lambda p: p.write_text("law,iteration\npd,x\n")),
    ("inputs.csv", _truncate),
], ids=["h5-truncated", "h5-header-flipped", "json-truncated", "json-binary", "csv-bad",
        "csv-truncated"])
def test_corrupt_run_file_is_one_line_naming_it(saved_run, tmp_path, capsys, name, damage):
    run = _copy(saved_run, tmp_path / "run")
    damage(run / name)
    code = main(["report", str(run), "--out", str(tmp_path / "rep"), "--format", "html"])
    err = capsys.readouterr().err
    assert code == 2, err
    (line,) = err.strip().splitlines()
    assert line.startswith(f"error: {run / name}: unreadable or corrupt run file"), line
    assert "Traceback" not in err


def _tmp_files(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_report_killed_while_writing_leaves_temp_files_the_next_report_removes(
    saved_run, tmp_path
) -> None:
    rep = tmp_path / "rep"
    # a report process killed (SIGKILL) inside its first atomic write: the hook kills it
    # once the temp file exists, so the kill always lands during a write
    code = ("import os, signal, sys\n"
            "import ilc_cosim.atomic as atomic\n"
            "real = atomic.atomic_path\n"
            "from contextlib import contextmanager\n"
            "@contextmanager\n"
            "def dying(path):\n"
            "    with real(path) as tmp:\n"
            "        tmp.write_bytes(b'partial')\n"
            "        os.kill(os.getpid(), signal.SIGKILL)\n"
            "        yield tmp\n"
            "atomic.atomic_path = dying\n"
            "import ilc_cosim.report.figures, ilc_cosim.report.writer as w\n"
            "for mod in (ilc_cosim.report.figures, w):\n"
            "    if hasattr(mod, 'atomic_path'): mod.atomic_path = dying\n"
            "from ilc_cosim.cli import main\n"
            f"main(['report', {str(saved_run)!r}, '--out', {str(rep)!r}, '--format', 'html'])\n")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=120)
    assert proc.returncode == -9, proc.stderr.decode()[-500:]
    left = _tmp_files(rep)
    assert left, "the kill should have left a temp file"  # the situation being tested
    assert main(["report", str(saved_run), "--out", str(rep), "--format", "html"]) == 0
    assert _tmp_files(rep) == []
    assert (rep / "report.html").is_file()


def test_temp_files_of_live_writers_are_kept(tmp_path) -> None:
    from ilc_cosim.atomic import atomic_write_text

    live = tmp_path / f".report.html.{os.getppid()}.abc.tmp"  # the parent is alive
    live.write_text("being written by a live process")
    atomic_write_text(tmp_path / "report.html", "x")
    assert live.exists() and (tmp_path / "report.html").read_text() == "x"


@pytest.mark.parametrize("where", ["before", "after"])
def test_debug_flag_adds_the_traceback(saved_run, tmp_path, capsys, where) -> None:
    run = _copy(saved_run, tmp_path / "run")
    _truncate(run / "run.h5")
    args = ["report", str(run), "--out", str(tmp_path / "rep"), "--format", "html"]
    argv = ["--debug", *args] if where == "before" else [*args, "--debug"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err
    assert err.strip().splitlines()[-1].startswith(f"error: {run / 'run.h5'}: ")

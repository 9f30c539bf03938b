"""The rule of tests/conftest.py that the suite never writes into the checkout: a new
file fails the run, the cache folder the caller named in ILC_COSIM_CACHE does not (the
CI script keeps its compile cache in .ci-cache/ of the clone)."""

from __future__ import annotations

import subprocess

import pytest
from checkout_guard import checkout_state, checkout_writes


@pytest.fixture
def repo(tmp_path):
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    (tmp_path / ".gitignore").write_text("/.ci-cache/\n/runs/\n")
    return tmp_path


def test_new_files_are_named_and_the_named_cache_is_not(repo, monkeypatch) -> None:
    monkeypatch.setenv("ILC_COSIM_CACHE", str(repo / ".ci-cache"))
    before = checkout_state(repo)
    assert before is not None
    (repo / ".ci-cache").mkdir()
    (repo / ".ci-cache" / "lib.so").write_bytes(b"x")
    (repo / "runs").mkdir()
    (repo / "runs" / "run.h5").write_bytes(b"x")
    (repo / "stray.txt").write_text("x")
    (repo / "__pycache__").mkdir()
    (repo / "__pycache__" / "m.pyc").write_bytes(b"x")
    written = checkout_writes(before, checkout_state(repo))
    assert written == ["!! runs/", "?? stray.txt"]


def test_the_cache_counts_when_the_caller_did_not_name_it(repo, monkeypatch) -> None:
    monkeypatch.delenv("ILC_COSIM_CACHE", raising=False)
    before = checkout_state(repo)
    (repo / ".ci-cache").mkdir()
    (repo / ".ci-cache" / "lib.so").write_bytes(b"x")
    assert checkout_writes(before, checkout_state(repo)) == ["!! .ci-cache/"]

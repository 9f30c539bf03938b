"""The ``ilc_regression`` pytest fixture: pass, fail with the summary, regenerate."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from ilc_cosim.results.pytest_plugin import ENV_VAR, RegressionChecker, regen_requested
from ilc_cosim.results.regression import check_baseline, save_baseline


def test_checker_passes_on_identical_run(tiny_run_dir, tmp_path):
    base = save_baseline(tiny_run_dir, tmp_path / "base")
    result = RegressionChecker().check(tiny_run_dir, base)
    assert result.ok


def test_checker_fails_the_test_with_the_summary(tiny_run, perturbed_run, tmp_path):
    base = save_baseline(tiny_run, tmp_path / "base", rtol=0.01, atol=0.0)
    bad = perturbed_run(tiny_run, 1.05, law="p", signal="y", iteration=2)
    with pytest.raises(pytest.fail.Exception) as info:
        RegressionChecker().check(bad, base)
    msg = str(info.value)
    assert "law 'p', signal 'y', iteration 2" in msg
    assert ENV_VAR in msg


def test_checker_regenerates_keeping_tolerances(tiny_run, perturbed_run, tmp_path):
    base = save_baseline(tiny_run, tmp_path / "base", rtol=0.02, atol=1e-8)
    newer = perturbed_run(tiny_run, 2.0)
    with pytest.warns(UserWarning, match="baseline regenerated"):
        assert RegressionChecker(regen=True).check(newer, base).ok
    assert check_baseline(newer, base).ok
    policy = json.loads((base / "policy.json").read_text())
    assert (policy["rtol"], policy["atol"]) == (0.02, 1e-8)
    with pytest.warns(UserWarning):  # a new baseline directory, explicit tolerances
        RegressionChecker(regen=True).check(newer, tmp_path / "new", rtol=0.5)
    assert json.loads((tmp_path / "new" / "policy.json").read_text())["rtol"] == 0.5


@pytest.mark.parametrize(("value", "expected"), [("1", True), ("true", True), ("0", False),
                                                 ("", False)])
def test_env_var_requests_regeneration(monkeypatch, value, expected):
    monkeypatch.setenv(ENV_VAR, value)
    assert regen_requested(None) is expected


def test_fixture_is_usable(ilc_regression, tiny_result, tmp_path, monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    assert isinstance(ilc_regression, RegressionChecker)
    base = save_baseline(tiny_result, tmp_path / "base")
    assert ilc_regression.check(tiny_result, base).ok


TEST_FILE = """
def test_curves(ilc_regression):
    ilc_regression.check(r"{run}", r"{base}")
"""


def _pytest(tmp_path: Path, run: Path, base: Path, *args: str, env: dict | None = None):
    test = tmp_path / "case" / "test_case.py"
    test.parent.mkdir(exist_ok=True)
    test.write_text(textwrap.dedent(TEST_FILE.format(run=run, base=base)))
    environ = {k: v for k, v in os.environ.items() if k != ENV_VAR}
    environ.update({"PYTEST_DISABLE_PLUGIN_AUTOLOAD": "1", **(env or {})})
    return subprocess.run(
        [sys.executable, "-m", "pytest", "-p", "ilc_cosim.results.pytest_plugin", "-p",
         "no:cacheprovider", "-q", "--rootdir", str(test.parent), str(test), *args],
        capture_output=True, text=True, env=environ, cwd=test.parent, timeout=120,
    )


def test_plugin_end_to_end(tiny_run_dir, perturbed_run_dir, tmp_path):
    base = tmp_path / "base"
    missing = _pytest(tmp_path, tiny_run_dir, base)
    assert missing.returncode == 1, missing.stdout
    assert "no baseline directory" in missing.stdout

    regen = _pytest(tmp_path, tiny_run_dir, base, "--ilc-regen-baselines")
    assert regen.returncode == 0, regen.stdout + regen.stderr
    assert (base / "curves.csv").is_file() and "baseline regenerated" in regen.stdout

    bad = perturbed_run_dir(tiny_run_dir, 1.05, law="fast", signal="y", iteration=4)
    failed = _pytest(tmp_path, bad, base)
    assert failed.returncode == 1
    assert "law 'fast', signal 'y', iteration 4" in failed.stdout

    again = _pytest(tmp_path, bad, base, env={ENV_VAR: "1"})
    assert again.returncode == 0, again.stdout
    passed = _pytest(tmp_path, bad, base)
    assert passed.returncode == 0, passed.stdout

"""Pytest plugin: the ``ilc_regression`` fixture for baseline checks in tests.

Usage in a test::

    def test_paper_curves(ilc_regression, tmp_path):
        result = run_experiment(cfg, quiet=True)
        ilc_regression.check(result, Path(__file__).parent / "baselines" / "paper")

The check fails the test with :meth:`ilc_cosim.results.regression.CheckResult.summary` when a
curve regressed. With ``ILC_REGEN_BASELINES=1`` in the environment, or pytest's
``--ilc-regen-baselines`` option, the baseline is (re)written instead (keeping the
tolerances of an existing ``policy.json`` unless others are given) and the test passes
with a warning naming the baseline. See :mod:`ilc_cosim.results.regression` for the tolerance
policy.

The plugin is registered through the ``pytest11`` entry point ``ilc_cosim``; it imports
the (heavy) library only when the fixture is used.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

if TYPE_CHECKING:
    from ilc_cosim.results.regression import CheckResult

__all__ = ["RegressionChecker", "ilc_regression", "pytest_addoption", "regen_requested"]

ENV_VAR = "ILC_REGEN_BASELINES"
OPTION = "--ilc-regen-baselines"
_TRUE = {"1", "true", "yes", "on"}


def pytest_addoption(parser: pytest.Parser) -> None:
    """Add ``--ilc-regen-baselines``."""
    parser.addoption(
        OPTION,
        action="store_true",
        default=False,
        help=f"rewrite ilc_regression baselines instead of checking them (or {ENV_VAR}=1)",
    )


def regen_requested(config: pytest.Config | None = None) -> bool:
    """True when ``ILC_REGEN_BASELINES`` is set to a true value or the option is given."""
    if os.environ.get(ENV_VAR, "").strip().lower() in _TRUE:
        return True
    return bool(config is not None and config.getoption(OPTION, default=False))


class RegressionChecker:
    """What the ``ilc_regression`` fixture returns.

    Parameters
    ----------
    regen : bool
        Rewrite baselines instead of checking them.
    """

    def __init__(self, regen: bool = False) -> None:
        self.regen = regen

    def check(
        self,
        result_or_run_dir: Any,
        baseline_dir: str | os.PathLike,
        rtol: float | None = None,
        atol: float | None = None,
        accept_improvements: bool | None = None,
    ) -> CheckResult:
        """Check (or regenerate) the baseline; fail the test on a regression.

        Parameters
        ----------
        result_or_run_dir : ExperimentResult, RunData or path of a run directory
        baseline_dir : path
        rtol, atol : float, optional
            Override the policy's tolerances (when regenerating: the tolerances to store).
        accept_improvements : bool, optional
            Override the policy's two-sided check (when regenerating: what to store).

        Returns
        -------
        CheckResult
            The (passed) check result.
        """
        from ilc_cosim.exceptions import RegressionError
        from ilc_cosim.results.regression import (
            DEFAULT_ATOL,
            DEFAULT_RTOL,
            check_baseline,
            load_baseline,
            save_baseline,
        )

        root = Path(baseline_dir)
        if self.regen:
            keep_rtol, keep_atol, keep_accept = DEFAULT_RTOL, DEFAULT_ATOL, False
            try:
                policy, _ = load_baseline(root)
                keep_rtol, keep_atol = policy.rtol, policy.atol
                keep_accept = policy.accept_improvements
            except RegressionError:
                pass
            save_baseline(
                result_or_run_dir,
                root,
                rtol=keep_rtol if rtol is None else rtol,
                atol=keep_atol if atol is None else atol,
                accept_improvements=(keep_accept if accept_improvements is None
                                     else accept_improvements),
            )
            warnings.warn(f"ilc_regression: baseline regenerated in {root}", UserWarning,
                          stacklevel=2)
        result = check_baseline(result_or_run_dir, root, rtol=rtol, atol=atol,
                                accept_improvements=accept_improvements)
        if not result.ok:
            pytest.fail(
                f"{result.summary()}\n(if the change is intended, rerun with {ENV_VAR}=1 "
                f"or {OPTION})",
                pytrace=False,
            )
        return result


@pytest.fixture
def ilc_regression(request: pytest.FixtureRequest) -> RegressionChecker:
    """A :class:`RegressionChecker`: ``ilc_regression.check(result, baseline_dir)``."""
    return RegressionChecker(regen=regen_requested(request.config))

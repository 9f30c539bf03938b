"""Fixtures of the regression tests: a tiny real experiment and its run directory.

The scalar plant y(t+1) = g u(t) under P-type ILC (two laws, six iterations) runs in
milliseconds, so every test gets real curves without a robot model or an FMU.
"""

from __future__ import annotations

import csv
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from linear_plants import ScalarDelayPlant
from results_helpers import scale_metrics, tiny_config

from ilc_cosim.master.experiment import ExperimentResult, run_experiment
from ilc_cosim.results.pytest_plugin import ilc_regression  # noqa: F401  (the plugin's fixture)
from ilc_cosim.results.run_store import RunData, load_run, save_run


@pytest.fixture(scope="session")
def tiny_result() -> ExperimentResult:
    return run_experiment(tiny_config(), quiet=True, keep_trials=True, plant=ScalarDelayPlant(1.0))


@pytest.fixture(scope="session")
def tiny_run_dir(tiny_result: ExperimentResult, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return save_run(tiny_result, tmp_path_factory.mktemp("runs") / "tiny")


@pytest.fixture
def tiny_run(tiny_run_dir: Path) -> RunData:
    return load_run(tiny_run_dir)


@pytest.fixture
def perturbed_run() -> Callable[..., RunData]:
    """``(run, factor, **selection) -> RunData`` with selected metric values scaled."""

    def make(run: RunData, factor: float, **selection) -> RunData:
        return RunData(run.path, run.info, scale_metrics(run.metrics, factor, **selection),
                       run.inputs)

    return make


@pytest.fixture
def perturbed_run_dir(tmp_path: Path) -> Callable[..., Path]:
    """``(run_dir, factor, **selection) -> Path``: a copy of the run on disk, scaled."""

    def make(run_dir: Path, factor: float, **selection) -> Path:
        dst = tmp_path / f"perturbed-{factor}"
        shutil.copytree(run_dir, dst)
        rows = scale_metrics(load_run(dst).metrics, factor, **selection)
        header = ["law", "iteration", "signal", "max_abs_error", "rms_error"]
        with (dst / "metrics.csv").open("w", newline="") as fh:
            writer = csv.writer(fh, lineterminator="\n")
            writer.writerow(header)
            writer.writerows([[r[h] if isinstance(r[h], str | int) else repr(r[h])
                               for h in header] for r in rows])
        return dst

    return make

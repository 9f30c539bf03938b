"""A short run of the paper experiment (1 s trials, 10 trials, every trial kept) with its
convergence analysis and the committed example's claim table: enough for every figure,
table and section of a report, in seconds."""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import pytest

from ilc_cosim.config import paper_experiment
from ilc_cosim.results.run_store import RunData, load_run, record_run

EXAMPLE = Path(__file__).resolve().parents[2] / "docs" / "example-report"


@pytest.fixture(scope="session")
def short_run_dir(tmp_path_factory) -> Path:
    from ilc_cosim.analysis import analyze_experiment, write_analysis

    cfg = paper_experiment()
    cfg = dataclasses.replace(cfg, iterations=10,
                              trial=dataclasses.replace(cfg.trial, duration=1.0))
    out = tmp_path_factory.mktemp("short") / "paper"
    record_run(cfg, out, quiet=True)
    write_analysis(analyze_experiment(cfg, horizon=20), out, figures=False)
    shutil.copy(EXAMPLE / "data" / "claim.json", out / "claim.json")
    return out


@pytest.fixture
def short_run(short_run_dir: Path) -> RunData:
    return load_run(short_run_dir)

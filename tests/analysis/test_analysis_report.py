"""The 3R pipeline on a short horizon: verdicts, analysis.json, figures and the table."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ilc_cosim.analysis import analyze_experiment, format_table, write_analysis
from ilc_cosim.config import TrialConfig, paper_literal_experiment


@pytest.fixture(scope="module")
def reports():
    cfg = paper_literal_experiment()
    cfg = dataclasses.replace(cfg, trial=TrialConfig(duration=0.3, step=cfg.trial.step))
    return analyze_experiment(cfg, horizon=40)


def test_paper_laws_verdicts(reports) -> None:
    pd, sl = reports
    assert (pd.law, sl.law) == ("pd", "self_learning")
    for r in reports:
        assert r.mode == "current"
        # current-trial feedback only, no filter: identity diagonal blocks, rho exactly 1
        assert r.spectral_radius == 1.0
        assert r.predicted_contraction == r.norm_bound > 1.0 and not r.monotonic
        assert r.verdict == "diverges" and not r.converges
        assert r.growth_rate > 1.0 and r.transient["peak"] > 1.0
        assert r.frequency["high_frequency_limit"] > 1.0
    # both laws have the same incremental gains at e = 0
    assert sl.norm_bound == pytest.approx(pd.norm_bound, rel=1e-12)


def test_write_analysis(reports, tmp_path) -> None:
    path = write_analysis(reports, tmp_path, predictions={"pd": [3.0, 2.0]})
    data = json.loads(path.read_text())
    for name in ("pd", "self_learning"):
        entry = data["laws"][name]
        for key in ("spectral_radius", "norm_bound", "converges", "monotonic", "verdict",
                    "verdict_text", "transient", "growth_rate", "assumptions",
                    "linearisation"):
            assert key in entry
        assert (tmp_path / f"analysis_{name}.png").stat().st_size > 1000
    assert data["laws"]["pd"]["predicted_input_change"] == [3.0, 2.0]
    assert not list(tmp_path.glob(".*.tmp"))
    table = format_table(reports)
    assert table.splitlines()[0].split()[:3] == ["law", "mode", "verdict"]
    assert "self_learning" in table and np.isfinite(reports[0].norm_bound)

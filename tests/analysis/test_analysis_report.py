"""The 3R pipeline on a short horizon: reports, analysis.json, figures and the table."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from ilc_cosim.analysis import analyze_experiment, format_table, write_analysis
from ilc_cosim.config import TrialConfig, paper_experiment


@pytest.fixture(scope="module")
def reports():
    cfg = paper_experiment()
    cfg = dataclasses.replace(cfg, trial=TrialConfig(duration=0.3, step=cfg.trial.step))
    return analyze_experiment(cfg, worst_case_duration=None, grid=3)


def test_paper_laws_verdicts(reports) -> None:
    pd, sl = reports
    assert (pd.law, sl.law) == ("pd", "self_learning")
    for r in reports:
        assert r.mode == "current"
        assert r.spectral_radius == 1.0 and not r.converges  # current-trial feedback only
        assert r.predicted_contraction == r.norm_bound > 1.0 and not r.monotonic
        assert r.frequency["high_frequency_limit"] > 1.0
    # both laws have the same incremental gains at e = 0
    assert sl.norm_bound == pytest.approx(pd.norm_bound, rel=1e-12)
    assert pd.worst_case is None
    wc = sl.worst_case
    assert len(wc.corners) == 4 and wc.worst_corner in {c["corner"] for c in wc.corners}
    assert not wc.converges and not wc.monotonic


def test_write_analysis(reports, tmp_path) -> None:
    path = write_analysis(reports, tmp_path)
    data = json.loads(path.read_text())
    for name in ("pd", "self_learning"):
        entry = data["laws"][name]
        for key in ("spectral_radius", "norm_bound", "converges", "monotonic",
                    "predicted_contraction", "assumptions", "linearisation"):
            assert key in entry
        assert (tmp_path / f"analysis_{name}.png").stat().st_size > 1000
    assert not list(tmp_path.glob(".*.tmp"))
    table = format_table(reports)
    assert table.splitlines()[0].split()[:3] == ["law", "mode", "rho(T)"]
    assert "self_learning" in table and np.isfinite(reports[0].norm_bound)

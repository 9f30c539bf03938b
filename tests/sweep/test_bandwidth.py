"""The Q-filter trade-off study: predicted and observed rates agree in sign and size, the
filtfilt filter's edge growth shows, and the figure is labelled."""

from __future__ import annotations

import dataclasses

import pytest

from ilc_cosim.config import builtin_experiment
from ilc_cosim.report.bandwidth_figure import bandwidth_figure
from ilc_cosim.sweep.bandwidth import bandwidth_study


@pytest.fixture(scope="module")
def study():
    cfg = builtin_experiment("paper")
    cfg = dataclasses.replace(cfg, trial=dataclasses.replace(cfg.trial, duration=2.0))
    return bandwidth_study(cfg, "pd", [4.0], trials=120, horizon=60)


def test_filtfilt_grows_where_the_dct_filter_contracts(study) -> None:
    rows = {r["method"]: r for r in study["rows"]}
    assert set(rows) == {"dct", "filtfilt"} and study["trials"] == 120
    assert rows["dct"]["predicted_rate"] < 1.0 < rows["filtfilt"]["predicted_rate"]
    # where the input changes stay above rounding noise the co-simulation shows the same:
    # the filtfilt growth measured 1.00405 predicted, 1.00403 observed on this 2 s trial
    assert rows["filtfilt"]["late_rate"] == pytest.approx(rows["filtfilt"]["predicted_rate"],
                                                          rel=1e-3)
    assert rows["dct"]["final_error"] < rows["filtfilt"]["final_error"]


def test_bandwidth_figure_has_labelled_axes(study, tmp_path) -> None:
    fig = bandwidth_figure(study, tmp_path / "bw.png")
    assert (tmp_path / "bw.png").stat().st_size > 1000
    for ax in fig.axes:
        assert "(Hz)" in ax.get_xlabel() and "(" in ax.get_ylabel()

"""Design of the Q-filter bandwidth: the largest cut-off that meets the margin, checked on
the lifted map and by co-simulation; the designed experiment written as TOML."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest

from ilc_cosim.analysis.conditions import linearise_experiment
from ilc_cosim.analysis.design import (
    design_bandwidth,
    design_experiment,
    filtered_rate,
    unfiltered_radius,
)
from ilc_cosim.cli import main
from ilc_cosim.config import paper_literal_experiment, parse_experiment
from ilc_cosim.learning import QFilter


def _short(duration: float = 1.0):
    cfg = paper_literal_experiment()
    plant = dataclasses.replace(cfg.plant, align_start=True)
    trial = dataclasses.replace(cfg.trial, duration=duration)
    return dataclasses.replace(cfg, plant=plant, trial=trial)


@pytest.fixture(scope="module")
def short_lin():
    cfg = _short()
    return cfg, linearise_experiment(cfg)


def test_designed_cutoff_is_the_largest_that_meets_the_margin(short_lin) -> None:
    cfg, le = short_lin
    law = cfg.laws[0]
    d = design_bandwidth(le, law, margin=0.02, horizon=40)
    assert d.feasible and d.cutoff is not None
    assert d.unfiltered_rate > 1.0  # current-mode PD on the sampled arm grows unfiltered
    omega, radius = unfiltered_radius(le, law)
    f_low = 3.0 / (le.lin.n_steps * le.lin.dt)
    radius = np.where(omega >= 2 * np.pi * f_low, radius, 0.0)
    dt = le.lin.dt
    # the design meets the margin; 5 % more bandwidth does not (bisection to 1e-12 in log
    # f_c, then rounded to 4 digits: the margin holds at the rounded value or the lifted
    # check lowered it)
    assert filtered_rate(QFilter(d.cutoff), omega, radius, dt, f_low) <= 0.98 + 1e-4
    assert filtered_rate(QFilter(1.05 * d.cutoff), omega, radius, dt, f_low) > 0.98
    assert d.verdict in ("monotonic", "converges") and d.growth_rate < 1.0
    assert d.designed.q_filter.cutoff == d.cutoff and d.designed.q_filter.method == "dct"


def test_design_experiment_writes_a_loadable_commented_toml(short_lin, tmp_path) -> None:
    cfg, _ = short_lin
    cfg = dataclasses.replace(cfg, laws=cfg.laws[:1])
    design = design_experiment(cfg, margin=0.02, check_trials=40, horizon=40)
    back = parse_experiment(tomllib.loads(design.toml), "designed.toml")
    assert back.laws[0].q_filter == design.designs[0].designed.q_filter
    assert "# Designed by `ilc-cosim design`" in design.toml
    check = design.check["pd"]
    assert check["trials"] == 40 and check["last"] < check["first"]
    assert design.seconds > 0


def test_cli_design_writes_and_refuses_to_overwrite(tmp_path, capsys) -> None:
    from ilc_cosim.config_writer import experiment_toml

    src = tmp_path / "exp.toml"
    cfg = _short(0.5)
    src.write_text(experiment_toml(dataclasses.replace(cfg, laws=cfg.laws[:1])))
    out = tmp_path / "designed.toml"
    args = ["design", str(src), "--out", str(out), "--check-trials", "5", "--quiet"]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "pd:" in text and "Hz" in text and out.is_file()
    assert main(args) == 2 and "exists" in capsys.readouterr().err

"""ilc-cosim: iterative learning control by co-simulation.

The package is one sub-package per stage of the data flow, and a stage imports only the
stages before it (``tests/test_layout.py`` checks this)::

    exceptions, atomic   errors and atomic file writes (used by every stage)
    reference            reference trajectories and the time grid
    model/               CasADi plant models, RK4 discretisation, exact Jacobians
    export/              CasADi model -> FMI 2.0 / 3.0 co-simulation FMU
    plants/              the Plant protocol, CasadiPlant, FmuPlant, FMU archive checks
    learning/            learning laws, gain functions, Q-filters
    config               TOML <-> frozen dataclasses of an experiment
    master/              trial runner (Python / compiled C), experiment, stop rules, metrics
    results/             run store, baselines and regression checks, pytest plugin
    analysis/            linearisation, lifted operators, convergence verdicts, design
    sweep/               parameter sweeps and Monte Carlo studies
    report/              figures, HTML and PDF (renders results, computes nothing)
    cli                  the ``ilc-cosim`` command, a thin layer over all of the above

The public API is re-exported here (imported on first use, so ``import ilc_cosim`` stays
cheap)::

    from ilc_cosim import paper_experiment, run_experiment, save_run, load_run, write_report
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.2.0"

#: public name -> module that defines it
_PUBLIC = {
    # configuration
    "ExperimentConfig": "ilc_cosim.config",
    "PlantConfig": "ilc_cosim.config",
    "TrialConfig": "ilc_cosim.config",
    "StopConfig": "ilc_cosim.config",
    "load_experiment": "ilc_cosim.config",
    "parse_experiment": "ilc_cosim.config",
    "paper_experiment": "ilc_cosim.config",
    "Reference": "ilc_cosim.reference",
    # models and FMUs
    "PlantModel": "ilc_cosim.model",
    "load_builtin_model": "ilc_cosim.model",
    "export_fmu": "ilc_cosim.export",
    "ensure_fmu": "ilc_cosim.export",
    "Plant": "ilc_cosim.plants",
    "CasadiPlant": "ilc_cosim.plants",
    "FmuPlant": "ilc_cosim.plants",
    # learning and the master
    "LearningLaw": "ilc_cosim.learning",
    "FixedGains": "ilc_cosim.learning",
    "SelfLearningGains": "ilc_cosim.learning",
    "QFilter": "ilc_cosim.learning",
    "run_experiment": "ilc_cosim.master",
    "Experiment": "ilc_cosim.master",
    "ExperimentResult": "ilc_cosim.master",
    "open_plant": "ilc_cosim.master",
    # results
    "save_run": "ilc_cosim.results",
    "load_run": "ilc_cosim.results",
    "RunData": "ilc_cosim.results",
    "RunStore": "ilc_cosim.results",
    "record_run": "ilc_cosim.results",
    "resume_run": "ilc_cosim.results",
    # analysis, sweeps, reports
    "analyze_experiment": "ilc_cosim.analysis",
    "ConvergenceReport": "ilc_cosim.analysis",
    "run_sweep": "ilc_cosim.sweep",
    "load_sweep": "ilc_cosim.sweep",
    "write_report": "ilc_cosim.report",
    "write_sweep_report": "ilc_cosim.report",
}

__all__ = sorted(_PUBLIC) + ["__version__"]


def __getattr__(name: str) -> Any:
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'ilc_cosim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return __all__

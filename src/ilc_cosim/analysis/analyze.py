"""Convergence analysis of every law of an experiment: built-in models by exact
linearisation, third-party FMUs by identification of their lifted plant."""

from __future__ import annotations

import dataclasses
from typing import Any

from ilc_cosim.analysis.conditions import analyze_law, linearise_experiment
from ilc_cosim.analysis.fmu_linearise import analyze_fmu_law, identify_experiment
from ilc_cosim.analysis.model_based import analyze_identified_law, analyze_model_based_law
from ilc_cosim.analysis.verdict import ConvergenceReport
from ilc_cosim.config import ExperimentConfig

__all__ = ["analyze_experiment"]


def analyze_experiment(config: ExperimentConfig, **options: Any) -> list[ConvergenceReport]:
    """:func:`analyze_law` for every law of ``config``, sharing one linearisation.

    Keyword options are passed to :func:`analyze_law` (``TypeError`` for unknown ones):
    ``horizon``, ``norm_tol``, ``n_frozen``, ``along`` as a mapping law name ->
    ``(e, de)`` of a recorded trial, and ``linearised`` (a
    :class:`~ilc_cosim.analysis.conditions.LinearisedExperiment` to reuse).
    For a third-party FMU (``plant.fmu``) the lifted plant is identified instead
    (:func:`~ilc_cosim.analysis.fmu_linearise.analyze_fmu_law`, first ``max_samples``
    steps); its options are ``max_samples``, ``method``, ``eps``, ``u_nominal``,
    ``check``, ``seed``, defaulting to ``config.analysis`` (the TOML ``[analysis]`` table).
    """
    fmu_options = {"max_samples", "method", "eps", "u_nominal", "check", "seed"}
    allowed = ({"norm_tol", "horizon", "n_frozen", "along", "linearised"}
               if config.plant.model is not None else fmu_options)
    unknown = set(options) - allowed
    if unknown:
        raise TypeError(f"analyze_experiment: unexpected keyword(s) {sorted(unknown)}")
    if config.plant.model is not None and any(law.model_based is not None for law in config.laws):
        # model-based laws: their mismatch condition; the PD-type laws as below
        pd_laws = tuple(law for law in config.laws if law.model_based is None)
        pd_reports = iter(analyze_experiment(dataclasses.replace(config, laws=pd_laws),
                                             **options) if pd_laws else [])
        return [analyze_model_based_law(config, law) if law.model_based is not None
                else next(pd_reports) for law in config.laws]
    if config.plant.model is None:
        # no symbolic model (an FMU or a system): one identified lifted plant shared by
        # the laws (short trials)
        identified = identify_experiment(config, **options)
        return [analyze_identified_law(config, law, identified)
                if law.model_based is not None else
                analyze_fmu_law(config, law, identified=identified,
                                u_nominal=options.get("u_nominal"),
                                max_samples=options.get("max_samples"))
                for law in config.laws]
    le = options.pop("linearised", None) or linearise_experiment(config)
    along = options.pop("along", None) or {}
    return [analyze_law(config, law, linearised=le, along=along.get(law.name), **options)
            for law in config.laws]

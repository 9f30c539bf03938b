"""Convergence analysis of PD-type ILC laws: linearisation, lifted operators, verdicts.

``analyze_experiment(config)`` linearises the built-in plant along the reference and
returns one :class:`ConvergenceReport` per law; ``write_analysis`` stores them. For an
FMU without a symbolic model, ``identify_lifted_plant`` / ``linearise_fmu_along`` and
``analyze_fmu_law`` (used by ``analyze_experiment`` for ``plant.fmu``) do the same from
the FMU alone.
"""

from ilc_cosim.analysis.analyze import analyze_experiment
from ilc_cosim.analysis.conditions import (
    LinearisedExperiment,
    analyze_law,
    learning_map_for,
    linearise_experiment,
    operator_for,
)
from ilc_cosim.analysis.dense import dense_trial_operator, finite_difference_rates
from ilc_cosim.analysis.fmu_linearise import (
    FmuLinearisation,
    analyze_fmu_law,
    identify_experiment,
    identify_lifted_plant,
    linearise_fmu_along,
)
from ilc_cosim.analysis.frequency import (
    SensitivityResponse,
    double_integrator_bound,
    frozen_symbol_rate,
    sensitivity_response,
    sensitivity_system,
)
from ilc_cosim.analysis.growth import TransientGrowth, propagate_changes, transient_growth
from ilc_cosim.analysis.learning_map import LearningMap
from ilc_cosim.analysis.lifted import (
    LTVSystem,
    largest_singular_value,
    lifted_dense,
    lifted_plant,
    power_iteration,
)
from ilc_cosim.analysis.linearise import (
    LinearisedTrajectory,
    linearise_along,
    lti_continuous,
    lti_discrete,
    lti_rk4,
    reference_states,
    simulate_inputs,
)
from ilc_cosim.analysis.operators import IlcOperator, gain_matrices
from ilc_cosim.analysis.qfilter_operator import QFilterOperator
from ilc_cosim.analysis.verdict import ConvergenceReport
from ilc_cosim.analysis.writer import format_table, write_analysis

__all__ = [
    "ConvergenceReport",
    "LearningMap",
    "QFilterOperator",
    "TransientGrowth",
    "propagate_changes",
    "transient_growth",
    "LinearisedExperiment",
    "analyze_experiment",
    "analyze_law",
    "learning_map_for",
    "linearise_experiment",
    "operator_for",
    "FmuLinearisation",
    "analyze_fmu_law",
    "dense_trial_operator",
    "finite_difference_rates",
    "identify_experiment",
    "identify_lifted_plant",
    "linearise_fmu_along",
    "SensitivityResponse",
    "double_integrator_bound",
    "frozen_symbol_rate",
    "sensitivity_response",
    "sensitivity_system",
    "LTVSystem",
    "largest_singular_value",
    "lifted_dense",
    "lifted_plant",
    "power_iteration",
    "LinearisedTrajectory",
    "linearise_along",
    "lti_continuous",
    "lti_discrete",
    "lti_rk4",
    "reference_states",
    "simulate_inputs",
    "IlcOperator",
    "gain_matrices",
    "format_table",
    "write_analysis",
]

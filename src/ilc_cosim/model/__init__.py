"""Plant models in CasADi: definition, discretisation, linearisation."""

from ilc_cosim.model.discretise import (
    rk4_substep,
    step_function,
    step_jacobian_chain_function,
    step_jacobian_function,
)
from ilc_cosim.model.plant_model import PlantModel, Variable
from ilc_cosim.model.registry import builtin_model_names, load_builtin_model

__all__ = [
    "PlantModel",
    "Variable",
    "rk4_substep",
    "step_function",
    "step_jacobian_function",
    "step_jacobian_chain_function",
    "builtin_model_names",
    "load_builtin_model",
]

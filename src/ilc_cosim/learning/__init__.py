"""Learning laws: fixed-gain and self-learning PD-type ILC, gain functions, Q-filters, and
the model-based updates (gradient, norm-optimal, Newton)."""

from ilc_cosim.learning.filters import QFilter
from ilc_cosim.learning.gains import FixedGains, GainFunction, SelfLearningGains
from ilc_cosim.learning.law import FEEDBACK_MODES, LearningLaw
from ilc_cosim.learning.model_based import MODEL_BASED_KINDS, MODEL_SOURCES, ModelBasedUpdate

__all__ = [
    "FEEDBACK_MODES",
    "FixedGains",
    "GainFunction",
    "LearningLaw",
    "MODEL_BASED_KINDS",
    "MODEL_SOURCES",
    "ModelBasedUpdate",
    "QFilter",
    "SelfLearningGains",
]

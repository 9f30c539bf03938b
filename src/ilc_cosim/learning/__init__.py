"""Learning laws: fixed-gain and self-learning PD-type ILC, gain functions, Q-filters."""

from ilc_cosim.learning.filters import QFilter
from ilc_cosim.learning.gains import FixedGains, GainFunction, SelfLearningGains
from ilc_cosim.learning.law import FEEDBACK_MODES, LearningLaw

__all__ = [
    "FEEDBACK_MODES",
    "FixedGains",
    "GainFunction",
    "LearningLaw",
    "QFilter",
    "SelfLearningGains",
]

"""Between-trial learners of the model-based laws (gradient, norm-optimal, Newton ILC).

The law (:class:`~ilc_cosim.learning.LearningLaw` with a
:class:`~ilc_cosim.learning.ModelBasedUpdate`) stays a small frozen object; the master
builds one learner per law (:func:`make_learner`), which holds the linearisation, the
Riccati gains or the identified lifted plant, and computes the next stored input.
"""

from ilc_cosim.master.model_learning.learner import ModelBasedLearner, make_learner
from ilc_cosim.master.model_learning.lq import (
    DenseModel,
    DenseSolver,
    RiccatiSolver,
    StateSpaceModel,
    estimate_norm,
)
from ilc_cosim.master.model_learning.sources import LearnerContext

__all__ = ["DenseModel", "DenseSolver", "LearnerContext", "ModelBasedLearner", "RiccatiSolver",
           "StateSpaceModel", "estimate_norm", "make_learner"]

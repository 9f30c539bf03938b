"""The ILC master: trial runner (Python and compiled C loop), experiment, stop rules, metrics,
and the setup of the plant an experiment asks for (in-process or in a worker process)."""

from ilc_cosim.master.experiment import (
    Experiment,
    ExperimentResult,
    LawResult,
    Verdict,
    run_experiment,
)
from ilc_cosim.master.plant_setup import PlantHandle, open_plant
from ilc_cosim.master.sink import LawProgress, MemorySink, RunHeader, TrialSink
from ilc_cosim.master.trial import TrialResult, TrialRunner

__all__ = [
    "Experiment", "ExperimentResult", "LawResult", "Verdict", "run_experiment",
    "PlantHandle", "open_plant", "TrialResult", "TrialRunner",
    "LawProgress", "MemorySink", "RunHeader", "TrialSink",
]

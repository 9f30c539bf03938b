"""What a run leaves behind: the run store (streamed per trial), baselines and regression
checks, the pytest plugin, and the inspection of runs (show, compare)."""

from ilc_cosim.results.run_data import RunData, load_run
from ilc_cosim.results.run_store import (
    RunStore,
    check_run_target,
    record_run,
    resume_run,
    save_run,
)

__all__ = ["RunData", "RunStore", "check_run_target", "load_run", "record_run",
           "resume_run", "save_run"]

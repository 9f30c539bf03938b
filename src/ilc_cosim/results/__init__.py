"""What a run leaves behind: the run store, baselines and regression checks, the pytest plugin."""

from ilc_cosim.results.run_store import RunData, check_run_target, load_run, save_run

__all__ = ["RunData", "check_run_target", "load_run", "save_run"]

"""Sweeps and Monte Carlo robustness studies over law gains and plant uncertainty.

``run_sweep(load_sweep("sweep.toml"), out_dir="sweeps/x")`` runs every point (local
process pool by default, Dask distributed with ``executor="dask"`` or a ``scheduler``
address), writes one JSON per point as it finishes, and a summary table and figures.
"""

from ilc_cosim.sweep.execute import EXECUTORS, SweepResult, run_sweep
from ilc_cosim.sweep.noise import NoisyPlant
from ilc_cosim.sweep.point import run_point
from ilc_cosim.sweep.sampling import SweepPlan, build_plan
from ilc_cosim.sweep.spec import SweepSpec, VaryEntry, load_sweep, parse_sweep
from ilc_cosim.sweep.store import SweepStore, load_points
from ilc_cosim.sweep.summary import summary_table, write_summary

__all__ = [
    "EXECUTORS",
    "NoisyPlant",
    "SweepPlan",
    "SweepResult",
    "SweepSpec",
    "SweepStore",
    "VaryEntry",
    "build_plan",
    "load_points",
    "load_sweep",
    "parse_sweep",
    "run_point",
    "run_sweep",
    "summary_table",
    "write_summary",
]

"""End-to-end timing of the paper experiment, phase by phase, so a regression shows where.

Run from the repository root, with the FMU built (not part of the test suite)::

    python benchmarks/end_to_end.py                 # phases + CLI wall times, best of 3
    python benchmarks/end_to_end.py --repeat 5 --json out.json

Phases (each measured in a fresh interpreter, best of ``--repeat``):

* ``startup``: ``python -c "import ilc_cosim.cli"`` and ``ilc-cosim --help`` (wall);
* ``imports``: importing what ``ilc-cosim run`` needs (config, master, run store);
* ``build/cache``: ``ensure_fmu`` with the FMU current (no rebuild);
* ``setup``: opening the plant and loading each law's compiled trial loop (cached .so);
* ``trials``: every trial of the experiment (paper: 3 laws x 30), metrics and updates;
* ``writing``: the run store: the time inside its per-trial writes plus closing it
  (tables, run.json) — for a tree before the streamed store, ``save_run``;
* ``report``: the HTML + PDF report; ``analysis``: the convergence analysis.

Then the CLI end to end (wall, start-up included): ``ilc-cosim run --no-report
--no-analysis`` and, once, with report and analysis.

Works on a tree that still has the old batch writer (``signals.npz``): point
``PYTHONPATH`` at its ``src`` to measure "before" with the same script.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

PHASES = r'''
import time, json, sys, warnings
T = {}
t0 = time.perf_counter()
import ilc_cosim.cli, ilc_cosim.config, ilc_cosim.master.experiment, ilc_cosim.results.run_store
T["imports"] = time.perf_counter() - t0
warnings.simplefilter("ignore")
from ilc_cosim.config import paper_experiment
from ilc_cosim.export import ensure_fmu
from ilc_cosim.master import open_plant
from ilc_cosim.master.trial import TrialRunner
from ilc_cosim.master.experiment import run_experiment
import ilc_cosim.results.run_store as rs
cfg = paper_experiment()
t0 = time.perf_counter(); ensure_fmu(cfg.plant.model); T["build/cache"] = time.perf_counter() - t0
t0 = time.perf_counter()
from ilc_cosim.reference import time_grid
t = time_grid(cfg.trial.duration, cfg.trial.step); r, rd = cfg.reference.evaluate(t)
with open_plant(cfg.plant, r0=r[0, :3], rd0=rd[0, :3]) as h:
    for law in cfg.laws:
        TrialRunner(h.plant, law, r[:, :3], rd[:, :3], cfg.trial.step, has_velocity=True)
T["setup"] = time.perf_counter() - t0
out = sys.argv[1]
if hasattr(rs, "RunStore"):
    t0 = time.perf_counter()
    store = rs.RunStore(out, overwrite=True)
    n_trials = sum(len(lr.metrics) for lr in run_experiment(cfg, quiet=True, sink=store).laws)
    t1 = time.perf_counter()
    store.close()
    t2 = time.perf_counter()
    T["trials"] = (t1 - t0) - store.write_seconds
    T["writing"] = store.write_seconds + (t2 - t1)
    T["trials: per trial"] = T["trials"] / n_trials
    T["writing: per trial (run.h5 append + commit)"] = store.write_seconds / n_trials
    T["writing: share of a trial"] = store.write_seconds / T["trials"]
else:
    t0 = time.perf_counter(); result = run_experiment(cfg, quiet=True)
    T["trials"] = time.perf_counter() - t0
    t0 = time.perf_counter(); rs.save_run(result, out, overwrite=True)
    T["writing"] = time.perf_counter() - t0
if "--full" in sys.argv:
    from ilc_cosim.report import write_report
    from ilc_cosim.analysis import analyze_experiment
    t0 = time.perf_counter(); write_report(rs.load_run(out), out + "-report")
    T["report"] = time.perf_counter() - t0
    t0 = time.perf_counter(); analyze_experiment(cfg); T["analysis"] = time.perf_counter() - t0
print(json.dumps(T))
'''


def _wall(cmd: list[str], env: dict) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env=env)
    return time.perf_counter() - t0


def _cpu_wall(cmd: list[str], env: dict) -> tuple[float, float]:
    """Wall time and CPU time (user + sys) of a child process."""
    before = os.times()
    wall = _wall(cmd, env)
    after = os.times()
    return wall, (after.children_user - before.children_user) + (
        after.children_system - before.children_system)


def main(argv: list[str] | None = None) -> int:
    """Measure and print the phases and the CLI end-to-end times."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3, help="runs per figure (best is kept)")
    p.add_argument("--json", help="also write the figures here")
    p.add_argument("--no-full", action="store_true", help="skip report and analysis")
    args = p.parse_args(argv)
    env = dict(os.environ)
    py = sys.executable
    cli = str(Path(py).with_name("ilc-cosim"))
    work = Path(tempfile.mkdtemp(prefix="ilc_e2e_"))
    figures: dict[str, float] = {}
    try:
        figures["startup: import ilc_cosim.cli"] = min(
            _wall([py, "-c", "import ilc_cosim.cli"], env) for _ in range(args.repeat))
        figures["startup: ilc-cosim --help"] = min(
            _wall([cli, "--help"], env) for _ in range(args.repeat))
        runs = []
        for i in range(args.repeat):
            extra = ["--full"] if (i == 0 and not args.no_full) else []
            out = subprocess.run([py, "-c", PHASES, str(work / f"p{i}"), *extra], check=True,
                                 capture_output=True, text=True, env=env).stdout
            runs.append(json.loads(out.strip().splitlines()[-1]))
        for key in runs[0]:
            figures[key] = min(r[key] for r in runs if key in r)
        cmd = [cli, "run", "--no-report", "--no-analysis", "--quiet", "--overwrite",
               "--out", str(work / "cli")]
        timed = [_cpu_wall(cmd, env) for _ in range(args.repeat)]
        figures["cli run --no-report --no-analysis (wall)"] = min(w for w, _ in timed)
        figures["cli run --no-report --no-analysis (cpu)"] = min(c for _, c in timed)
        if not args.no_full:
            wall, cpu = _cpu_wall([cli, "run", "--quiet", "--overwrite", "--out",
                                   str(work / "full"), "--report-dir",
                                   str(work / "full-report")], env)
            figures["cli run with report and analysis (wall)"] = wall
            figures["cli run with report and analysis (cpu)"] = cpu
    finally:
        shutil.rmtree(work, ignore_errors=True)
    load = os.getloadavg()[0]
    width = max(map(len, figures))
    for key, value in figures.items():
        unit = "" if "share" in key else " s"
        print(f"{key:<{width}}  {value:8.4f}{unit}")
    print(f"(load average during the run: {load:.2f} on {os.cpu_count()} cores)")
    if args.json:
        Path(args.json).write_text(json.dumps({"figures": figures, "load": load}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

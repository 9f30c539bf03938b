"""Peak memory (max RSS) of ``ilc-cosim run`` against the number of iterations.

Run from the repository root, with the FMU built (not part of the test suite)::

    python benchmarks/memory.py                       # 100 and 2000 iterations, store "all"
    python benchmarks/memory.py --iterations 100 500 --store milestones

The experiment is the paper's with a zero-phase Q-filter (5 Hz, order 2) on both laws,
``plant.align_start = true`` and ``stop.divergence_factor = 1e12``: the paper experiment
itself diverges near iteration 50 and is stopped by the divergence rule, so it would not
show memory over thousands of iterations. Each run is a fresh ``ilc-cosim run`` process;
its peak RSS is ``ru_maxrss`` of the finished child (``getrusage(RUSAGE_CHILDREN)``), the
same figure ``/usr/bin/time -v`` prints as "Maximum resident set size". The run directory
is deleted after each run (2,000 iterations with ``store = "all"`` write 8.4 GB).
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


def experiment_toml() -> str:
    """The paper experiment, Q-filtered, aligned start, divergence stop out of reach."""
    from ilc_cosim.config import builtin_toml_text

    text = builtin_toml_text("paper-literal").replace("align_start = false", "align_start = true")
    text = text.replace("divergence_factor = 100.0", "divergence_factor = 1e12")
    text = text.replace('kd = [250.0, 80.0, 15.0]\n',
                        'kd = [250.0, 80.0, 15.0]\nq_filter = { cutoff = 5.0, order = 2 }\n')
    return text.replace('d_d = [10.0, 10.0, 10.0]\n',
                        'd_d = [10.0, 10.0, 10.0]\nq_filter = { cutoff = 5.0, order = 2 }\n')


def peak_rss(cmd: list[str]) -> tuple[int, float]:
    """Run ``cmd`` in a fresh process (via a wrapper, so that RUSAGE_CHILDREN holds only
    it); return its max RSS (KiB) and wall time (s)."""
    wrapper = ("import resource, subprocess, sys, json, time; t = time.perf_counter(); "
               "rc = subprocess.run(sys.argv[1:]).returncode; "
               "print(json.dumps([resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss, "
               "time.perf_counter() - t, rc]))")
    out = subprocess.run([sys.executable, "-c", wrapper, *cmd], check=True,
                         capture_output=True, text=True).stdout
    rss, wall, rc = json.loads(out.strip().splitlines()[-1])
    if rc not in (0, 1):
        raise RuntimeError(f"{' '.join(cmd)} failed with exit code {rc}")
    return int(rss), float(wall)


def main(argv: list[str] | None = None) -> int:
    """Measure and print peak RSS per iteration count."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--iterations", type=int, nargs="+", default=[100, 2000])
    p.add_argument("--store", default="all", help='"all", "every:N" or "milestones"')
    p.add_argument("--json", help="also write the figures here")
    args = p.parse_args(argv)
    cli = str(Path(sys.executable).with_name("ilc-cosim"))
    work = Path(tempfile.mkdtemp(prefix="ilc_memory_"))
    toml = work / "filtered.toml"
    toml.write_text(experiment_toml())
    rows = []
    try:
        for n in args.iterations:
            out = work / f"run{n}"
            cmd = [cli, "run", str(toml), "--iterations", str(n), "--store", args.store,
                   "--no-report", "--no-analysis", "--quiet", "--out", str(out)]
            rss, wall = peak_rss(cmd)
            info = json.loads((out / "run.json").read_text())
            size = (out / "run.h5").stat().st_size
            trials = [law["verdict"]["iterations"] for law in info["laws"]]
            rows.append({"iterations": n, "store": args.store, "peak_rss_mib": rss / 1024,
                         "wall_s": wall, "trials_run": trials, "run_h5_bytes": size})
            print(f"{n:>6} iterations (trials run {trials}, store {args.store}): peak RSS "
                  f"{rss / 1024:7.1f} MiB, {wall:6.1f} s, run.h5 {size / 1e6:8.1f} MB",
                  flush=True)
            shutil.rmtree(out, ignore_errors=True)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"(load average {os.getloadavg()[0]:.2f}; {time.strftime('%Y-%m-%d %H:%M')})")
    if args.json:
        Path(args.json).write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

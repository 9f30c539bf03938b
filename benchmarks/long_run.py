"""Long campaign: many consecutive trials against one FMU instance, watching for leaks.

Runs ``--trials`` trials (default 10,000) of a fixed-gain PD law against one Robot3R FMU
instance (reset between trials; short trials, default 0.1 s at 1 ms), and reports the
resident memory (VmRSS from /proc/self/status), the open file descriptors, the
temporary directories of ilc-cosim and the time per trial, at the start (after a
warm-up) and at the end. Not part of the test suite (tests/reliability/test_leaks.py
holds a 500-trial version)::

    python benchmarks/long_run.py --trials 10000
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np


def rss_kib() -> int:
    """Resident set size of this process, KiB."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError("no VmRSS in /proc/self/status")


def open_fds() -> int:
    """Open file descriptors of this process."""
    return len(os.listdir("/proc/self/fd"))


def temp_dirs() -> int:
    """Entries in this process's private temp folder (extracted FMUs and the like)."""
    return len(os.listdir(tempfile.gettempdir()))


def snapshot() -> dict[str, int]:
    """Memory, descriptors and temp directories now."""
    return {"rss_kib": rss_kib(), "fds": open_fds(), "temp_dirs": temp_dirs()}


def main(argv: list[str] | None = None) -> int:
    """Run the campaign and print a JSON summary."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=10_000)
    p.add_argument("--duration", type=float, default=0.1, help="trial length, s")
    p.add_argument("--step", type=float, default=0.001, help="communication step, s")
    p.add_argument("--warmup", type=int, default=100, help="trials before the start figures")
    p.add_argument("--python-loop", action="store_true", help="no compiled trial loop")
    args = p.parse_args(argv)
    # a private temp folder, so that other processes' files do not count
    tempfile.tempdir = tempfile.mkdtemp(prefix="ilc_long_run_")

    from ilc_cosim.export import ensure_fmu
    from ilc_cosim.learning import FixedGains, LearningLaw
    from ilc_cosim.master.trial import TrialRunner
    from ilc_cosim.plants import FmuPlant

    before_open = snapshot()
    path = ensure_fmu("robot3r")
    t = np.arange(round(args.duration / args.step) + 1) * args.step
    r = np.column_stack([np.sin(t), 0.5 * np.sin(t), 0.2 * t])
    rd = np.column_stack([np.cos(t), 0.5 * np.cos(t), 0.2 + 0 * t])
    law = LearningLaw(name="pd", gains=FixedGains(kp=(500.0, 200.0, 50.0),
                                                  kd=(250.0, 80.0, 15.0)))
    with FmuPlant(path, inputs=["tau1", "tau2", "tau3"],
                  outputs=["q1", "q2", "q3", "qd1", "qd2", "qd3"]) as plant:
        runner = TrialRunner(plant, law, r, rd, args.step, has_velocity=True,
                             native=not args.python_loop)
        u_ff = np.zeros_like(r)
        for k in range(args.warmup):
            runner.run(u_ff, k + 1)
        start = snapshot()
        times = np.empty(args.trials)
        for k in range(args.trials):
            t0 = time.perf_counter()
            trial = runner.run(u_ff, k + 1)
            times[k] = time.perf_counter() - t0
            if trial.failure is not None:
                raise SystemExit(f"trial {k + 1} failed: {trial.failure}")
        end = snapshot()
        native = runner.native
    after_close = snapshot()
    summary = {
        "fmu": str(path), "trials": args.trials, "samples_per_trial": len(t),
        "native_loop": native, "before_open": before_open, "start": start, "end": end,
        "after_close": after_close,
        "rss_growth_kib": end["rss_kib"] - start["rss_kib"],
        "time_per_trial_ms": {"mean": 1e3 * float(times.mean()),
                              "median": 1e3 * float(np.median(times)),
                              "p99": 1e3 * float(np.percentile(times, 99)),
                              "first_100_mean": 1e3 * float(times[:100].mean()),
                              "last_100_mean": 1e3 * float(times[-100:].mean())},
        "total_s": float(times.sum()),
    }
    print(json.dumps(summary, indent=2))
    os.rmdir(tempfile.tempdir)  # fails if anything was left behind
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

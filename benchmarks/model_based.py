"""Benchmark: the model-based laws (gradient, norm-optimal, Newton) against their targets.

Run from the repository root (not part of the test suite)::

    python benchmarks/model_based.py              # everything, about 2-3 minutes
    python benchmarks/model_based.py nominal      # one part: nominal, mismatch, fmu, sweep

Parts:

* ``nominal``: the paper trajectory (10 s at 1 ms, aligned start) on the nominal arm:
  max |e| and ||e||_2 per trial of norm-optimal and Newton, the cost of each learning
  update against the cost of a trial of the compiled loop;
* ``mismatch``: norm-optimal with a 2 kg payload, +-20 % link masses and joint friction
  that its model lacks (30 trials);
* ``fmu``: the third-party MassSpring FMU of the tests with an identified model;
* ``sweep``: ``benchmarks/model_based_mismatch.toml`` (payload grid, via the sweep
  machinery) beside the analysis' mismatch condition at the same points.
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
import tomllib
from pathlib import Path

import numpy as np

from ilc_cosim.config import builtin_experiment, parse_experiment
from ilc_cosim.master import trial as trial_mod
from ilc_cosim.master.experiment import run_experiment

ROOT = Path(__file__).resolve().parents[1]


class Timers:
    """Wall time of every trial and every between-trial update of a run."""

    def __init__(self) -> None:
        self.trials: list[float] = []
        self.updates: list[float] = []
        self.setup: list[float] = []

    def __enter__(self) -> Timers:
        self._run, self._next = trial_mod.TrialRunner.run, trial_mod.TrialRunner.next_input
        timers = self

        def run(runner, u_ff, iteration):
            t0 = time.perf_counter()
            out = timers._run(runner, u_ff, iteration)
            timers.trials.append(time.perf_counter() - t0)
            if runner.learner is not None and iteration == 1:
                timers.setup.append(runner.learner.setup_seconds)
            return out

        def next_input(runner, trial):
            t0 = time.perf_counter()
            out = timers._next(runner, trial)
            timers.updates.append(time.perf_counter() - t0)
            return out

        trial_mod.TrialRunner.run, trial_mod.TrialRunner.next_input = run, next_input
        return self

    def __exit__(self, *exc: object) -> None:
        trial_mod.TrialRunner.run, trial_mod.TrialRunner.next_input = self._run, self._next


def curves(lr) -> tuple[np.ndarray, np.ndarray]:
    peak = np.array([m.max_tracked_error for m in lr.metrics])
    l2 = np.array([np.linalg.norm(t.e) for t in lr.trials])
    return peak, l2


def describe(lr, target: float | None = None) -> str:
    peak, l2 = curves(lr)
    hit = next((k for k, e in enumerate(peak, 1) if target is not None and e <= target), None)
    return (f"{lr.law.name:13s} max|e| " + " ".join(f"{e:.2e}" for e in peak[:12])
            + (" ..." if len(peak) > 12 else "")
            + f"\n{'':13s} ||e||_2 decreasing every trial: {bool(np.all(np.diff(l2) < 0))}; "
            + (f"max|e| <= {target:g} at trial {hit}; " if target else "")
            + f"final {peak[-1]:.2e}")


def nominal() -> None:
    cfg = builtin_experiment("paper-model-based")
    laws = tuple(x for x in cfg.laws if x.name in ("norm_optimal", "newton", "pd"))
    for law, its, target in ((laws[1], 10, 1e-6), (laws[2], 6, 1e-8), (laws[0], 3, None)):
        with Timers() as tm:
            res = run_experiment(dataclasses.replace(cfg, laws=(law,), iterations=its),
                                 quiet=True)
        print(describe(res.laws[0], target))
        print(f"{'':13s} trial {1e3 * np.median(tm.trials):.1f} ms (median); learning update "
              f"{1e3 * np.median(tm.updates):.1f} ms (median), "
              f"{1e3 * np.max(tm.updates):.1f} ms (max); learner set-up "
              f"{tm.setup[0] if tm.setup else 0:.2f} s")


def mismatch() -> None:
    cfg = builtin_experiment("paper-model-based")
    law = next(x for x in cfg.laws if x.name == "norm_optimal")
    cases = {"payload 2 kg": {"m_pl": 2.0}, "masses +20 %": {"m1": 4.8, "m2": 3.6, "m3": 3.6},
             "masses -20 %": {"m1": 3.2, "m2": 2.4, "m3": 2.4},
             "friction 2 N m s": {"b1": 2.0, "b2": 2.0, "b3": 2.0}}
    nominal_params = {"m_pl": 0.0, "m1": 4.0, "m2": 3.0, "m3": 3.0, "b1": 0.0, "b2": 0.0,
                      "b3": 0.0}
    for label, params in cases.items():
        own = dataclasses.replace(law, model_based=dataclasses.replace(
            law.model_based, model_parameters={k: nominal_params[k] for k in params}))
        plant = dataclasses.replace(cfg.plant, parameters={**cfg.plant.parameters, **params})
        res = run_experiment(dataclasses.replace(cfg, plant=plant, laws=(own,)), quiet=True)
        print(f"[{label}]")
        print(describe(res.laws[0], 1e-4))


def fmu() -> None:
    sys.path.insert(0, str(ROOT / "tests"))
    from fmu_testing import binary_member, compile_fmu_library, zip_fmu

    third = ROOT / "tests" / "data" / "thirdparty"
    with tempfile.TemporaryDirectory() as tmp:
        lib = compile_fmu_library(third / "mass_spring.c", Path(tmp) / "MassSpring.so")
        path = zip_fmu({"modelDescription.xml": (third / "modelDescription.xml").read_bytes(),
                        binary_member("MassSpring"): lib}, Path(tmp) / "MassSpring.fmu")
        for isolated in (False, True):
            data = {
                "name": "ms", "iterations": 20,
                "plant": {"fmu": str(path), "inputs": ["F"], "outputs": ["pos"],
                          "velocities": ["vel"], "monitor": [], "isolated": isolated,
                          "parameters": {"m": 1.0, "c": 0.5, "k": 4.0, "pos0": 0.0}},
                "trial": {"duration": 2.0, "step": 0.01},
                "reference": {"signals": {"pos": "0.1*(1 - cos(pi*t))"}},
                "laws": [{"name": "norm_optimal", "type": "norm_optimal",
                          "model": "identified", "input_weights": 1e-6},
                         {"name": "gradient", "type": "gradient", "model": "identified"},
                         {"name": "pd", "type": "pd", "kp": 20.0, "kd": 10.0}],
            }
            with Timers() as tm:
                res = run_experiment(parse_experiment(data), quiet=True)
            print(f"[isolated = {isolated}; learner set-up (identification) "
                  + ", ".join(f"{s:.2f} s" for s in tm.setup) + "]")
            for lr in res.laws:
                peak, _ = curves(lr)
                print(describe(lr) + f"; reduction {peak[0] / peak[-1]:.0f}x")


def sweep() -> None:
    from ilc_cosim.analysis.model_based import analyze_model_based_law, predicted_errors
    from ilc_cosim.sweep import run_sweep

    spec = ROOT / "benchmarks" / "model_based_mismatch.toml"
    with tempfile.TemporaryDirectory() as tmp:
        res = run_sweep(spec, out_dir=Path(tmp) / "sweep", quiet=True, workers=2)
        records = sorted(res.points, key=lambda r: r["values"]["mismatch.m_pl"])
    cfg = builtin_experiment("paper-model-based")
    grid = tomllib.loads(spec.read_text())
    print("m_pl  law           measured: l2 decreasing, trials to 1e-4, final | predicted: "
          "l2 decreasing (linear, whole trial); worst case (first 400 steps): positivity, "
          "||I - G_true L||")
    for rec in records:
        m_pl = rec["values"]["mismatch.m_pl"]
        for name in grid["laws"]:
            lr = rec["laws"][name]
            l2 = np.array([np.nan if v is None else v for v in lr["l2_curve"]])
            law = next(x for x in cfg.laws if x.name == name)
            rep = analyze_model_based_law(cfg, law, plant_parameters={"m_pl": m_pl})
            mm = rep.mismatch
            pred = predicted_errors(cfg, law, len(l2), plant_parameters={"m_pl": m_pl})
            print(f"{m_pl:4g}  {name:13s} {bool(np.all(np.diff(l2) < 0))!s:5s} "
                  f"{lr['iterations_to_tolerance']!s:>4s} {lr['final_max_tracked_error']:.2e} "
                  f"({lr['status']}) | {bool(np.all(np.diff(pred) < 0))!s:5s} | "
                  f"{mm['positivity']:+.3f} {mm['error_contraction']:.4f}")


PARTS = {"nominal": nominal, "mismatch": mismatch, "fmu": fmu, "sweep": sweep}

if __name__ == "__main__":
    for part in sys.argv[1:] or list(PARTS):
        print(f"== {part}")
        PARTS[part]()

"""Benchmark: the 7-FMU arm-with-drives system against the bare arm, in one run.

Run from the repository root (not part of the test suite)::

    python benchmarks/system_benchmark.py            # about 1 minute
    python benchmarks/system_benchmark.py --quick    # fewer repeats, no learning runs

It measures, in the same process:

1. one 10 s / 1 ms trial (the ``ilc`` law, parallel PD-ILC with feedback): the bare arm
   FMU in the compiled trial loop; the system (arm + 3 drives + 3 encoders, SSP) with the
   compiled trial loop driving the compiled Gauss-Seidel master; the same in Python;
2. the cross-check against libcosim (``libcosimpy``): the system stepped by
   ``SystemPlant(master="jacobi")`` (compiled) and by libcosim's fixed-step algorithm from
   the same SSP, the same input (the applied input of a closed-loop trial), max |dq|;
3. what the drives, their limits and the encoders cost the learning: 30 iterations of
   the arm-drives experiment with the true angles and rates, with quantised angles and
   true rates, with the encoders (as shipped), with the torque limits lifted, beside the
   bare arm's ``ilc`` law of the paper experiment.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
import tomllib
import warnings

import numpy as np

from ilc_cosim.config import builtin_experiment, builtin_toml_text, parse_experiment
from ilc_cosim.export import ensure_fmu
from ilc_cosim.export.systems import ensure_system
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.master.trial import TrialRunner
from ilc_cosim.plants import FmuPlant
from ilc_cosim.plants.system_plant import SystemPlant
from ilc_cosim.reference import time_grid

warnings.simplefilter("ignore")


def interleaved(fns: dict, repeats: int) -> dict:
    """Minimum wall time of each function, measured in alternation, s."""
    times: dict = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {name: min(v) for name, v in times.items()}


def signals(cfg):
    t = time_grid(cfg.trial.duration, cfg.trial.step)
    values, rates = cfg.reference.evaluate(t)
    idx = [cfg.reference.signal_names.index(n) for n in cfg.plant.outputs]
    return np.ascontiguousarray(values[:, idx]), np.ascontiguousarray(rates[:, idx])


def start_of(cfg, r, rd) -> dict:
    from ilc_cosim.master.plant_setup import start_values

    return start_values(cfg.plant, r[0], rd[0])


def bench_trials(repeats: int) -> tuple[dict, np.ndarray]:
    paper = builtin_experiment("paper")
    bare_law = next(law for law in paper.laws if law.name == "ilc")
    r_b, rd_b = signals(paper)
    bare = FmuPlant(ensure_fmu("robot3r"), inputs=paper.plant.inputs,
                    outputs=paper.plant.output_order, velocity_of=dict(
                        zip(paper.plant.outputs, paper.plant.velocities, strict=True)),
                    start_values={f"{k}_0": v for k, v in start_of(paper, r_b, rd_b).items()})
    cfg = builtin_experiment("arm-drives")
    law = cfg.laws[0]
    r, rd = signals(cfg)
    system = SystemPlant(ensure_system(), inputs=cfg.plant.inputs,
                         outputs=cfg.plant.output_order,
                         velocity_of=dict(zip(cfg.plant.outputs, cfg.plant.velocities,
                                              strict=True)),
                         parameters=cfg.plant.parameters, start_values=start_of(cfg, r, rd))
    n_samples = r.shape[0]
    runners = {
        "bare arm FMU, compiled trial loop": TrialRunner(bare, bare_law, r_b, rd_b, 1e-3,
                                                         has_velocity=True),
        "7-FMU system, compiled loop + compiled master": TrialRunner(
            system, law, r, rd, 1e-3, has_velocity=True),
    }
    assert all(rn.native for rn in runners.values())
    u0 = np.zeros((n_samples, 3))
    fns = {name: (lambda rn=rn: rn.run(u0, 1)) for name, rn in runners.items()}
    times = interleaved(fns, repeats)
    py = TrialRunner(system, law, r, rd, 1e-3, has_velocity=True, native=False)
    t0 = time.perf_counter()
    slow = py.run(u0, 1)
    times["7-FMU system, Python loop + Python master"] = time.perf_counter() - t0
    fast = runners["7-FMU system, compiled loop + compiled master"].run(u0, 1)
    same = np.array_equal(fast.y, slow.y)
    print(f"compiled and Python paths give the same trial bit for bit: {same}")
    bare.close()
    system.close()
    return times, fast.u


def cross_check(u: np.ndarray) -> None:
    try:
        from ilc_cosim.plants.libcosim_run import run_libcosim
    except ImportError:  # pragma: no cover
        print("libcosimpy not installed: no cross-check")
        return
    import sys

    sys.path.insert(0, "tests")
    from system_testing import run_native

    cfg = builtin_experiment("arm-drives")
    ins = list(cfg.plant.inputs)
    outs = ["arm.q1", "arm.q2", "arm.q3", "enc1.q_meas", "enc2.q_meas", "enc3.q_meas"]
    ssp = ensure_system()
    t0 = time.perf_counter()
    ref = run_libcosim(ssp, ins, outs, u[:-1], 1e-3)
    t_lib = time.perf_counter() - t0
    results = {}
    for master in ("jacobi", "gauss_seidel"):
        with SystemPlant(ssp, inputs=ins, outputs=outs, master=master) as plant:
            t0 = time.perf_counter()
            results[master] = run_native(plant, u[:-1], 1e-3)
            results[master + "_t"] = time.perf_counter() - t0
    d = np.abs(results["jacobi"][1:] - ref[1:])
    print("\nlibcosim (fixed-step, Jacobi) vs SystemPlant(master='jacobi'), 10 s at 1 ms, "
          "the closed-loop input of one trial replayed open loop:")
    print(f"  max |dq| over the trial = {d[:, :3].max():.2e} rad "
          f"(per joint {', '.join(f'{v:.1e}' for v in d[:, :3].max(axis=0))}); "
          f"encoder angles identical: {bool(d[:, 3:].max() == 0.0)}")
    g = np.abs(results["gauss_seidel"] - results["jacobi"])[:, :3].max()
    print(f"  Gauss-Seidel vs Jacobi (the master order itself): max |dq| = {g:.2e} rad")
    print(f"  libcosim {t_lib:.2f} s per trial (Python per-step calls included)")


def learning_costs() -> None:
    paper = builtin_experiment("paper")
    paper = dataclasses.replace(paper, laws=tuple(law for law in paper.laws
                                                  if law.name == "ilc"))
    cfg = builtin_experiment("arm-drives")
    p = cfg.plant
    true_out = ("arm.q1", "arm.q2", "arm.q3")
    true_sensing = dataclasses.replace(p, outputs=true_out,
                                       velocities=("arm.qd1", "arm.qd2", "arm.qd3"),
                                       monitor=("arm.x", "arm.y"))
    # the bare arm's ilc gains divided by the drives' 10 N m/V (as before the two CHOICEs)
    text = builtin_toml_text("arm-drives").replace(
        "kd = [10.0, 5.0, 1.0]", "kd = [30.0, 15.0, 3.0]").replace(
        "kd = [20.0, 10.0, 1.0]", "kd = [30.0, 15.0, 3.0]")
    scaled = parse_experiment(tomllib.loads(text), "arm_drives.toml")
    variants = {
        "bare arm (paper, ilc law, N m)": paper,
        "drives, true sensing, bare gains / 10": dataclasses.replace(scaled, plant=dataclasses
                                                                     .replace(true_sensing)),
        "drives + encoders, bare gains / 10": scaled,
        "drives, true angles and rates": dataclasses.replace(cfg, plant=true_sensing),
        "drives, quantised angles, true rates": dataclasses.replace(
            cfg, plant=dataclasses.replace(p, velocities=("arm.qd1", "arm.qd2", "arm.qd3"))),
        "drives + encoders (arm-drives)": cfg,
        "drives + encoders, no torque limits": dataclasses.replace(
            cfg, plant=dataclasses.replace(p, parameters={
                **p.parameters, "drive1.tau_max": 1e6, "drive2.tau_max": 1e6,
                "drive3.tau_max": 1e6})),
    }
    print("\nlearning, 30 iterations (max |e| of the true joint angles, rad):")
    print(f"  {'variant':40s} {'iter 1':>9s} {'iter 5':>9s} {'iter 10':>9s} {'iter 30':>9s}"
          f" {'<=1e-2 at':>9s}")
    for name, c in variants.items():
        res = run_experiment(c, quiet=True).law("ilc")
        true = [s for s in ("q1", "q2", "q3", "arm.q1", "arm.q2", "arm.q3")
                if s in res.metrics[0].max_abs_error]
        rows = [max(m.max_abs_error[s] for s in true) for m in res.metrics]
        reach = next((i + 1 for i, v in enumerate(rows) if v <= 1e-2), None)
        print(f"  {name:40s} {rows[0]:9.2e} {rows[4]:9.2e} {rows[9]:9.2e} {rows[29]:9.2e} "
              f"{reach if reach else '-':>9}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    times, u = bench_trials(5 if args.quick else 15)
    bare = times["bare arm FMU, compiled trial loop"]
    print("\none 10 s / 1 ms trial (best of the interleaved repeats):")
    for name, t in times.items():
        print(f"  {name:48s} {t * 1e3:8.2f} ms  {t / bare:6.2f}x  {t / 1e4 * 1e6:6.2f} us/step")
    cross_check(u)
    if not args.quick:
        learning_costs()


if __name__ == "__main__":
    main()

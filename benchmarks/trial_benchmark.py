"""Benchmark: the cost of one trial and of the paper experiment, side by side in one run.

Run from the repository root (not part of the test suite)::

    python benchmarks/trial_benchmark.py            # full: about 1-2 minutes
    python benchmarks/trial_benchmark.py --quick    # fewer repeats, 3-iteration scipy run

It measures, in the same process and run:

1. one 10 s / 1 ms trial of the 3R FMU (FMI 2.0, fixed-gain PD law, current-trial mode):
   a pure-C loop calling the FMU (the limit), the project's compiled trial loop, the
   project's Python loop, a naive fmpy ``setReal/doStep/getReal`` loop, and
   ``fmpy.simulate_fmu`` with an input array (open loop, the same input);
2. the paper's whole experiment (two laws, 30 iterations, excluding FMU build and
   report): the project's default path against a scipy ``solve_ivp`` (RK45)
   implementation of the same experiment with the PD feedback in the right-hand side;
3. the peak memory (max RSS) of the paper experiment with all signals kept, measured in
   a fresh subprocess.
"""

from __future__ import annotations

import argparse
import ctypes
import dataclasses
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from ilc_cosim.config import paper_experiment
from ilc_cosim.export import ensure_fmu
from ilc_cosim.learning import FixedGains
from ilc_cosim.master.compiled import compile_c
from ilc_cosim.master.experiment import run_experiment
from ilc_cosim.master.trial import TrialRunner
from ilc_cosim.model import load_builtin_model
from ilc_cosim.plants import FmuPlant
from ilc_cosim.reference import time_grid

HERE = Path(__file__).parent
warnings.simplefilter("ignore")


def best_of(fn, repeats: int) -> float:
    """Minimum wall time of ``repeats`` calls, s (the least disturbed run)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def interleaved(fns: dict, repeats: int) -> dict:
    """Minimum wall time of each function, measured in alternation, s."""
    times: dict = {name: [] for name in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {name: min(v) for name, v in times.items()}


def paper_signals():
    cfg = paper_experiment()
    t = time_grid(cfg.trial.duration, cfg.trial.step)
    values, rates = cfg.reference.evaluate(t)
    idx = [cfg.reference.signal_names.index(n) for n in cfg.plant.outputs]
    return cfg, t, np.ascontiguousarray(values[:, idx]), np.ascontiguousarray(rates[:, idx])


# -- 1. one trial ---------------------------------------------------------------------
def bench_one_trial(repeats: int) -> list[tuple[str, float]]:
    cfg, t, r, rd = paper_signals()
    pd = cfg.laws[0]
    assert isinstance(pd.gains, FixedGains)
    path = ensure_fmu("robot3r")
    plant = FmuPlant(path, inputs=cfg.plant.inputs, outputs=cfg.plant.output_order)
    n, dt, n_samples = 3, cfg.trial.step, len(t)
    u_ff = np.zeros((n_samples, n))
    rows: list[tuple[str, float]] = []

    lib = ctypes.CDLL(str(compile_c("pure_c_loop", {"pure.c": (HERE / "pure_c_loop.c")
                                                   .read_text()}, "pure.c")))
    fn = lib.pure_c_trial
    fn.restype = ctypes.c_int
    y = np.zeros((n_samples, len(cfg.plant.output_order)))
    u = np.zeros((n_samples, n))
    kp, kd = np.array(pd.gains.kp), np.array(pd.gains.kd)

    def pure_c():
        plant.reset()
        iface = plant.native_interface()
        status = fn(ctypes.c_void_p(iface.component), ctypes.c_void_p(iface.set_real),
                    ctypes.c_void_p(iface.get_real), ctypes.c_void_p(iface.do_step),
                    iface.vr_in, ctypes.c_long(n), iface.vr_out, ctypes.c_long(iface.n_out),
                    ctypes.c_long(n_samples), ctypes.c_double(dt),
                    r.ctypes.data_as(ctypes.c_void_p), rd.ctypes.data_as(ctypes.c_void_p),
                    u_ff.ctypes.data_as(ctypes.c_void_p), kp.ctypes.data_as(ctypes.c_void_p),
                    kd.ctypes.data_as(ctypes.c_void_p), y.ctypes.data_as(ctypes.c_void_p),
                    u.ctypes.data_as(ctypes.c_void_p))
        assert status == 0

    compiled = TrialRunner(plant, pd, r, rd, dt, has_velocity=True)
    assert compiled.native
    trial = compiled.run(u_ff, 1)
    pure_c()
    np.testing.assert_allclose(trial.y, y, rtol=0, atol=1e-12)  # same trajectory as pure C
    fast = interleaved({"pure": pure_c, "compiled": lambda: compiled.run(u_ff, 1)}, repeats)
    rows.append(("pure-C loop calling the FMU (limit)", fast["pure"]))
    rows.append(("compiled trial loop (ilc-cosim default)", fast["compiled"]))
    python = TrialRunner(plant, pd, r, rd, dt, has_velocity=True, native=False)
    rows.append(("ilc-cosim Python loop", best_of(lambda: python.run(u_ff, 1),
                                                  max(1, repeats // 3))))
    plant.close()

    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(path))
    vrs = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="naive")
    fmu.instantiate()
    vr_in = [vrs[n_] for n_ in cfg.plant.inputs]
    vr_out = [vrs[n_] for n_ in cfg.plant.output_order]

    def naive():
        fmu.reset()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        time_now = 0.0
        for k in range(n_samples):
            yk = np.array(fmu.getReal(vr_out))
            uk = u_ff[k] + kp * (r[k] - yk[:3]) + kd * (rd[k] - yk[3:6])
            if k == n_samples - 1:
                break
            fmu.setReal(vr_in, list(uk))
            fmu.doStep(currentCommunicationPoint=time_now, communicationStepSize=dt)
            time_now += dt

    rows.append(("naive fmpy setReal/doStep/getReal loop", best_of(naive, max(1, repeats // 3))))
    fmu.terminate()
    fmu.freeInstance()

    from fmpy import simulate_fmu
    signals = np.zeros(n_samples, dtype=[("time", float)] + [(nm, float) for nm in
                                                                 cfg.plant.inputs])
    signals["time"] = t
    for i, nm in enumerate(cfg.plant.inputs):
        signals[nm] = trial.u[:, i]

    def simulate():
        simulate_fmu(str(path), stop_time=t[-1], step_size=dt, output_interval=dt,
                     input=signals, output=list(cfg.plant.output_order),
                     fmi_type="CoSimulation")

    rows.append(("fmpy.simulate_fmu with an input array (open loop)",
                 best_of(simulate, max(1, repeats // 3))))
    return rows


# -- 2. the paper experiment ----------------------------------------------------------
def scipy_experiment(iterations: int) -> list[float]:
    """The paper experiment written directly with scipy's solve_ivp (RK45, rtol 1e-6):
    continuous-time PD feedback in the right-hand side, the stored input interpolated
    linearly between the 1 ms samples. Returns the final max |e| per law."""
    from scipy.integrate import solve_ivp

    cfg, t, r, rd = paper_signals()
    model = load_builtin_model("robot3r")
    ode = model.ode_function()
    p = model.parameter_vector()
    finals = []
    for law in cfg.laws:
        g = law.gains
        if isinstance(g, FixedGains):
            def gains(e, g=g):
                return np.array(g.kp), np.array(g.kd)
        else:
            a_p, b_p, c_p = (np.array(v) for v in (g.a_p, g.b_p, g.c_p))
            a_d, b_d, c_d, d_d = (np.array(v) for v in (g.a_d, g.b_d, g.c_d, g.d_d))

            def gains(e, a_p=a_p, b_p=b_p, c_p=c_p, a_d=a_d, b_d=b_d, c_d=c_d, d_d=d_d):
                return (a_p + b_p * (1 - 1 / np.cosh(c_p * e)),
                        a_d + b_d / (1 + c_d * np.exp(d_d * e)))
        u_ff = np.zeros((len(t), 3))
        for _ in range(iterations):
            def u_of(tt, x, u_ff=u_ff):
                ref = np.array([np.sin(np.pi * tt / 6), np.sin(tt), np.pi / 8 * tt])
                dref = np.array([np.pi / 6 * np.cos(np.pi * tt / 6), np.cos(tt), np.pi / 8])
                e, de = ref - x[:3], dref - x[3:]
                kp, kd = gains(e)
                uff = np.array([np.interp(tt, t, u_ff[:, i]) for i in range(3)])
                return uff + kp * e + kd * de

            def rhs(tt, x, u_of=u_of):
                return np.asarray(ode(x, u_of(tt, x), p)).ravel()

            sol = solve_ivp(rhs, (t[0], t[-1]), np.zeros(6), t_eval=t, rtol=1e-6, atol=1e-8)
            x = sol.y.T
            u_ff = np.array([u_of(tt, xx) for tt, xx in zip(t, x, strict=True)])
            err = np.max(np.abs(r - x[:, :3]))
        finals.append(float(err))
    return finals


def bench_experiment(scipy_iterations: int) -> list[tuple[str, float]]:
    cfg = paper_experiment()
    ensure_fmu("robot3r")
    run_experiment(dataclasses.replace(cfg, iterations=1), quiet=True)  # warm caches
    t0 = time.perf_counter()
    result = run_experiment(cfg, quiet=True)
    ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    finals = scipy_experiment(scipy_iterations)
    theirs = (time.perf_counter() - t0) * cfg.iterations / scipy_iterations
    ours_final = [lr.metrics[-1].max_tracked_error for lr in result.laws]
    print(f"  final max |e| (rad), ilc-cosim: {ours_final}; scipy "
          f"({scipy_iterations} iterations): {finals}")
    note = "" if scipy_iterations == 30 else f" (x30/{scipy_iterations} iterations)"
    return [("paper experiment, ilc-cosim default path", ours),
            (f"paper experiment, scipy solve_ivp (RK45){note}", theirs)]


def bench_memory() -> float:
    code = ("import resource, warnings; warnings.simplefilter('ignore');"
            "from ilc_cosim.config import paper_experiment;"
            "from ilc_cosim.master.experiment import run_experiment;"
            "res = run_experiment(paper_experiment(), quiet=True);"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    return int(out.stdout.strip().splitlines()[-1]) / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    repeats = 5 if args.quick else 15
    rows = bench_one_trial(repeats)
    limit = rows[0][1]
    print(f"\n1. One 10 s / 1 ms trial of the 3R FMU (FMI 2.0), best of {repeats}")
    print(f"   {'path':<52} {'time':>10} {'x limit':>9} {'per step':>10}")
    for name, sec in rows:
        print(f"   {name:<52} {sec * 1e3:8.2f} ms {sec / limit:8.2f}x {sec / 1e4 * 1e6:7.2f} us")
    exp = bench_experiment(3 if args.quick else 30)
    print("\n2. The paper experiment (2 laws x 30 iterations, FMU built, no report)")
    for name, sec in exp:
        print(f"   {name:<72} {sec:8.2f} s")
    print(f"   speed-up: {exp[1][1] / exp[0][1]:.0f}x")
    mem = bench_memory()
    print(f"\n3. Peak memory (max RSS) of the paper experiment, all signals kept: {mem:.0f} MB")


if __name__ == "__main__":
    main()

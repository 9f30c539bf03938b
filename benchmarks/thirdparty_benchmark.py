"""Third-party FMU figures: model exchange against fmpy.simulate_fmu and against
co-simulation, and identification timing (before: one trial pair per pulse or get/set-state
sweeps; after: batched impulse responses) with the error estimate.

Builds its FMUs from the test sources (``tests/data/thirdparty``) and the project's
exporter into a temporary directory; needs a C compiler. Not part of the test suite::

    python benchmarks/thirdparty_benchmark.py [--horizon 300] [--skip-slow]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from fmu_testing import build_test_fmu  # noqa: E402

from ilc_cosim.analysis.fmu_linearise import identify_lifted_plant  # noqa: E402
from ilc_cosim.plants import FmuPlant  # noqa: E402

DATA = ROOT / "tests" / "data" / "thirdparty"
DT = 1e-3


def run(plant: FmuPlant, u: np.ndarray, dt: float = DT) -> np.ndarray:
    y = np.zeros((len(u) + 1, len(plant.output_names)))
    plant.read(y[0])
    for k in range(len(u)):
        plant.step(u[k], dt)
        plant.read(y[k + 1])
    return y


def me_vs_simulate_fmu(hard_stop: Path) -> None:
    import fmpy

    n = 3000
    sig = np.array([(0.0, 2.1), (n * DT, 2.1)], dtype=[("time", float), ("F", float)])
    print("ME (HardStop, bouncing, F = 2.1 N, 3 s at 1 ms) vs fmpy.simulate_fmu (CVode):")
    for rtol in (1e-6, 1e-10):
        t0 = time.perf_counter()
        ref = fmpy.simulate_fmu(str(hard_stop), stop_time=n * DT, output_interval=DT,
                                input=sig, output=["pos", "vel", "bounces"],
                                relative_tolerance=rtol, record_events=False)
        t_ref = time.perf_counter() - t0
        for solver in ("cvode", "rk4"):
            with FmuPlant(hard_stop, inputs=["F"], outputs=["pos", "vel", "bounces"],
                          solver=solver, rtol=rtol, n_substeps=2) as fp:
                t0 = time.perf_counter()
                y = run(fp, np.full((n, 1), 2.1))
                t_us = time.perf_counter() - t0
            d = max(np.max(np.abs(y[:, 0] - ref["pos"])), np.max(np.abs(y[:, 1] - ref["vel"])))
            same = bool(np.array_equal(y[:, 2], ref["bounces"]))
            print(f"  rtol {rtol:g}: ours {solver:5s} {t_us:.2f} s, fmpy {t_ref:.2f} s: "
                  f"max |diff| pos/vel {d:.2e}, bounce counts identical: {same}")


def me_vs_cs(robot: Path) -> None:
    from ilc_cosim.model import load_builtin_model

    m = load_builtin_model("robot3r")
    u = np.random.default_rng(1).normal(0.0, 20.0, (2000, 3))
    kw = dict(inputs=m.input_names, outputs=m.output_names)
    with FmuPlant(robot, **kw) as cs:
        t0 = time.perf_counter()
        y_cs = run(cs, u)
        t_cs = time.perf_counter() - t0
    print("Robot3R (project exporter, FMI 2), 2 s at 1 ms, random torques: ME vs CS")
    print(f"  CS (internal RK4, 1 substep): {t_cs:.3f} s")
    for solver, extra in (("rk4", {"n_substeps": 1}), ("cvode", {"rtol": 1e-10}),
                          ("cvode", {"rtol": 1e-6})):
        with FmuPlant(robot, interface="model_exchange", solver=solver, **extra, **kw) as me:
            t0 = time.perf_counter()
            y = run(me, u)
            t_me = time.perf_counter() - t0
        print(f"  ME {solver} {extra}: {t_me:.3f} s, max |y_ME - y_CS| "
              f"{np.max(np.abs(y - y_cs)):.2e} (max |y| {np.max(np.abs(y_cs)):.3g})")


def identification(paths: dict[str, Path], horizon: int, skip_slow: bool) -> None:
    cases = [
        ("Arrays (FMI 3 CS, 2 inputs, coupled lags), no get/set state", paths["arrays"],
         dict(inputs=["u"], outputs=["y"], parameters={"n": 2, "G": [1, 0.5, -0.3, 2]}),
         0.01, ("pulse", "batched", "auto")),
        ("Arrays, with get/set state", paths["arrays_state"],
         dict(inputs=["u"], outputs=["y"], parameters={"n": 2, "G": [1, 0.5, -0.3, 2]}),
         0.01, ("state", "batched", "auto")),
        ("HardStop (FMI 2 ME, RK4 x 10), linear range, no get/set used", paths["hard_stop"],
         dict(inputs=["F"], outputs=["pos", "vel"], solver="rk4", n_substeps=10,
              parameters={"k": 4.0, "c": 1.0, "pos_max": 100.0}),
         0.01, ("pulse", "batched")),
        ("HardStop, linear range, with get/set state", paths["hard_stop"],
         dict(inputs=["F"], outputs=["pos", "vel"], solver="rk4", n_substeps=10,
              parameters={"k": 4.0, "c": 1.0, "pos_max": 100.0}),
         0.01, ("state", "auto")),
        ("Robot3R (ME, RK4), nonlinear, falling from rest (LTV)", paths["robot"],
         dict(inputs=["tau1", "tau2", "tau3"], outputs=["q1", "q2", "q3"],
              interface="model_exchange", solver="rk4", n_substeps=1),
         0.001, ("state", "batched", "auto")),
    ]
    print(f"identification, horizon {horizon} steps:")
    for title, path, kw, dt, methods in cases:
        print(f"  {title}")
        ref = None
        with FmuPlant(path, **kw) as fp:
            nu = len(fp.input_names)
            for method in methods:
                if skip_slow and method == "pulse":
                    continue
                t0 = time.perf_counter()
                g, info = identify_lifted_plant(fp, np.zeros((horizon, nu)), dt, method=method)
                sec = time.perf_counter() - t0
                if ref is None:
                    ref = g
                dev = np.max(np.abs(g - ref)) / max(np.max(np.abs(ref)), 1e-300)
                err = info["relative_error"]
                print(f"    {method:8s} -> {info['method']:8s} {sec:7.2f} s, {info['steps']:7d} "
                      f"steps, error estimate {err:.2e}, max|G - G_{methods[0]}|/max|G| "
                      f"{dev:.1e}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--horizon", type=int, default=300)
    ap.add_argument("--skip-slow", action="store_true", help="skip the one-trial-per-pulse runs")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        md = (DATA / "arrays" / "modelDescription.xml").read_text().replace(
            'canHandleVariableCommunicationStepSize="true"',
            'canHandleVariableCommunicationStepSize="true" canGetAndSetFMUState="true"')
        from ilc_cosim.export import export_fmu
        from ilc_cosim.model import load_builtin_model

        paths = {
            "hard_stop": build_test_fmu(DATA / "hard_stop", "HardStop", root / "HS.fmu", 2),
            "arrays": build_test_fmu(DATA / "arrays", "Arrays", root / "A.fmu", 3),
            "arrays_state": build_test_fmu(DATA / "arrays", "Arrays", root / "AS.fmu", 3, md),
            "robot": export_fmu(load_builtin_model("robot3r"), root / "Robot3R.fmu",
                                fmi_version=2, n_substeps=1),
        }
        me_vs_simulate_fmu(paths["hard_stop"])
        me_vs_cs(paths["robot"])
        identification(paths, args.horizon, args.skip_slow)


if __name__ == "__main__":
    main()

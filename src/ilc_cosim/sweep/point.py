"""The point function: run one sweep point and return a small JSON-ready dict.

:func:`run_point` is a top-level function of plain data in, plain data out, so the local
process pool and Dask ship it the same way. It never raises for a bad point: a point
whose configuration is invalid (a parameter outside the model's declared range: the
reason starts with ``refused:``) or whose FMU fails is returned with ``status = "failed"``
and the reason; one where a law diverges with ``status = "diverged"``.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
import warnings
from typing import Any

import numpy as np

from ilc_cosim.exceptions import ConfigError

__all__ = ["run_point", "failed_record", "POINT_KEYS"]

#: Keys copied from the point into its result (with ``point`` itself, the full input).
POINT_KEYS = ("index", "spec_hash", "values", "seed", "nominal_parameters",
              "plant_parameters", "noise_std", "start_offsets")


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def _law_record(lr: Any, tolerance: float | None) -> dict:
    curve = [m.max_tracked_error for m in lr.metrics]
    reached = None
    if tolerance is not None:
        reached = next((k for k, e in enumerate(curve, 1) if e <= tolerance), None)
    last = lr.metrics[-1]
    signals = list(last.max_abs_error)
    n = len(lr.metrics[0].peak_input) if lr.metrics else len(signals)  # one input per
    # tracked signal, and the tracked signals come first
    return {
        "status": lr.verdict.status,
        "reason": lr.verdict.reason,
        "iterations": lr.verdict.iterations,
        "iterations_to_tolerance": reached,
        "final_max_tracked_error": _finite(curve[-1]),
        "final_max_abs_error": {k: _finite(v) for k, v in last.max_abs_error.items()},
        "curve": [_finite(e) for e in curve],
        # per trial sqrt(sum of the tracked signals' mean squares) = ||e||_2 / sqrt(N + 1):
        # whether the learning error decreases monotonically
        "l2_curve": [_finite(math.sqrt(sum(v ** 2 for v in list(m.rms_error.values())[:n])))
                     for m in lr.metrics],
        "curve_signals": {s: [_finite(m.max_abs_error[s]) for m in lr.metrics]
                          for s in signals},
    }


def _run_laws(point: dict) -> dict[str, dict]:
    from ilc_cosim.config import parse_experiment
    from ilc_cosim.master.experiment import run_experiment
    from ilc_cosim.master.plant_setup import open_plant
    from ilc_cosim.reference import time_grid
    from ilc_cosim.sweep.noise import NoisyPlant

    cfg = parse_experiment(point["experiment"], point["source"])
    r0 = rd0 = None
    if cfg.plant.align_start:
        t = time_grid(cfg.trial.duration, cfg.trial.step)
        values, rates = cfg.reference.evaluate(t)
        order = [cfg.reference.signal_names.index(s) for s in cfg.plant.outputs]
        r0, rd0 = values[0, order], rates[0, order]
    seed = np.random.SeedSequence(point["seed"]["entropy"],
                                  spawn_key=tuple(point["seed"]["spawn_key"]))
    noise = {k: v for k, v in point["noise_std"].items() if v > 0}
    out: dict[str, dict] = {}
    with open_plant(cfg.plant, r0=r0, rd0=rd0) as handle:
        for law in cfg.laws:
            # each law sees the same noise sequence (common random numbers)
            plant = NoisyPlant(handle.plant, noise, seed) if noise else handle.plant
            res = run_experiment(dataclasses.replace(cfg, laws=(law,)), quiet=True,
                                 compiled=point["compiled"], plant=plant)
            out[law.name] = _law_record(res.laws[0], point["tolerance"])
            out[law.name]["units"] = dict(handle.info.get("units") or {})  # for the report
    return out


def _base_record(point: dict) -> dict:
    rec = {k: point[k] for k in POINT_KEYS if k in point}
    rec["point"] = point
    return rec


def failed_record(point: dict, reason: str) -> dict:
    """The result of a point that could not run (``status = "failed"``)."""
    rec = _base_record(point)
    rec.update(status="failed", reason=reason, laws={}, warnings=[], elapsed=0.0,
               worker_pid=None)
    return rec


def run_point(point: dict) -> dict:
    """Run one sweep point.

    Parameters
    ----------
    point : dict
        A point of :func:`ilc_cosim.sweep.sampling.build_plan` (also stored under
        ``"point"`` in every point file, so a stored point can be rerun alone).

    Returns
    -------
    dict
        ``status`` ("ok", "diverged" or "failed"), ``reason``, per law ``laws[name]``
        (verdict status and reason, iterations, iterations to tolerance, final max |e|
        per signal, error curve), the point's values, seed and parameters, the warnings
        raised, ``elapsed`` (s) and ``worker_pid``.
    """
    start = time.perf_counter()
    rec = _base_record(point)
    caught: list[str] = []
    try:
        with warnings.catch_warnings(record=True) as record:
            warnings.simplefilter("always")
            laws = _run_laws(point)
        caught = [f"{w.category.__name__}: {w.message}" for w in record]
    except ConfigError as exc:  # refused before it ran: invalid parameter values
        rec.update(failed_record(point, f"refused: {exc}"))
        rec.update(elapsed=time.perf_counter() - start, worker_pid=os.getpid())
        return rec
    except Exception as exc:  # a bad point is a result, not the end of the sweep
        rec.update(failed_record(point, f"{type(exc).__name__}: {exc}"))
        rec.update(elapsed=time.perf_counter() - start, worker_pid=os.getpid())
        return rec
    diverged = [f"{name}: {lr['reason']}" for name, lr in laws.items()
                if lr["status"] == "diverged"]
    fmu_failed = [f"{name}: the FMU failed: {lr['reason']}" for name, lr in laws.items()
                  if lr["status"] == "fmu_error"]
    rec.update(
        status="failed" if fmu_failed else "diverged" if diverged else "ok",
        reason="; ".join(fmu_failed + diverged),
        laws=laws,
        warnings=sorted(set(caught))[:20],
        elapsed=time.perf_counter() - start,
        worker_pid=os.getpid(),
    )
    return rec

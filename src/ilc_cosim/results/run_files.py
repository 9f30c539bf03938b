"""The small files of a run directory: ``run.json``, ``metrics.csv``, ``inputs.csv``.

They are text (diffable) and rewritten atomically. ``metrics.csv`` and ``inputs.csv`` are
written when a run ends, from the metrics in ``run.h5`` (so a resumed run's tables hold
every trial); ``run.json`` is written when the run starts (``"status": "running"``) and
rewritten when a law ends, a warning is raised and the run ends (``"complete"``).
"""

from __future__ import annotations

import csv
import dataclasses
import functools
import io
import platform
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from ilc_cosim.config import ExperimentConfig
from ilc_cosim.master.sink import RunHeader

__all__ = ["RUN_FORMAT", "package_versions", "run_json", "metrics_csv", "inputs_csv",
           "jsonable", "experiment_to_dict"]

RUN_FORMAT = "ilc-cosim-run/2"
METRIC_HEADER = ["law", "iteration", "signal", "max_abs_error", "rms_error"]
INPUT_HEADER = ["law", "iteration", "input", "peak_abs", "start_abs", "rms"]


@functools.cache
def _versions() -> tuple[tuple[str, str], ...]:
    out = {"python": platform.python_version()}
    for name in ("ilc-cosim", "numpy", "casadi", "fmpy", "control", "scipy", "matplotlib",
                 "h5py"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return tuple(out.items())


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages that determine the results (looked up once
    per process)."""
    return dict(_versions())


def jsonable(obj: Any) -> Any:
    """``obj`` with dataclasses, mappings, tuples and numpy values made JSON types."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict) or hasattr(obj, "items"):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return obj


def _law_type(law) -> str:
    return "self_learning" if type(law.gains).__name__ == "SelfLearningGains" else "pd"


def _law_json(law, verdict) -> dict:
    return {
        "name": law.name,
        "type": _law_type(law),
        "mode": law.mode,
        "gains": jsonable(law.gains),
        "lead": law.lead,
        "forgetting": law.forgetting,
        "q_filter": jsonable(law.q_filter),
        "input_limit": jsonable(law.input_limit),
        "feedback": jsonable(law.feedback),
        "verdict": jsonable(verdict),
    }



def _plant_json(plant) -> dict:
    """The plant configuration; the fields of a system plant (``ssp``, ``master``) only
    for a system, so run.json of other plants is what it was before systems existed."""
    out = jsonable(plant)
    if plant.ssp is None:
        out.pop("ssp", None)
        out.pop("master", None)
    return out

def run_json(header: RunHeader, verdicts: dict, warnings: list[str], *, status: str,
             created: str | None = None, resumed: list[str] | None = None) -> dict:
    """The content of ``run.json``.

    Parameters
    ----------
    header : RunHeader
    verdicts : dict
        Law name -> :class:`~ilc_cosim.master.experiment.Verdict` (laws not ended: absent).
    warnings : list of str
    status : {"running", "complete", "interrupted"}
    created, resumed : str, list of str
        ISO times the run was started and resumed.
    """
    cfg = header.config
    return {
        "format": RUN_FORMAT,
        "name": cfg.name,
        "description": cfg.description,
        "status": status,
        "created": created or now(),
        "resumed": list(resumed or []),
        "source": cfg.source,
        "config": {
            "plant": _plant_json(cfg.plant),
            "trial": jsonable(cfg.trial),
            "reference": {
                "signals": dict(cfg.reference.expressions),
                "constants": dict(cfg.reference.constants),
                "csv": cfg.reference.csv_path,
            },
            "iterations": cfg.iterations,
            "stop": jsonable(cfg.stop),
            "output": jsonable(cfg.output),
        },
        "experiment": experiment_to_dict(cfg),
        "laws": [_law_json(law, verdicts.get(law.name)) for law in cfg.laws],
        "signals": {
            "output_names": list(header.output_names),
            "reference_names": list(header.reference_names),
            "tracked": list(cfg.plant.outputs),
            "inputs": list(cfg.plant.inputs),
            "monitor": list(cfg.plant.monitor),
        },
        "store": {"file": "run.h5", "policy": cfg.output.store},
        "plant": header.plant_info,
        "versions": package_versions(),
        "warnings": list(dict.fromkeys(warnings)),
        "ok": all(v.ok for v in verdicts.values()),
    }


def now() -> str:
    """The current UTC time, ISO 8601 to the second."""
    return datetime.now(UTC).isoformat(timespec="seconds")


def _csv(rows: list[list[Any]], header: list[str]) -> str:
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return buf.getvalue()


def metrics_csv(laws: dict[str, dict[str, np.ndarray]], names: list[str]) -> str:
    """``metrics.csv``: per law (in order), iteration and signal ``names``."""
    rows = []
    for law, a in laws.items():
        for i in range(a["max_abs_error"].shape[0]):
            for j, sig in enumerate(names):
                rows.append([law, i + 1, sig, repr(float(a["max_abs_error"][i, j])),
                             repr(float(a["rms_error"][i, j]))])
    return _csv(rows, METRIC_HEADER)


def inputs_csv(laws: dict[str, dict[str, np.ndarray]], names: list[str]) -> str:
    """``inputs.csv``: per law, iteration and input ``names``."""
    rows = []
    for law, a in laws.items():
        for i in range(a["peak_abs"].shape[0]):
            for j, inp in enumerate(names):
                rows.append([law, i + 1, inp, repr(float(a["peak_abs"][i, j])),
                             repr(float(a["start_abs"][i, j])),
                             repr(float(a["rms_input"][i, j]))])
    return _csv(rows, INPUT_HEADER)


def experiment_to_dict(cfg: ExperimentConfig) -> dict[str, Any]:
    """The TOML-shaped document of ``cfg``: ``parse_experiment(experiment_to_dict(cfg))``
    rebuilds an equal configuration (floats survive JSON exactly; paths are made
    absolute), so a run directory holds the experiment it ran (``run.json``, key
    ``experiment``) and can be resumed."""
    p = cfg.plant
    plant: dict[str, Any] = {
        "backend": p.backend, "fmi_version": p.fmi_version, "n_substeps": p.n_substeps,
        "inputs": list(p.inputs), "outputs": list(p.outputs),
        "velocities": list(p.velocities), "monitor": list(p.monitor),
        "parameters": dict(p.parameters), "start": dict(p.start),
        "align_start": p.align_start, "start_variables": list(p.start_variables),
        "isolated": p.isolated, "timeout": p.timeout,
    }
    if p.ssp is not None:
        plant.update(ssp=str(Path(p.ssp).resolve()), master=p.master)
    else:
        plant.update({"model": p.model} if p.model is not None
                     else {"fmu": str(Path(p.fmu).resolve())})
    reference: dict[str, Any] = {"constants": dict(cfg.reference.constants)}
    if cfg.reference.csv_path is not None:
        reference["csv"] = str(Path(cfg.reference.csv_path).resolve())
    else:
        reference["signals"] = dict(cfg.reference.expressions)
    laws = []
    for law in cfg.laws:
        table: dict[str, Any] = {"name": law.name, "type": _law_type(law), "mode": law.mode,
                                 "lead": law.lead, "forgetting": law.forgetting}
        table.update({f.name: list(getattr(law.gains, f.name))
                      for f in dataclasses.fields(law.gains)})
        if law.q_filter is not None:
            table["q_filter"] = {"cutoff": law.q_filter.cutoff, "order": law.q_filter.order}
        if law.input_limit is not None:
            table["input_limit"] = list(law.input_limit)
        laws.append(table)
    stop: dict[str, Any] = {"divergence_factor": cfg.stop.divergence_factor}
    if cfg.stop.tolerance is not None:
        stop["tolerance"] = cfg.stop.tolerance
    return {
        "name": cfg.name, "description": cfg.description, "iterations": cfg.iterations,
        "plant": plant, "trial": {"duration": cfg.trial.duration, "step": cfg.trial.step},
        "reference": reference, "laws": laws, "stop": stop,
        "output": {"store": cfg.output.store},
    }

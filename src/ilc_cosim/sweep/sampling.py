"""From a :class:`SweepSpec` to concrete points: base experiment, samples, seeds, hash.

Every point is a plain dict (JSON-serialisable, picklable) that holds everything needed
to run it alone: the full experiment table it runs (base + overrides + its values), the
nominal and simulated plant parameters, noise levels, start offsets and its own seed
``{"entropy": seed, "spawn_key": [1, index]}`` (``numpy.random.SeedSequence``). Samples
are drawn from ``SeedSequence(seed, spawn_key=(0,))``.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np

from ilc_cosim.config import (
    BUILTIN_EXPERIMENTS,
    ExperimentConfig,
    builtin_toml_text,
    parse_experiment,
)
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.learning import MODEL_BASED_KINDS
from ilc_cosim.sweep.spec import SweepSpec, VaryEntry

__all__ = ["SweepPlan", "build_plan", "draw_samples", "spec_hash", "FORMAT_VERSION"]

FORMAT_VERSION = 1
_SAMPLING_KEY = 0
_POINT_KEY = 1


@dataclass(frozen=True)
class SweepPlan:
    """A resolved sweep: the base experiment and every point.

    Attributes
    ----------
    spec : SweepSpec
    experiment : dict
        The base experiment table after overrides and law selection.
    source : str
        Where the base experiment came from (relative paths inside it resolve from here).
    config : ExperimentConfig
        The validated base experiment.
    points : tuple of dict
        One dict per point (see the module docstring), ``index`` 0..n-1.
    spec_hash : str
        SHA-256 of the base experiment and all points (hex).
    """

    spec: SweepSpec
    experiment: dict
    source: str
    config: ExperimentConfig
    points: tuple[dict, ...]
    spec_hash: str


def _merge(base: dict, override: Mapping[str, Any]) -> dict:
    out = copy.deepcopy(base)
    for k, v in override.items():
        if isinstance(v, Mapping) and isinstance(out.get(k), Mapping):
            out[k] = _merge(dict(out[k]), v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def _law_name(table: Mapping[str, Any]) -> str:
    return str(table.get("name", table.get("type", "")))


def _base_experiment(spec: SweepSpec) -> tuple[dict, str, ExperimentConfig]:
    if spec.base in BUILTIN_EXPERIMENTS:
        data = tomllib.loads(builtin_toml_text(spec.base))
        source = f"ilc_cosim/data/{BUILTIN_EXPERIMENTS[spec.base]}"
    else:
        source = spec.base
        try:
            data = tomllib.loads(Path(source).read_text(encoding="utf-8"))
        except OSError as exc:
            raise ConfigError(f"{spec.source}: base: cannot read {source}: {exc.strerror}"
                              ) from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{spec.source}: base: invalid TOML in {source}: {exc}") from None
    merged = _merge(data, spec.override)
    if spec.laws:
        tables = merged.get("laws", [])
        have = [_law_name(t) for t in tables if isinstance(t, Mapping)]
        unknown = [n for n in spec.laws if n not in have]
        if unknown:
            raise ConfigError(f"{spec.source}: laws: no law named {unknown[0]!r} in the base "
                              f"experiment (have: {', '.join(have)})")
        merged["laws"] = [t for t in tables if _law_name(t) in spec.laws]
    try:
        cfg = parse_experiment(merged, source)
    except ConfigError as exc:
        raise ConfigError(f"{spec.source}: base experiment with overrides: {exc}") from None
    return merged, source, cfg


# -- base values and checks -------------------------------------------------------------

def _builtin(cfg: ExperimentConfig):
    if cfg.plant.model is None:
        return None
    from ilc_cosim.model import load_builtin_model

    return load_builtin_model(cfg.plant.model)


def _base_value(v: VaryEntry, cfg: ExperimentConfig, model: Any) -> Any:
    """The base value an entry starts from (tuple for a law gain), checking the names."""
    w = v.where
    n = len(cfg.plant.outputs)
    if v.target == "law":
        law = next((x for x in cfg.laws if x.name == v.law), None)
        if law is None:
            raise ConfigError(f"{w}.law: no law named {v.law!r} (have: "
                              f"{', '.join(x.name for x in cfg.laws)})")
        if v.param == "forgetting":
            if v.joint is not None:
                raise ConfigError(f"{w}.joint: 'forgetting' is one number, not per joint")
            return (law.forgetting,)
        gain_names = [f.name for f in fields(law.gains)]
        if v.param not in gain_names:
            raise ConfigError(f"{w}.param: law {v.law!r} has no parameter {v.param!r} "
                              f"(have: {', '.join(gain_names + ['forgetting'])})")
        if v.joint is not None and v.joint > n:
            raise ConfigError(f"{w}.joint: expected 1..{n}, got {v.joint}")
        base = tuple(getattr(law.gains, v.param))
        return base * n if len(base) == 1 else base
    if v.target in ("plant", "mismatch"):
        if model is not None and v.param not in model.parameter_names:
            raise ConfigError(f"{w}.param: model {model.name!r} has no parameter {v.param!r} "
                              f"(have: {', '.join(model.parameter_names)})")
        if v.param in cfg.plant.parameters:
            return cfg.plant.parameters[v.param]
        if model is not None:
            return next(p.default for p in model.parameters if p.name == v.param)
        if v.is_relative:
            raise ConfigError(f"{w}: a relative spread of {v.param!r} needs its value in the "
                              f"base experiment's [plant.parameters]")
        return None
    if v.target == "noise":
        if v.param and v.param not in cfg.plant.output_order:
            raise ConfigError(f"{w}.param: no output {v.param!r} (have: "
                              f"{', '.join(cfg.plant.output_order)})")
        return 0.0
    if cfg.plant.align_start:
        raise ConfigError(f"{w}: start offsets need plant.align_start = false")
    if model is not None and v.param not in model.state_names:
        raise ConfigError(f"{w}.param: model {model.name!r} has no state {v.param!r} "
                          f"(have: {', '.join(model.state_names)})")
    if v.param in cfg.plant.start:
        return cfg.plant.start[v.param]
    if model is not None:
        return next(s.default for s in model.states if s.name == v.param)
    raise ConfigError(f"{w}: a start offset of {v.param!r} needs its start value in the base "
                      f"experiment's [plant.start]")


def _scalar_base(v: VaryEntry, base: Any) -> float:
    if isinstance(base, tuple):
        return base[v.joint - 1] if v.joint is not None else 1.0
    return float(base) if base is not None else 0.0


# -- samples ----------------------------------------------------------------------------

def draw_samples(spec: SweepSpec, bases: list[Any]) -> np.ndarray:
    """Recorded values of the random/lhs entries, shape ``(n_samples, n_stochastic)``.

    Values are absolute, except for a relative entry on all joints of a law gain, whose
    value is the factor applied to every joint.
    """
    from scipy.stats import norm, qmc

    stoch = [i for i, v in enumerate(spec.vary) if v.kind != "grid"]
    n = spec.n_samples
    out = np.empty((n, len(stoch)))
    if not stoch:
        return out
    root = np.random.SeedSequence(spec.seed, spawn_key=(_SAMPLING_KEY,))
    lhs_rng, rnd_rng = (np.random.default_rng(s) for s in root.spawn(2))
    lhs_cols = [j for j, i in enumerate(stoch) if spec.vary[i].kind == "lhs"]
    rnd_cols = [j for j, i in enumerate(stoch) if spec.vary[i].kind == "random"]
    u = np.empty_like(out)
    if lhs_cols:
        u[:, lhs_cols] = qmc.LatinHypercube(d=len(lhs_cols), seed=lhs_rng).random(n)
    if rnd_cols:
        u[:, rnd_cols] = rnd_rng.random((n, len(rnd_cols)))
    for j, i in enumerate(stoch):
        v = spec.vary[i]
        ref = _scalar_base(v, bases[i])
        col = u[:, j]
        if v.distribution == "uniform":
            if v.relative is not None:
                vals = ref * (1.0 + v.relative * (2.0 * col - 1.0))
            else:
                vals = v.low + col * (v.high - v.low)
        else:
            z = norm.ppf(np.clip(col, 1e-12, 1.0 - 1e-12))
            if v.relative is not None:
                vals = ref * (1.0 + v.relative * z)
            else:
                if v.mean is None and v.target == "law" and v.joint is None:
                    raise ConfigError(f"{v.where}.mean: a normal distribution over all joints "
                                      f"of a gain needs 'mean' (or 'joint', or 'relative')")
                mean = v.mean if v.mean is not None else (
                    ref if v.target in ("law", "plant", "mismatch") else 0.0)
                vals = mean + v.std * z
            vals = np.clip(vals, v.low if v.low is not None else -np.inf,
                           v.high if v.high is not None else np.inf)
        out[:, j] = vals
    return out


def _grid_values(v: VaryEntry, base: Any) -> list[float]:
    if v.values:
        return list(v.values)
    if v.relative_to_vector:
        return list(v.factors)
    return [f * _scalar_base(v, base) for f in v.factors]


# -- points -----------------------------------------------------------------------------

def _apply(point: dict, v: VaryEntry, base: Any, value: float, cfg: ExperimentConfig) -> None:
    exp = point["experiment"]
    if v.target == "law":
        table = next(t for t in exp["laws"] if _law_name(t) == v.law)
        if v.param == "forgetting":
            table["forgetting"] = value
            return
        gains = list(base)
        if v.relative_to_vector:
            gains = [g * value for g in gains]
        elif v.joint is None:
            gains = [value] * len(gains)
        else:
            gains[v.joint - 1] = value
        table[v.param] = gains
    elif v.target in ("plant", "mismatch"):
        exp.setdefault("plant", {}).setdefault("parameters", {})[v.param] = value
        point["plant_parameters"][v.param] = value
        if v.target == "plant":
            point["nominal_parameters"][v.param] = value
        else:  # model-based laws keep the nominal value in their own model
            nominal = point["nominal_parameters"].get(v.param)
            for table in exp.get("laws", []):
                if table.get("type") in MODEL_BASED_KINDS and nominal is not None:
                    table.setdefault("model_parameters", {}).setdefault(v.param, nominal)
    elif v.target == "noise":
        names = [v.param] if v.param else list(cfg.plant.output_order)
        for name in names:
            point["noise_std"][name] = max(value, 0.0)
    else:
        exp.setdefault("plant", {}).setdefault("start", {})[v.param] = float(base) + value
        point["start_offsets"][v.param] = value


def _parameters(cfg: ExperimentConfig, model: Any) -> dict[str, float]:
    params = {} if model is None else {p.name: p.default for p in model.parameters}
    params.update(cfg.plant.parameters)
    return params


def spec_hash(experiment: Mapping[str, Any], points: list[dict]) -> str:
    """SHA-256 (hex) of the base experiment and the points (canonical JSON)."""
    text = json.dumps({"format": FORMAT_VERSION, "experiment": experiment, "points": points},
                      sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def build_plan(spec: SweepSpec) -> SweepPlan:
    """Resolve ``spec`` into its base experiment and concrete points.

    Raises
    ------
    ConfigError
        If the base experiment, an override or a vary entry does not fit (unknown law,
        parameter, output or state), naming the sweep file and the key.
    """
    experiment, source, cfg = _base_experiment(spec)
    model = _builtin(cfg)
    bases = [_base_value(v, cfg, model) for v in spec.vary]
    samples = draw_samples(spec, bases)
    grid_idx = [i for i, v in enumerate(spec.vary) if v.kind == "grid"]
    stoch_idx = [i for i, v in enumerate(spec.vary) if v.kind != "grid"]
    grids = [_grid_values(spec.vary[i], bases[i]) for i in grid_idx]
    tolerance = spec.tolerance if spec.tolerance is not None else cfg.stop.tolerance
    nominal = _parameters(cfg, model)
    labels = spec.labels
    points: list[dict] = []
    for combo in itertools.product(*grids):
        for row in samples if stoch_idx else [np.empty(0)]:
            index = len(points)
            point = {
                "index": index,
                "sweep": spec.name,
                "source": source,
                "experiment": copy.deepcopy(experiment),
                "compiled": spec.compiled,
                "tolerance": tolerance,
                "values": {},
                "nominal_parameters": dict(nominal),
                "plant_parameters": dict(nominal),
                "noise_std": {},
                "start_offsets": {},
                "seed": {"entropy": spec.seed, "spawn_key": [_POINT_KEY, index]},
            }
            chosen = dict(zip(grid_idx, combo, strict=True))
            chosen.update({i: float(x) for i, x in zip(stoch_idx, row, strict=True)})
            for i in sorted(chosen):
                value = float(chosen[i])
                _apply(point, spec.vary[i], bases[i], value, cfg)
                point["values"][labels[i]] = value
            points.append(point)
    digest = spec_hash(experiment, points)
    for p in points:
        p["spec_hash"] = digest
    return SweepPlan(spec, experiment, source, cfg, tuple(points), digest)

"""Sweep specification: a TOML file mapped onto frozen dataclasses.

A sweep file names a base experiment, overrides some of its values and lists what varies::

    base = "paper"              # or a path to an experiment TOML, relative to this file
    name = "kp_payload"
    seed = 2024                 # top-level seed; every point's own seed derives from it
    tolerance = 0.05            # optional: for "iterations to tolerance" (default stop.tolerance)
    laws = ["pd", "self_learning"]   # optional subset of the base experiment's laws

    [override]                  # merged into the base experiment table by table
    iterations = 5
    trial = { duration = 1.0 }

    [[vary]]                    # a grid over a law gain of one joint
    kind = "grid"
    target = "law"
    law = "pd"
    param = "kp"
    joint = 1                   # 1-based; omitted: one value shared by all joints
    values = [300.0, 500.0]

    [[vary]]                    # Monte Carlo: +-10 % uniform spread of link mass 2
    kind = "random"             # or "lhs" (Latin hypercube)
    target = "mismatch"         # simulated plant only; "plant" changes the nominal too
    param = "m2"
    n = 8
    distribution = "uniform"
    relative = 0.1

Targets: ``law`` (a gain of a law, or ``forgetting``), ``plant`` (a plant parameter of
both the simulated and the nominal plant), ``mismatch`` (the simulated plant only: the
nominal record keeps the analysis plant's value), ``noise`` (std of Gaussian noise added
to an output as the master reads it; ``param`` omitted: every output), ``start`` (an
offset added to a state's start value).

Points: the Cartesian product of the grid entries, each combined with the same ``n``
random samples (all random and lhs entries share one ``n``): common random numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ilc_cosim.config import BUILTIN_EXPERIMENTS, check_keys, read_toml
from ilc_cosim.exceptions import ConfigError

__all__ = ["VaryEntry", "SweepSpec", "parse_sweep", "load_sweep", "KINDS", "TARGETS"]

KINDS = ("grid", "random", "lhs")
TARGETS = ("law", "plant", "mismatch", "noise", "start")
DISTRIBUTIONS = ("uniform", "normal")
_MAX_POINTS = 1_000_000
_TOP_KEYS = {"base", "name", "description", "seed", "tolerance", "laws", "compiled",
             "override", "vary"}
_VARY_KEYS = {"kind", "target", "law", "param", "joint", "values", "factors", "n",
              "distribution", "low", "high", "mean", "std", "relative", "label"}


def _finite(v: float, where: str) -> None:
    if not math.isfinite(v):
        raise ConfigError(f"{where}: expected a finite number, got {v!r}")


@dataclass(frozen=True)
class VaryEntry:
    """One quantity a sweep varies.

    Parameters
    ----------
    kind : {"grid", "random", "lhs"}
        Listed values, independent random samples, or a Latin-hypercube design.
    target : {"law", "plant", "mismatch", "noise", "start"}
        What the value changes (see the module docstring).
    param : str
        Gain name (``kp``, ``a_p``, ... or ``forgetting``), plant parameter (``m_pl``,
        ``m2``, ``I3``, ...), output name (noise; ``""`` for every output) or state name
        (start).
    law : str or None
        Law name, for ``target = "law"``.
    joint : int or None
        1-based joint (signal) of a per-joint gain; ``None``: one value for all joints.
    values : tuple of float
        Grid values (absolute: gain, parameter, noise std, start offset).
    factors : tuple of float
        Grid values relative to the base value (value = factor x base).
    n : int or None
        Number of samples (random, lhs).
    distribution : {"uniform", "normal"}
        Sample distribution.
    low, high : float or None
        Bounds of a uniform distribution; clipping bounds of a normal one.
    mean, std : float or None
        Mean and standard deviation of a normal distribution (absolute).
    relative : float or None
        Spread relative to the base value instead of absolute bounds: uniform in
        ``base (1 +- relative)``, normal ``base (1 + relative z)``.
    label : str
        Column name in the results (default e.g. ``pd.kp[1]``, ``mismatch.m2``).
    """

    kind: str
    target: str
    param: str = ""
    law: str | None = None
    joint: int | None = None
    values: tuple[float, ...] = ()
    factors: tuple[float, ...] = ()
    n: int | None = None
    distribution: str = "uniform"
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    relative: float | None = None
    label: str = ""
    where: str = field(default="vary", compare=False, repr=False)

    def __post_init__(self) -> None:
        w = self.where
        if self.kind not in KINDS:
            raise ConfigError(f"{w}.kind: expected one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.target not in TARGETS:
            raise ConfigError(
                f"{w}.target: expected one of {', '.join(TARGETS)}, got {self.target!r}"
            )
        if self.target == "law" and not self.law:
            raise ConfigError(f"{w}.law: target 'law' needs the name of a law")
        if self.target != "law" and self.law is not None:
            raise ConfigError(f"{w}.law: only allowed with target = 'law'")
        if self.target != "noise" and not self.param:
            raise ConfigError(f"{w}.param: missing (what the entry varies)")
        if self.joint is not None and (self.target != "law" or self.joint < 1):
            raise ConfigError(f"{w}.joint: expected a 1-based joint of a law gain, "
                              f"got {self.joint!r}")
        relative_ok = self.target in ("law", "plant", "mismatch")
        if (self.factors or self.relative is not None) and not relative_ok:
            raise ConfigError(f"{w}: relative values (factors, relative) need target law, "
                              f"plant or mismatch, got {self.target!r}")
        for name in ("values", "factors"):
            for v in getattr(self, name):
                _finite(v, f"{w}.{name}")
        if self.kind == "grid":
            self._check_grid()
        else:
            self._check_samples()

    def _check_grid(self) -> None:
        w = self.where
        if bool(self.values) == bool(self.factors):
            raise ConfigError(f"{w}: a grid needs exactly one of 'values' or 'factors'")
        extra = [k for k in ("n", "low", "high", "mean", "std", "relative")
                 if getattr(self, k) is not None]
        if extra:
            raise ConfigError(f"{w}.{extra[0]}: not allowed for kind = 'grid'")

    def _check_samples(self) -> None:
        w = self.where
        if self.values or self.factors:
            raise ConfigError(f"{w}: 'values'/'factors' are for kind = 'grid'")
        if self.n is None or not 1 <= self.n <= _MAX_POINTS:
            raise ConfigError(f"{w}.n: expected an integer in 1..{_MAX_POINTS}, got {self.n!r}")
        if self.distribution not in DISTRIBUTIONS:
            raise ConfigError(f"{w}.distribution: expected one of {', '.join(DISTRIBUTIONS)}, "
                              f"got {self.distribution!r}")
        for k in ("low", "high", "mean", "std", "relative"):
            v = getattr(self, k)
            if v is not None:
                _finite(v, f"{w}.{k}")
        if self.relative is not None:
            if self.relative < 0:
                raise ConfigError(f"{w}.relative: expected a number >= 0, got {self.relative}")
            if self.mean is not None or self.std is not None or (
                self.distribution == "uniform" and (self.low, self.high) != (None, None)
            ):
                raise ConfigError(f"{w}: give either 'relative' or absolute bounds/spread")
        elif self.distribution == "uniform":
            if self.low is None or self.high is None or not self.low <= self.high:
                raise ConfigError(f"{w}: a uniform distribution needs low <= high "
                                  f"(or 'relative'), got low={self.low}, high={self.high}")
        else:
            if self.std is None or self.std < 0:
                raise ConfigError(f"{w}.std: a normal distribution needs std >= 0 "
                                  f"(or 'relative'), got {self.std!r}")
        if self.distribution == "uniform" and self.mean is not None:
            raise ConfigError(f"{w}.mean: not allowed for a uniform distribution")
        if self.distribution == "uniform" and self.std is not None:
            raise ConfigError(f"{w}.std: not allowed for a uniform distribution")
        if (self.low is not None and self.high is not None) and self.low > self.high:
            raise ConfigError(f"{w}: low > high ({self.low} > {self.high})")

    @property
    def is_relative(self) -> bool:
        """Whether values are relative to the base value (factors or relative spread)."""
        return bool(self.factors) or self.relative is not None

    @property
    def relative_to_vector(self) -> bool:
        """A relative entry on all joints of a law gain: its recorded value is the factor."""
        return self.target == "law" and self.joint is None and self.is_relative

    @property
    def default_label(self) -> str:
        """``pd.kp[1]``, ``plant.m_pl``, ``mismatch.m2``, ``noise.q1``, ``start.q1``."""
        if self.target == "law":
            if self.joint is None and self.relative_to_vector:
                return f"{self.law}.{self.param}_factor"
            joint = f"[{self.joint}]" if self.joint is not None else ""
            return f"{self.law}.{self.param}{joint}"
        return f"{self.target}.{self.param or 'all'}"


@dataclass(frozen=True)
class SweepSpec:
    """A parsed sweep file.

    Parameters
    ----------
    base : str
        A built-in experiment name (``"paper"``, ``"paper-literal"``) or an absolute path
        to the base experiment TOML.
    name : str
        Sweep name.
    seed : int
        Top-level seed (``numpy.random.SeedSequence`` entropy).
    vary : tuple of VaryEntry
    override : Mapping
        Tables merged into the base experiment (``iterations``, ``trial``, ``stop``,
        ``plant``, ...).
    laws : tuple of str
        Laws of the base experiment to run (empty: all).
    tolerance : float or None
        Tolerance (tracked-signal units) for "iterations to tolerance"; default the
        experiment's ``stop.tolerance``.
    compiled : bool
        Compile the laws and the trial loop to C (as :func:`run_experiment`).
    description : str
    source : str
        File the spec came from (for messages).
    """

    base: str
    name: str = "sweep"
    seed: int = 0
    vary: tuple[VaryEntry, ...] = ()
    override: Mapping[str, Any] = field(default_factory=dict)
    laws: tuple[str, ...] = ()
    tolerance: float | None = None
    compiled: bool = True
    description: str = ""
    source: str = "<python>"

    def __post_init__(self) -> None:
        s = self.source
        if not self.name or not all(c.isalnum() or c in "-_" for c in self.name):
            raise ConfigError(f"{s}: name: expected letters, digits, - or _, got {self.name!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise ConfigError(f"{s}: seed: expected an integer >= 0, got {self.seed!r}")
        if self.tolerance is not None and not (
            math.isfinite(self.tolerance) and self.tolerance > 0
        ):
            raise ConfigError(f"{s}: tolerance: expected a number > 0, got {self.tolerance!r}")
        labels = [v.label or v.default_label for v in self.vary]
        dup = sorted({x for x in labels if labels.count(x) > 1})
        if dup:
            raise ConfigError(f"{s}: vary: label {dup[0]!r} used twice (set 'label')")
        ns = {v.n for v in self.vary if v.kind != "grid"}
        if len(ns) > 1:
            raise ConfigError(f"{s}: vary.n: every random/lhs entry must have the same n "
                              f"(samples are drawn jointly), got {sorted(ns)}")
        total = self.n_samples
        for v in self.vary:
            if v.kind == "grid":
                total *= len(v.values or v.factors)
        if total > _MAX_POINTS:
            raise ConfigError(f"{s}: the sweep has {total} points, over the limit {_MAX_POINTS}")

    @property
    def labels(self) -> tuple[str, ...]:
        """Result column of every entry, in order."""
        return tuple(v.label or v.default_label for v in self.vary)

    @property
    def n_samples(self) -> int:
        """Random samples per grid combination (1 without random entries)."""
        return next((v.n for v in self.vary if v.kind != "grid" and v.n), 1)


# -- TOML -------------------------------------------------------------------------------

def _get(table: Mapping[str, Any], key: str, kind: type | tuple, what: str, where: str,
         default: Any = None) -> Any:
    if key not in table:
        return default
    v = table[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if float in kinds and isinstance(v, int) and not isinstance(v, bool):
        return float(v)
    if isinstance(v, bool) and bool not in kinds:
        raise ConfigError(f"{where}.{key}: expected {what}, got {v!r}")
    if not isinstance(v, kinds):
        raise ConfigError(f"{where}.{key}: expected {what}, got {v!r}")
    return v


def _floats(table: Mapping[str, Any], key: str, where: str) -> tuple[float, ...]:
    if key not in table:
        return ()
    v = table[key]
    if (not isinstance(v, list) or not v
            or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v)):
        raise ConfigError(f"{where}.{key}: expected a non-empty list of numbers, got {v!r}")
    if len(v) > _MAX_POINTS:
        raise ConfigError(f"{where}.{key}: more than {_MAX_POINTS} values")
    return tuple(float(x) for x in v)


def _parse_vary(t: Any, where: str) -> VaryEntry:
    check_keys(t, _VARY_KEYS, where)
    number = "a number"
    return VaryEntry(
        kind=_get(t, "kind", str, "a string", where, ""),
        target=_get(t, "target", str, "a string", where, ""),
        param=_get(t, "param", str, "a string", where, ""),
        law=_get(t, "law", str, "a string", where),
        joint=_get(t, "joint", int, "an integer", where),
        values=_floats(t, "values", where),
        factors=_floats(t, "factors", where),
        n=_get(t, "n", int, "an integer", where),
        distribution=_get(t, "distribution", str, "a string", where, "uniform"),
        low=_get(t, "low", float, number, where),
        high=_get(t, "high", float, number, where),
        mean=_get(t, "mean", float, number, where),
        std=_get(t, "std", float, number, where),
        relative=_get(t, "relative", float, number, where),
        label=_get(t, "label", str, "a string", where, ""),
        where=where,
    )


def parse_sweep(data: Mapping[str, Any], source: str = "<dict>") -> SweepSpec:
    """Build a :class:`SweepSpec` from a parsed TOML document.

    A relative ``base`` path is resolved against the directory of ``source``. The base
    experiment itself is checked when the points are built (:func:`build_points`).

    Raises
    ------
    ConfigError
        For unknown keys, wrong types or inconsistent values, naming ``source`` and key.
    """
    check_keys(data, _TOP_KEYS, source)
    base = _get(data, "base", str, "a string ('paper' or a path)", source)
    if base is None:
        raise ConfigError(f"{source}: base: missing (an experiment TOML path or 'paper')")
    if base not in BUILTIN_EXPERIMENTS and not Path(base).is_absolute():
        root = Path(source).parent if source not in ("<dict>", "<python>") else Path.cwd()
        base = str((root / base).resolve())
    vary = data.get("vary", [])
    if not isinstance(vary, list):
        raise ConfigError(f"{source}: vary: expected an array of tables [[vary]]")
    override = data.get("override", {})
    check_keys(override, {"name", "description", "iterations", "plant", "trial", "stop",
                           "reference"}, f"{source}: override")
    laws = data.get("laws", [])
    if not isinstance(laws, list) or not all(isinstance(x, str) for x in laws):
        raise ConfigError(f"{source}: laws: expected a list of law names, got {laws!r}")
    default_name = Path(source).stem if source not in ("<dict>", "<python>") else "sweep"
    try:
        return SweepSpec(
            base=base,
            name=_get(data, "name", str, "a string", source, default_name),
            description=_get(data, "description", str, "a string", source, ""),
            seed=_get(data, "seed", int, "an integer", source, 0),
            tolerance=_get(data, "tolerance", float, "a number", source),
            compiled=_get(data, "compiled", bool, "true or false", source, True),
            laws=tuple(laws),
            override=dict(override),
            vary=tuple(_parse_vary(t, f"{source}: vary[{i}]") for i, t in enumerate(vary)),
            source=source,
        )
    except ConfigError as exc:
        msg = str(exc)
        raise ConfigError(msg if msg.startswith(source) else f"{source}: {msg}") from None


def load_sweep(path: str | Path) -> SweepSpec:
    """Read a sweep TOML file.

    Raises
    ------
    ConfigError
        If the file cannot be read, is not valid TOML, or its content is invalid.
    """
    data = read_toml(path, "sweep")
    return parse_sweep(data, str(path))

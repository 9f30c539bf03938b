"""Sweep results on disk: one small JSON per point and an index, written atomically.

An output directory holds:

* ``sweep.json`` — the sweep (name, seed, labels, base experiment after overrides, the
  number of points, the spec hash);
* ``index.json`` — ``{"spec_hash", "n_points", "done": [indices]}``;
* ``points/<index>.json`` — one per finished point (see :func:`~ilc_cosim.sweep.point.run_point`);
* ``summary.csv`` and figures (:mod:`ilc_cosim.sweep.summary`).

A point file is the record of truth: a point counts as done when its file exists, parses
and carries the sweep's spec hash, so deleting point files and rerunning recomputes
exactly those points. A directory of a different sweep (other hash) is refused.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from ilc_cosim.atomic import atomic_write_text
from ilc_cosim.exceptions import ConfigError
from ilc_cosim.sweep.sampling import FORMAT_VERSION, SweepPlan

__all__ = ["SweepStore", "load_points", "dumps"]


def _clean(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return x


def dumps(data: Any) -> str:
    """Strict JSON (non-finite floats become ``null``), indented, newline-terminated."""
    return json.dumps(_clean(data), indent=1, sort_keys=True, allow_nan=False) + "\n"


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None


def load_points(out_dir: str | Path) -> list[dict]:
    """Every readable point file of ``out_dir``, sorted by index."""
    points = []
    for path in Path(out_dir, "points").glob("*.json"):
        rec = _read_json(path)
        if isinstance(rec, dict) and isinstance(rec.get("index"), int):
            points.append(rec)
    return sorted(points, key=lambda r: r["index"])


class SweepStore:
    """The output directory of one sweep.

    Parameters
    ----------
    out_dir : str or Path
    plan : SweepPlan

    Raises
    ------
    ConfigError
        If ``out_dir`` holds another sweep (different spec hash) or unrelated files.
    """

    def __init__(self, out_dir: str | Path, plan: SweepPlan) -> None:
        self.out_dir = Path(out_dir)
        self.plan = plan
        self.points_dir = self.out_dir / "points"
        self._check_dir()
        self._done = self._scan()
        atomic_write_text(self.out_dir / "sweep.json", dumps(self._sweep_json()))
        self._write_index()

    def _check_dir(self) -> None:
        index = self.out_dir / "index.json"
        if index.exists():
            data = _read_json(index)
            if not isinstance(data, dict) or "spec_hash" not in data:
                raise ConfigError(f"{index}: not a sweep index; use another output directory")
            if data["spec_hash"] != self.plan.spec_hash:
                raise ConfigError(
                    f"{self.out_dir}: holds a different sweep (spec hash "
                    f"{str(data['spec_hash'])[:12]}, this spec {self.plan.spec_hash[:12]}); "
                    f"use another output directory or delete it"
                )
        elif self.out_dir.exists() and any(self.out_dir.iterdir()):
            raise ConfigError(f"{self.out_dir}: exists, is not empty and holds no sweep "
                              f"index.json; use another output directory")
        self.points_dir.mkdir(parents=True, exist_ok=True)

    def _scan(self) -> set[int]:
        n = len(self.plan.points)
        return {
            rec["index"] for rec in load_points(self.out_dir)
            if rec.get("spec_hash") == self.plan.spec_hash and 0 <= rec["index"] < n
        }

    def _sweep_json(self) -> dict:
        spec = self.plan.spec
        return {
            "format": FORMAT_VERSION,
            "name": spec.name,
            "description": spec.description,
            "source": spec.source,
            "seed": spec.seed,
            "labels": list(spec.labels),
            "laws": [law.name for law in self.plan.config.laws],
            "tolerance": self.plan.points[0]["tolerance"] if self.plan.points else None,
            "n_points": len(self.plan.points),
            "spec_hash": self.plan.spec_hash,
            "base_source": self.plan.source,
            "experiment": self.plan.experiment,
        }

    def _write_index(self) -> None:
        atomic_write_text(self.out_dir / "index.json", dumps({
            "format": FORMAT_VERSION,
            "spec_hash": self.plan.spec_hash,
            "n_points": len(self.plan.points),
            "done": sorted(self._done),
        }))

    @property
    def done(self) -> frozenset[int]:
        """Indices of the points already on disk."""
        return frozenset(self._done)

    def point_path(self, index: int) -> Path:
        """``points/<index>.json``."""
        return self.points_dir / f"{index}.json"

    def write_point(self, record: dict) -> Path:
        """Write one point's result atomically and add it to the index."""
        path = self.point_path(record["index"])
        atomic_write_text(path, dumps(record))
        self._done.add(record["index"])
        self._write_index()
        return path

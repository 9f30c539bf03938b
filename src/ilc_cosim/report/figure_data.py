"""What the figures of a run read, gathered once: the trials shown, colours, units, limits.

Nothing is computed: the trials are read from ``run.h5`` (only those drawn), the curves
from ``metrics.csv`` / ``inputs.csv``, the units and limits from ``run.json``.
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from ilc_cosim.master.trial import TrialResult
from ilc_cosim.report.style import law_colors, unit_of
from ilc_cosim.results.run_data import RunData

__all__ = ["FigureData", "SHOWN_ITERATIONS"]

#: the trials whose signals are drawn (those the store kept), besides the last one
SHOWN_ITERATIONS = (1, 5, 10)


class FigureData:
    """The parts of ``run`` that the figures draw, each read once."""

    def __init__(self, run: RunData) -> None:
        self.run = run
        names = run.info["signals"]
        self.tracked: list[str] = list(names["tracked"])
        self.monitor: list[str] = list(names["monitor"])
        self.outputs: list[str] = list(names["output_names"])
        self.inputs: list[str] = list(names["inputs"])
        self.references: list[str] = list(names["reference_names"])
        self.laws: list[str] = run.law_names
        self.colors = law_colors(self.laws)
        self._trials: dict[tuple[str, int], TrialResult] = {}

    def unit(self, name: str) -> str | None:
        """Unit of signal ``name`` (run.json ``plant.units``)."""
        return unit_of(self.run.info, name)

    def n_trials(self, law: str) -> int:
        """Trials of ``law`` in the metric table."""
        return len(self.run.curve(law, self.tracked[0]))

    @cached_property
    def _kept(self) -> dict[str, list[int]]:
        return {law: self.run.kept_iterations(law) for law in self.laws}

    def shown(self, law: str, wanted: tuple[int, ...] | None = None) -> list[int]:
        """Trials of ``law`` drawn over time: 1, 5, 10 and the last (of those kept)."""
        kept = self._kept[law]
        wanted = (*SHOWN_ITERATIONS, self.n_trials(law)) if wanted is None else wanted
        return sorted({i for i in wanted if i in kept} or set(kept[-1:]))

    def first_last(self, law: str) -> list[int]:
        """The first and the last trial of ``law`` whose signals are kept."""
        kept = self._kept[law]
        return sorted({kept[0], kept[-1]}) if kept else []

    def trial(self, law: str, iteration: int) -> TrialResult:
        """The signals of one trial (read on first use)."""
        key = (law, iteration)
        if key not in self._trials:
            self._trials[key] = self.run.trial(law, iteration)
        return self._trials[key]

    def reference(self, name: str) -> np.ndarray:
        """The desired values of ``name`` over time."""
        return self.run.r[:, self.references.index(name)]

    def output(self, law: str, iteration: int, name: str) -> np.ndarray:
        """Output ``name`` of one trial over time."""
        return self.trial(law, iteration).y[:, self.outputs.index(name)]

    def input_limits(self) -> list[float] | None:
        """``|u_i| <= limit_i`` per input (run.json ``config.plant.input_limits``), or None."""
        lim = self.run.info["config"]["plant"].get("input_limits")
        if lim is None:
            return None
        lim = [float(v) for v in (lim if isinstance(lim, list) else [lim])]
        return lim * len(self.inputs) if len(lim) == 1 else lim

    def input_rows(self, law: str, name: str) -> list[dict]:
        """Rows of inputs.csv of ``law`` and input ``name``, by trial."""
        return sorted((m for m in self.run.inputs if m["law"] == law and m["input"] == name),
                      key=lambda m: m["iteration"])

    def warned(self, category: str) -> set[str]:
        """Laws named by a warning of ``category`` in run.json ``warnings``."""
        import re

        laws = set()
        for w in self.run.info.get("warnings", []):
            if w.startswith(category + ":"):
                m = re.search(r"law '([^']+)'", w)
                if m:
                    laws.add(m.group(1))
        return laws

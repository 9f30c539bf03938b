"""Reports of a run or sweep directory: one content model (:mod:`.document`), rendered to
a self-contained HTML page and to a typeset PDF; figures as matplotlib Figure objects.

Modules by job: ``content`` / ``summary`` / ``tables`` / ``equations`` (what a run report
says), ``figures`` / ``run_figures`` / ``curve_figures`` / ``analysis_figures`` (its
figures, with ``style`` and ``figure_data``), ``sweep_section`` / ``sweep_figures`` (the
sweep report), ``html_render`` / ``pdf_render`` / ``writer`` (output), ``inspect_figures``
(the figures of ``compare`` and ``plot``).
"""

from ilc_cosim.report.figures import FIGURE_TITLES, build_figures, paper_figures
from ilc_cosim.report.inspect_figures import comparison_figure, signal_figure
from ilc_cosim.report.writer import write_report, write_sweep_report

__all__ = ["FIGURE_TITLES", "build_figures", "comparison_figure", "paper_figures",
           "signal_figure", "write_report", "write_sweep_report"]

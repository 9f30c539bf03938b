"""Reports of a run directory: figures, a self-contained HTML page and a PDF."""

from ilc_cosim.report.figures import FIGURE_TITLES, paper_figures
from ilc_cosim.report.inspect_figures import comparison_figure, signal_figure
from ilc_cosim.report.writer import write_report, write_sweep_report

__all__ = ["FIGURE_TITLES", "comparison_figure", "paper_figures", "signal_figure",
           "write_report", "write_sweep_report"]

"""Reports of a run directory: figures, a self-contained HTML page and a PDF."""

from ilc_cosim.report.figures import FIGURE_TITLES, paper_figures
from ilc_cosim.report.writer import write_report, write_sweep_report

__all__ = ["FIGURE_TITLES", "paper_figures", "write_report", "write_sweep_report"]

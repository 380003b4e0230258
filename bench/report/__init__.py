"""Comparison reports (HTML, Markdown, CSV, LaTeX, PNG/SVG) and the OMPL / Planner Arena export."""

from bench.report.build import build_report
from bench.report.data import Results, load_results
from bench.report.ompl_log import export_ompl, ompl_logs

__all__ = ["Results", "build_report", "export_ompl", "load_results", "ompl_logs"]

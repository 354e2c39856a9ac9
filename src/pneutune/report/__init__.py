"""Plots and the HTML report of a reproduction."""

from pneutune.report.html import write_index, write_metrics, write_traces

__all__ = ["write_index", "write_metrics", "write_traces"]

"""Figures and the HTML report of a solved study."""

from trajopt.report.writer import write_report

__all__ = ["write_report"]

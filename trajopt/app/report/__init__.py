"""Figures and the HTML reports: one page per run, combined indexes and the reproductions index.

* :func:`write_report` — a solved study to a run folder (``trajopt run``);
* :func:`rebuild` and :func:`combine` — ``trajopt report DIR...`` from the saved files;
* :func:`run_reproductions` — ``trajopt report --reproductions``.
"""

from trajopt.app.report.index import combine, rebuild
from trajopt.app.report.reproductions import run_reproductions
from trajopt.app.report.writer import write_report

__all__ = ["write_report", "rebuild", "combine", "run_reproductions"]

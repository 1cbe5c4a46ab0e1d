"""The result report: a self-contained HTML page with the NavLab result plots, a summary table
(innovation statistics, errors vs truth/reference with σ) and ``summary.json``.
See ``docs/report_and_export.md``."""

from navlab.report.build import ReportFiles, make_report, report_outputs, sensor_truth
from navlab.report.errors import NavErrors, reference_errors, truth_at, truth_errors, wrap_angle
from navlab.report.summary import error_stats, innovation_stats, summarize

__all__ = [
    "NavErrors",
    "ReportFiles",
    "error_stats",
    "innovation_stats",
    "make_report",
    "reference_errors",
    "report_outputs",
    "sensor_truth",
    "summarize",
    "truth_at",
    "truth_errors",
    "wrap_angle",
]

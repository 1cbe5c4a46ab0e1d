"""The result report: a self-contained HTML page with the NavLab result plots, a summary table
(innovation statistics, errors vs truth/reference with σ) and ``summary.json``; the short text
summary printed after ``navlab process`` (:mod:`navlab.report.text`).
See ``docs/report_and_export.md``.

The names below are imported on first use, so the text summary does not pull in matplotlib.
"""

import importlib

_LAZY = {
    "ReportFiles": "build", "make_report": "build", "report_outputs": "build",
    "sensor_truth": "build",
    "NavErrors": "errors", "reference_errors": "errors", "truth_at": "errors",
    "truth_errors": "errors", "wrap_angle": "errors",
    "error_stats": "summary", "innovation_stats": "summary", "summarize": "summary",
    "print_summary": "text", "error_summary": "text",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(f"navlab.report.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'navlab.report' has no attribute {name!r}")

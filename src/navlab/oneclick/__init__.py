"""``navlab oneclick CONFIG``: import → preproc → process → export → report with a green/red
verdict (thesis Paper IV §4.1–4.2, NavLab's "One-click" mode); docs/oneclick.md.

- :mod:`navlab.oneclick.config` — the YAML schema (:func:`load_oneclick`, :func:`parse_oneclick`);
- :mod:`navlab.oneclick.importing`, :mod:`navlab.oneclick.preprocess` — the first two steps;
- :mod:`navlab.oneclick.verdict` — :func:`compute_verdict` from innovation statistics,
  smoother consistency and the warnings;
- :mod:`navlab.oneclick.pipeline` — :func:`run_oneclick` / :func:`run_oneclick_file`.
"""

from navlab.oneclick.config import (
    OneClickConfig,
    OneClickConfigError,
    VerdictConfig,
    load_oneclick,
    parse_oneclick,
)
from navlab.oneclick.notes import Note, OneClickError
from navlab.oneclick.pipeline import OneClickRun, run_oneclick, run_oneclick_file
from navlab.oneclick.verdict import Criterion, Verdict, compute_verdict, smoother_differences

__all__ = [
    "Criterion",
    "Note",
    "OneClickConfig",
    "OneClickConfigError",
    "OneClickError",
    "OneClickRun",
    "Verdict",
    "VerdictConfig",
    "compute_verdict",
    "load_oneclick",
    "parse_oneclick",
    "run_oneclick",
    "run_oneclick_file",
    "smoother_differences",
]

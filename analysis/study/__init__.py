"""The report of a user study (``lvca study report DIR``, docs/study.md "Report").

A study folder holds ``study.json`` (the manifest ``lvca study`` writes), a run folder per
trial under ``trials/`` and the answers under ``questionnaires/``. The report reads only
those, in the order the modules depend on each other:

* :mod:`analysis.study.metrics`: the manifest, and each participant's metrics of its own robot
  in each analysed trial (from the run folder and the answers);
* :mod:`analysis.study.stats`: per-condition description (mean, median, t interval) and the
  repeated-measures tests (Friedman, pairwise Wilcoxon with Holm, the order effect);
* :mod:`analysis.study.figures`: the box plots;
* :mod:`analysis.study.report`: ``results.csv`` and ``report.md`` (:func:`write_report`).
"""
from __future__ import annotations

__all__ = ["write_report"]


def write_report(study_dir):
    """``DIR/results.csv``, ``DIR/report.md`` and its figures; see :func:`analysis.study.report.write_report`."""
    from .report import write_report as write

    return write(study_dir)

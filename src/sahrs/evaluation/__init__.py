"""Evaluation against the paper's requirements, reports, comparisons, Monte Carlo.

* :func:`evaluate` -> :class:`EvaluationResult`: per-segment errors, the minute after
  each hard segment, consistency, and the requirement table (paper §6 and our targets).
* :mod:`sahrs.evaluation.report`: the self-contained HTML report (list of sections).
* :mod:`sahrs.evaluation.compare`: sahrs against imufusion, vqf, ahrs Madgwick/Mahony.
* :mod:`sahrs.evaluation.campaign`: Monte Carlo over seeds (process pool or Dask).
* :mod:`sahrs.evaluation.demo`: the ``sahrs demo`` pipeline.

See ``docs/evaluation.md``.
"""

from sahrs.evaluation.evaluate import (
    AxisStats,
    Check,
    ErrorSeries,
    EvaluationResult,
    Recovery,
    SegmentStats,
    evaluate,
    reference_attitude,
)
from sahrs.evaluation.requirements import PAPER, REQUIREMENTS, TARGETS, Requirement
from sahrs.evaluation.segments import SegmentRule, classify_segments

__all__ = [
    "evaluate",
    "EvaluationResult",
    "SegmentStats",
    "AxisStats",
    "Recovery",
    "Check",
    "ErrorSeries",
    "reference_attitude",
    "Requirement",
    "PAPER",
    "TARGETS",
    "REQUIREMENTS",
    "SegmentRule",
    "classify_segments",
]

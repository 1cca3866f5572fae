"""Metrics and evaluations.

* :mod:`reclaim.eval.gaps`: gap detection against annotated clouds (matching by centre
  distance, detection rate, precision, point and volume errors: the thesis' tables 5.9/5.10).
"""

from __future__ import annotations

from .gaps import AnnotatedCloud, GapEvaluation, evaluate_detections, evaluate_gaps, match_centers

__all__ = ["AnnotatedCloud", "GapEvaluation", "evaluate_detections", "evaluate_gaps", "match_centers"]

"""Evaluation: controllers on common trials, the statistics of their differences, the report.

=================  ===========================================================================
``comparison``     every controller driven on the same seeded trials (common random numbers)
``statistics``     Student-t and Wilson intervals, win fractions, the oracle-gain share
``report``         ``EvaluationReport`` and friends (typed, with ``to_dict()``); ``evaluate``
``ceilings``       figure 3(b)'s ceilings: every action on each trial, in hindsight or knowing
                   only part of the trial
=================  ===========================================================================
"""

from .comparison import Comparison, compare, evaluation_scenarios, make_controllers
from .report import METRICS, EvaluationReport, evaluate, summarize
from .statistics import fraction_better, mean_interval, wilson_interval

__all__ = ["METRICS", "Comparison", "EvaluationReport", "compare", "evaluate",
           "evaluation_scenarios", "fraction_better", "make_controllers", "mean_interval",
           "summarize", "wilson_interval"]

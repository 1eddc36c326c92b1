# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The closed loop and everything measured on it, one module each.

- :mod:`.disturbance`: ``w_k`` models (zero, uniform in W, random vertex of W,
  and the hostile adversarial, blocking, slack, lookahead), seeded by ``(seed, k)``
  so that offline and networked runs see the same disturbances;
- :mod:`.plant`: the plant of eq. sys;
- :mod:`.loop`: :func:`simulate`, Algorithm 1 (or the periodic baseline) in closed loop;
- :mod:`.checks`: :func:`verify_run`, the independent check of a run from the
  stored tubes and the scenario alone (:func:`verify_switched_run`: segment by
  segment, for a run with task switches);
- :mod:`.metrics`: figures of a run shared by the offline tables and the bag
  report (per-task figures of IMPLEMENTATION-NOTES section 10, the lower
  bound of section 7);
- :mod:`.tables`: the per-task table and the paper's transmission table;
- :mod:`.campaign`: many runs (seeds x formulas x disturbance models) on every
  core or on Dask, each checked, summarised (``ncs-ltl campaign``).
"""

from .checks import (
    RunCheck, SegmentCheck, SwitchedRunCheck, _continuation, _letters_expected, _tube_sequence, plan_word, run_trace,
    verify_run, verify_switched_run,
)
from .disturbance import DISTURBANCES, Disturbance, make_disturbance
from .loop import SimResult, lasso_of, simulate
from .metrics import (
    LapFigures, StayFigures, TaskSummary, fit_by_step, lap_ends, lap_figures, max_silent_steps, region_labels,
    stay_figures, stay_limit, stay_limit_of, summarize, summarize_laps, summarize_stays, task_figures, trace_steps,
    transmission_lower_bound,
)
from .plant import Plant
from .tables import (
    PAPER_FORMULAS, PAPER_PERIODIC, PAPER_PHI1_FIRST_40, PAPER_TRANSMISSIONS, PAPER_WINDOW, TableRow, format_table,
    describe_task, format_task_table, format_window_table, resolve_formula, transmission_table,
)

__all__ = [
    "DISTURBANCES", "Disturbance", "LapFigures", "PAPER_FORMULAS", "PAPER_PERIODIC", "PAPER_PHI1_FIRST_40",
    "PAPER_TRANSMISSIONS", "PAPER_WINDOW", "Plant", "RunCheck", "SegmentCheck", "SimResult", "StayFigures",
    "SwitchedRunCheck", "TableRow", "TaskSummary",
    "describe_task", "fit_by_step", "format_table", "format_task_table", "format_window_table", "lap_ends",
    "lap_figures", "lasso_of", "make_disturbance", "max_silent_steps", "plan_word", "region_labels",
    "resolve_formula", "run_trace", "simulate", "stay_figures", "stay_limit", "stay_limit_of", "summarize",
    "summarize_laps", "summarize_stays", "task_figures", "trace_steps",
    "transmission_lower_bound", "transmission_table", "verify_run", "verify_switched_run", "_continuation",
    "_letters_expected", "_tube_sequence",
]

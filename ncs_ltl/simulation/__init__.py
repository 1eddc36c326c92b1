"""The closed loop and everything measured on it, one module each.

- :mod:`.disturbance`: ``w_k`` models (zero, uniform in W, random vertex of W,
  adversarial), seeded by ``(seed, k)`` so that offline and networked runs see
  the same disturbances;
- :mod:`.plant`: the plant of eq. sys;
- :mod:`.loop`: :func:`simulate`, Algorithm 1 (or the periodic baseline) in closed loop;
- :mod:`.checks`: :func:`verify_run`, the independent check of a run from the
  stored tubes and the scenario alone;
- :mod:`.metrics`: figures of a run shared by the offline tables and the bag
  report (the lower bound of IMPLEMENTATION-NOTES section 7);
- :mod:`.tables`: the paper's transmission table.
"""

from .checks import RunCheck, _continuation, _letters_expected, _tube_sequence, plan_word, run_trace, verify_run
from .disturbance import DISTURBANCES, Disturbance, make_disturbance
from .loop import SimResult, lasso_of, simulate
from .metrics import max_silent_steps, transmission_lower_bound
from .plant import Plant
from .tables import (
    PAPER_FORMULAS, PAPER_PERIODIC, PAPER_PHI1_FIRST_40, PAPER_TRANSMISSIONS, TableRow, format_table, resolve_formula,
    transmission_table,
)

__all__ = [
    "DISTURBANCES", "Disturbance", "PAPER_FORMULAS", "PAPER_PERIODIC", "PAPER_PHI1_FIRST_40", "PAPER_TRANSMISSIONS",
    "Plant", "RunCheck", "SimResult", "TableRow", "format_table", "lasso_of", "make_disturbance", "max_silent_steps",
    "plan_word", "resolve_formula", "run_trace", "simulate", "transmission_lower_bound", "transmission_table",
    "verify_run", "_continuation", "_letters_expected", "_tube_sequence",
]

# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Resource limits: what a run may ask for, checked before anything is allocated or solved.

A hostile or careless input (``period: 1e-300``, ``horizon: 1000000``,
``--steps 10**9``, ``A[0][0] = 1e308``) must be refused in one line, not end in a
62 GiB allocation, a kernel OOM kill or a solver's ValueError. The numbers
below bound what the package is built for (the paper's example needs a tiny
fraction of each); every check names the limit it hit, so a user with a real
need knows which constant to raise.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import ResourceLimitError, ScenarioError

#: Most memory one array table of a run may need (simulated trajectories, schedule tables, a nominal's QP).
MEMORY_BUDGET_BYTES = 2 << 30
#: Largest magnitude of any number in a scenario (coordinates, matrices, bounds).
MAX_ABS_VALUE = 1e9
#: Largest state and input dimensions.
MAX_STATE_DIM = 8
MAX_INPUT_DIM = 8
#: Most rows of any matrix in a scenario (inequalities or vertices of one polytope).
MAX_POLYTOPE_ROWS = 64
#: Most n-subsets of a polytope's facets or vertices: the certificate enumerates them (numpy only, brute force).
MAX_SUBSETS = 200_000
#: Most regions of interest and obstacles (the abstraction has regions x (regions - 1) pairs).
MAX_REGIONS = 32
MAX_OBSTACLES = 64
#: Longest prediction horizon H.
MAX_HORIZON = 100_000
#: Most steps of one transition (the nominal's L), hence of one tube sequence.
MAX_TRANSITION_STEPS = 100_000
#: Largest gain of one step of the discrete model (infinity norm of A): beyond it no tube is meaningful.
MAX_STEP_GAIN = 1e6
#: Bounds of the abstraction settings that only cost time.
MAX_PLANNER_ITERATIONS = 1_000_000
MAX_PLANNER_TIME = 3600.0
MAX_COVER_SAMPLES = 1024
MAX_SEED = 2**32 - 1  # OMPL's RNG seed is a 32-bit unsigned integer


def format_bytes(n: float) -> str:
    for unit, size in (("GiB", 1 << 30), ("MiB", 1 << 20), ("KiB", 1 << 10)):
        if n >= size:
            return f"{n / size:.1f} {unit}"
    return f"{int(n)} bytes"


def require_memory(what: str, nbytes: float) -> None:
    """Refuse (one line) a table of ``nbytes`` bytes above :data:`MEMORY_BUDGET_BYTES`."""
    if not math.isfinite(nbytes) or nbytes > MEMORY_BUDGET_BYTES:
        raise ResourceLimitError(f"{what}: needs about {format_bytes(nbytes)} of memory, more than the "
                                 f"{format_bytes(MEMORY_BUDGET_BYTES)} allowed (ncs_ltl.limits.MEMORY_BUDGET_BYTES)")


def require_count(what: str, value: int, maximum: int) -> None:
    """Refuse a count above its limit (one line naming it)."""
    if value > maximum:
        raise ResourceLimitError(f"{what}: {value} is more than the {maximum} allowed")


def simulation_bytes(steps: int, n: int, m: int, runs: int = 1) -> float:
    """Memory of ``runs`` closed-loop runs of ``steps`` steps.

    x (steps+1, n), u (steps, m), w (steps, n), and per step about 100 bytes of Python lists (communication
    steps, l*, statuses, timings).
    """
    return float(runs) * (steps + 1) * (8.0 * (2 * n + m) + 100.0)


def check_polytope_size(facets: int, vertices: int, dim: int, where: str) -> None:
    """Refuse a polytope whose facet or vertex subsets are too many for the certificate's enumeration."""
    worst = max(math.comb(facets, dim), math.comb(vertices, dim))
    if worst > MAX_SUBSETS:
        raise ScenarioError(f"{where}: {facets} facets and {vertices} vertices in {dim} dimensions: too large to "
                            f"certify ({worst} subsets to enumerate, more than {MAX_SUBSETS})")


def check_discretisation(A: np.ndarray, B: np.ndarray, where: str) -> None:
    """The discrete model is finite, of bounded gain, and its input moves the state.

    Raises :class:`ScenarioError` naming ``where`` (the dynamics field).
    """
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
        raise ScenarioError(f"{where}: the discrete model is not finite (A h is far too large: "
                            "choose a shorter period or smaller A)")
    gain = float(np.max(np.sum(np.abs(A), axis=1)))
    if gain > MAX_STEP_GAIN:
        raise ScenarioError(f"{where}: one step multiplies the state by up to {gain:.3g} (more than "
                            f"{MAX_STEP_GAIN:g}): the discretisation is ill-conditioned; choose a shorter period")
    if float(np.max(np.abs(B))) <= 0.0:
        raise ScenarioError(f"{where}.B: is zero: the input cannot move the state")


def check_reach(A: np.ndarray, B: np.ndarray, U, outer, period: float, speed_fraction: float,
                nominal_speed: float) -> None:
    """Bound the nominal's steps ``L`` before any route is planned, and refuse a nominal speed no input reaches.

    The nominal's peak speed per step is ``nominal_speed * period`` when given,
    else ``speed_fraction / 4`` of the mean per-step reach of ``B U`` along the
    axes (as :func:`ncs_ltl.abstraction.trajectory.steps_for` takes it); crossing
    the outer set's diagonal at that speed must take at most
    :data:`MAX_TRANSITION_STEPS` steps (a lower bound of a route's ``L``).
    A nominal speed above the largest per-step displacement any input and the
    drift can give inside the outer set can never be followed.
    """
    n = A.shape[0]
    dirs = np.vstack([np.eye(n), -np.eye(n)])
    reach_dirs = U.support(dirs @ B)
    reach = float(np.mean(reach_dirs))
    lo, hi = outer.vertices.min(axis=0), outer.vertices.max(axis=0)
    diagonal = float(np.linalg.norm(hi - lo))
    if nominal_speed > 0:
        v_step = nominal_speed * period if period > 0 else nominal_speed
        drift = float(np.max(np.abs(outer.vertices @ (A - np.eye(n)).T)))
        top = math.sqrt(n) * (float(np.max(reach_dirs)) + drift)
        if v_step > top:
            raise ScenarioError(f"abstraction.nominal_speed: {v_step:.3g} per step is more than any input can move "
                                f"the state inside workspace.outer (at most {top:.3g} per step)")
        source = "abstraction.nominal_speed"
    else:
        v_step = 0.25 * speed_fraction * reach
        source = "dynamics"
    if v_step <= 0 or diagonal / v_step > MAX_TRANSITION_STEPS:
        steps = diagonal / v_step if v_step > 0 else math.inf
        raise ScenarioError(
            f"{source}: the nominal moves {v_step:.3g} per step, so crossing workspace.outer takes about "
            f"{steps:.3g} steps, more than the {MAX_TRANSITION_STEPS} allowed per transition "
            "(the period is too short, the input set U too small, or nominal_speed too low)")

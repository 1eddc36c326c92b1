# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Package exceptions. Every user-facing failure is one of these, with a one-line message."""

from __future__ import annotations


class NcsLtlError(Exception):
    """Base class of every error this package raises on purpose."""


class ScenarioError(NcsLtlError, ValueError):
    """A scenario file or value is invalid; the message names the field."""


class GeometryError(NcsLtlError, ValueError):
    """A polytope is empty, unbounded or otherwise unusable."""


class SolverError(NcsLtlError, RuntimeError):
    """An LP/QP solver failed in a way that is not a plain infeasibility."""


class AbstractionError(NcsLtlError, ValueError):
    """A saved abstraction is missing, corrupt, or belongs to another scenario."""


class PlanningError(NcsLtlError, ValueError):
    """A formula cannot be planned for (syntax, propositions, stutter, no plan)."""


class ControlError(NcsLtlError, ValueError):
    """The controller was given an input it cannot act on (shape, NaN, step)."""


class ResourceLimitError(NcsLtlError, ValueError):
    """A run or a file would exceed a resource limit of :mod:`ncs_ltl.limits` (memory, steps, sizes)."""


class ClusterError(NcsLtlError, RuntimeError):
    """Parallel work cannot run as asked: a bad worker count, a Dask scheduler that does not answer."""

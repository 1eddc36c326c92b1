# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The symbolic transition system ``T = (S, s_init, delta, Pi, g)`` of Section II."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class TransitionSystem:
    """A finite transition system whose states are regions of interest.

    Attributes
    ----------
    states : tuple of str
        Region names ``S``.
    labels : dict
        ``g``: region name -> its (single) atomic proposition.
    init : str
        ``s_init``, the region that contains x0.
    edges : frozenset of (str, str)
        ``delta``; ``(s, s)`` is a self-loop (robust invariance of s).
    """

    states: tuple[str, ...]
    labels: dict[str, str]
    init: str
    edges: frozenset[tuple[str, str]]

    def successors(self, s: str) -> list[str]:
        return [t for t in self.states if (s, t) in self.edges]

    @property
    def propositions(self) -> tuple[str, ...]:
        return tuple(self.labels[s] for s in self.states)

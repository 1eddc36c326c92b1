# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""The route planner's motion checks: the midpoint shortcut never contradicts the exact clipping test."""

from __future__ import annotations

import numpy as np

from ncs_ltl.abstraction.trajectory import _deep_midpoint, segment_clear


def _sets(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``count`` random convex polygons (boxes and rotated regular polygons) as stacked rows ``H x < b``."""
    H, b, starts = [], [], []
    for g in range(count):
        centre = rng.uniform(-8.0, 8.0, 2)
        k = int(rng.integers(3, 9)) if g % 2 else 4
        angles = rng.uniform(0.0, 2 * np.pi) + 2 * np.pi * np.arange(k) / k
        normals = np.column_stack([np.cos(angles), np.sin(angles)]) * rng.uniform(0.5, 3.0)  # unnormalised rows
        radius = rng.uniform(0.3, 2.0)
        starts.append(sum(len(h) for h in H))
        H.append(normals)
        b.append(normals @ centre + radius * np.linalg.norm(normals, axis=1))
    return np.vstack(H), np.concatenate(b), np.asarray(starts)


def test_a_deep_midpoint_is_a_blocked_segment_and_lies_inside_a_set():
    rng = np.random.default_rng(7)
    H, b, starts = _sets(rng, 12)
    tol = 1e-9
    fired = blocked = 0
    for _ in range(4000):
        a, c = rng.uniform(-10.0, 10.0, 2), rng.uniform(-10.0, 10.0, 2)
        if rng.random() < 0.3:  # short motions too, as RRT*'s rewiring asks
            c = a + rng.normal(0.0, 0.5, 2)
        v1, v2 = H @ a - b, H @ c - b
        clear = segment_clear(a, c, H, b, starts, tol)
        blocked += not clear
        if _deep_midpoint(v1, v2, starts, tol):
            fired += 1
            assert not clear, (a, c)
            # Independently: the midpoint itself is strictly inside one of the polygons.
            rows = H @ ((a + c) / 2) - b
            ends = list(starts[1:]) + [len(b)]
            assert any((rows[s:e] < 0).all() for s, e in zip(starts, ends))
    assert blocked > 500 and fired > blocked // 10  # it decides a real share of the blocked motions (451 of 1,853)


def test_a_grazing_segment_is_left_to_the_exact_test():
    # A segment along a facet of the unit box, and one through a corner: no deep midpoint, the exact test decides.
    H = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]])
    b = np.ones(4)
    starts = np.array([0])
    for a, c in (((-2.0, 1.0), (2.0, 1.0)), ((0.0, 2.0), (2.0, 0.0)), ((-2.0, 1.0 - 1e-8), (2.0, 1.0 - 1e-8))):
        a, c = np.asarray(a), np.asarray(c)
        assert not _deep_midpoint(H @ a - b, H @ c - b, starts, 1e-9)
    a, c = np.array([-2.0, 0.5]), np.array([2.0, 0.5])
    assert _deep_midpoint(H @ a - b, H @ c - b, starts, 1e-9) and not segment_clear(a, c, H, b, starts)

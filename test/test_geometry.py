# Copyright 2026 the ncs_ltl developers
# SPDX-License-Identifier: Apache-2.0
"""Polytope geometry: property tests against brute force (hypothesis, seeded)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from ncs_ltl.errors import GeometryError
from ncs_ltl.geometry import (
    Polytope, disturbance_reach_support, distance_to_blocking, gauge_matrix, inner_distance, tube_hrep,
)

SETTINGS = settings(max_examples=30, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow])


@st.composite
def boxes(draw, dim: int = 2, centred: bool = False):
    lo = np.array([draw(st.floats(-3, 2)) for _ in range(dim)])
    w = np.array([draw(st.floats(0.2, 3)) for _ in range(dim)])
    if centred:
        lo = -np.array([draw(st.floats(0.1, 0.9)) for _ in range(dim)]) * w
    return Polytope.from_box(lo, lo + w)


@st.composite
def vertex_polytopes(draw, dim: int = 2, centred: bool = False):
    """A random full-dimensional polytope given by points (hull taken), optionally with 0 inside."""
    seed = draw(st.integers(0, 2 ** 31 - 1))
    rng = np.random.default_rng(seed)
    k = draw(st.integers(dim + 2, 9))
    pts = rng.normal(size=(k, dim)) * draw(st.floats(0.3, 2.0))
    if centred:
        pts = np.vstack([pts, 0.4 * np.eye(dim), -0.4 * np.eye(dim)])
    else:
        pts = pts + rng.uniform(-2, 2, size=dim)
    return Polytope.from_vertices(pts)


def _random_points_inside(P: Polytope, rng: np.random.Generator, k: int = 50) -> np.ndarray:
    lam = rng.dirichlet(np.ones(P.vertices.shape[0]), size=k)
    return lam @ P.vertices


@SETTINGS
@given(P=st.one_of(boxes(), vertex_polytopes(), boxes(dim=3), vertex_polytopes(dim=3)), seed=st.integers(0, 1000))
def test_support_function_matches_vertices_and_bounds_points(P, seed):
    rng = np.random.default_rng(seed)
    D = rng.normal(size=(20, P.dim))
    h = P.support(D)
    np.testing.assert_allclose(h, np.max(D @ P.vertices.T, axis=1))
    X = _random_points_inside(P, rng)
    assert np.all(X @ D.T <= h[None, :] + 1e-9)
    # Every vertex lies on the boundary: some facet is tight there.
    slack = P.b[None, :] - P.vertices @ P.H.T
    assert np.all(slack >= -1e-9) and np.all(slack.min(axis=1) < 1e-7)


@SETTINGS
@given(P=st.one_of(boxes(), vertex_polytopes()), W=st.one_of(boxes(centred=True), vertex_polytopes(centred=True)),
       scale=st.floats(0.05, 0.4), seed=st.integers(0, 1000))
def test_pontryagin_difference_against_brute_force(P, W, scale, seed):
    W = W.scaled(scale)
    D = P.pontryagin(W)
    rng = np.random.default_rng(seed)
    # Points of the difference plus every vertex of W stay in P.
    Xs = rng.uniform(P.vertices.min(axis=0) - 0.5, P.vertices.max(axis=0) + 0.5, size=(300, P.dim))
    inside_D = D.contains(Xs)
    sums = Xs[:, None, :] + W.vertices[None, :, :]
    all_in_P = np.all(np.einsum("kpn,rn->kpr", sums, P.H) <= P.b + 1e-9, axis=(1, 2))
    np.testing.assert_array_equal(inside_D, all_in_P)


def _gauge_brute(x: np.ndarray, Z: Polytope, P: Polytope, inner: bool) -> float:
    """Bisection on eps with plain LP / vertex tests (independent of the closed forms).

    ``inner``: largest eps with ``x + eps Z`` inside P (x in P); otherwise the
    smallest eps for which ``x + eps Z`` meets P.
    """
    lo, hi = 0.0, 200.0
    for _ in range(46):
        mid = 0.5 * (lo + hi)
        tube = Z.scaled(mid).translate(x)
        if inner:
            lo, hi = (mid, hi) if tube.is_subset_of(P, tol=0.0) else (lo, mid)
        else:
            lo, hi = (lo, mid) if tube.intersects(P, tol=0.0) else (mid, hi)
    return 0.5 * (lo + hi)


@settings(max_examples=10, deadline=None, derandomize=True)
@given(Z=vertex_polytopes(dim=4, centred=True), P=st.one_of(boxes(dim=4), vertex_polytopes(dim=4)),
       seed=st.integers(0, 1000))
def test_gauge_distance_in_4d_against_the_lp(Z, P, seed):
    # The exact path (facet normals of P + (-Z) from Qhull) against the LP
    # min eps s.t. y in P, Hz (y - x) <= eps, solved point by point.
    from ncs_ltl.geometry import _distance_lp, gauge_matrix

    X = np.random.default_rng(seed).uniform(-6, 6, size=(5, 4))
    np.testing.assert_allclose(distance_to_blocking(X, Z, P), _distance_lp(X, gauge_matrix(Z), P), atol=1e-6)


@SETTINGS
@given(Z=st.one_of(boxes(centred=True), vertex_polytopes(centred=True)), P=st.one_of(boxes(), vertex_polytopes()),
       seed=st.integers(0, 1000))
def test_gauge_distance_to_blocking_against_bisection(Z, P, seed):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-5, 5, size=(4, 2))
    d = distance_to_blocking(X, Z, P)
    for x, dx in zip(X, d):
        if np.all(P.H @ x < P.b):
            assert dx == pytest.approx(0.0, abs=1e-9)
        else:
            assert dx == pytest.approx(_gauge_brute(x, Z, P, inner=False), abs=1e-6)


@settings(max_examples=15, deadline=None, derandomize=True)
@given(Z=vertex_polytopes(dim=3, centred=True), P=st.one_of(boxes(dim=3), vertex_polytopes(dim=3)),
       seed=st.integers(0, 1000))
def test_gauge_distance_in_3d_lp_path_and_lower_bound(Z, P, seed):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-6, 6, size=(3, 3))
    exact = distance_to_blocking(X, Z, P)
    bound = distance_to_blocking(X, Z, P, exact=False)
    assert np.all(bound <= exact + 1e-7)
    for x, dx in zip(X, exact):
        if not np.all(P.H @ x < P.b):
            assert dx == pytest.approx(_gauge_brute(x, Z, P, inner=False), abs=1e-6)


@SETTINGS
@given(Z=st.one_of(boxes(centred=True), vertex_polytopes(centred=True)), P=st.one_of(boxes(), vertex_polytopes()),
       seed=st.integers(0, 1000))
def test_inner_distance_against_bisection(Z, P, seed):
    rng = np.random.default_rng(seed)
    X = _random_points_inside(P, rng, k=3)
    d = inner_distance(X, Z, P)
    for x, dx in zip(X, d):
        assert dx == pytest.approx(_gauge_brute(x, Z, P, inner=True), abs=1e-6)
        if dx > 1e-6:
            assert Z.scaled(dx).translate(x).is_subset_of(P, tol=1e-9)


@SETTINGS
@given(P=st.one_of(boxes(), vertex_polytopes()), Q=st.one_of(boxes(), vertex_polytopes()))
def test_minkowski_sum_and_intersection(P, Q):
    S = P.minkowski_sum(Q)
    sums = (P.vertices[:, None, :] + Q.vertices[None, :, :]).reshape(-1, 2)
    assert np.all(S.contains(sums, tol=1e-7))
    np.testing.assert_allclose(S.support(np.eye(2)), P.support(np.eye(2)) + Q.support(np.eye(2)), atol=1e-9)
    if P.intersects(Q, tol=1e-6):
        inter = P.intersection(Q)
        assert np.all(P.contains(inter.vertices, tol=1e-7)) and np.all(Q.contains(inter.vertices, tol=1e-7))


def test_tube_hrep_and_gauge_matrix():
    Z = Polytope.from_box([-1, -2], [1, 2])
    Hz = gauge_matrix(Z)
    np.testing.assert_allclose(Hz @ np.array([1.0, 2.0]), [1, 1, -1, -1])
    H, b = tube_hrep(Hz, np.array([3.0, 0.0]), 0.5)
    assert np.all(H @ np.array([3.5, 1.0]) <= b + 1e-12) and not np.all(H @ np.array([3.6, 0.0]) <= b)
    with pytest.raises(GeometryError):
        gauge_matrix(Polytope.from_box([0, -1], [1, 1]))


def test_disturbance_reach_support_matches_vertex_sums():
    rng = np.random.default_rng(0)
    A = np.eye(2) + 0.1 * rng.normal(size=(2, 2))
    W = Polytope.from_box([-0.1, -0.2], [0.1, 0.2])
    D = rng.normal(size=(5, 2))
    S = disturbance_reach_support(A, W, D, 4)
    # W_3 = W + A W + A^2 W by brute-force vertex sums.
    parts = [W.vertices @ np.linalg.matrix_power(A, j).T for j in range(3)]
    V = (parts[0][:, None, None, :] + parts[1][None, :, None, :] + parts[2][None, None, :, :]).reshape(-1, 2)
    np.testing.assert_allclose(S[3], (D @ V.T).max(axis=1), atol=1e-12)
    assert np.all(S[0] == 0)


def test_box_chebyshev_is_the_centre():
    P = Polytope.from_box([0, 0], [2, 0.4])
    c, r = P.chebyshev
    np.testing.assert_allclose(c, [1.0, 0.2])
    assert r == pytest.approx(0.2)


def test_bad_polytopes():
    with pytest.raises(GeometryError):
        Polytope.from_box([0, 0], [0, 1])
    with pytest.raises(GeometryError):
        Polytope.from_hrep([[1, 0], [0, 1]], [1, 1]).check_bounded_with_interior()
    with pytest.raises(GeometryError):
        Polytope.from_vertices([[0, 0], [1, 1], [2, 2]])
